"""manipctl._jit.simd: 512-bit vectors for numba's kernels on AVX-512 CPUs, on request, never against the user's settings.

Each case runs in a fresh interpreter: numba fixes its code generator's CPU features once per process.
On a CPU without AVX-512F the 512-bit path is still exercised: ``FAKE_AVX512`` makes llvmlite report
AVX-512F while numba keeps compiling for the real host features (only LLVM's vector-width *tuning*
flag is added, never an instruction set).
"""

from __future__ import annotations

import os
import subprocess
import sys

import llvmlite.binding as ll
import pytest

HAS_AVX512 = bool(ll.get_host_cpu_features().get("avx512f", False))

#: the host's real feature map, with .get("avx512f") answering True (flatten() stays the host's)
FAKE_AVX512 = """
import llvmlite.binding as _ll
_real = _ll.get_host_cpu_features
class _Fake(type(_real())):
    def get(self, key, default=None):
        return True if key == "avx512f" else super().get(key, default)
def _fake():
    f = _Fake(); f.update(_real()); return f
_ll.get_host_cpu_features = _fake
"""

# import manipctl, make the explicit call, compile one function, report what numba was built with
PROBE = """
import os, sys
{pre}
before = dict(os.environ)
import manipctl
assert dict(os.environ) == before, "import manipctl changed os.environ"
{call}
from manipctl._jit import simd
import numba
from numba.core.registry import cpu_target

@numba.njit
def f(x):
    return x + 1.0

f(1.0)
feats = cpu_target.target_context.codegen()._tm_features
print(simd.vector_width(), '-prefer-256-bit' in feats.split(','), simd.status())
"""

CALL = "manipctl.configure_simd()"


def _env(**env) -> dict:
    e = {k: v for k, v in os.environ.items()
         if k not in ("NUMBA_CPU_FEATURES", "MANIPCTL_SIMD", "MANIPCTL_SIMD_FEATURES")}
    e.update(env)
    return e


def _python(code: str, **env) -> str:
    out = subprocess.run([sys.executable, "-c", code], env=_env(**env), capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    return out.stdout


def _probe(pre: str = "", call: str = CALL, **env) -> tuple[int, bool, str]:
    width, flag, status = _python(PROBE.format(pre=pre, call=call), **env).strip().splitlines()[-1].split(" ", 2)
    return int(width), flag == "True", status


@pytest.mark.parametrize("fake", [False, True], ids=["host", "avx512-reported"])
def test_import_manipctl_leaves_the_environment_and_numba_alone(fake):
    code = (FAKE_AVX512 if fake else "") + """
import os, sys
before = dict(os.environ)
import manipctl
from manipctl._jit import simd
import manipctl._jit.simd
print(dict(os.environ) == before, "numba" in sys.modules, "llvmlite" in sys.modules and not {fake}, simd.status())
""".format(fake=fake)
    same, numba_loaded, llvm_loaded, status = _python(code).strip().split(" ", 3)
    assert same == "True"
    assert numba_loaded == "False" and llvm_loaded == "False"
    assert status.startswith("256-bit vectors")  # nothing configured, nothing changed
    if fake:  # 512 bits would be possible here, and the status says how
        assert "not configured" in status and "manipctl.configure_simd()" in status


def test_default_uses_512_bit_vectors_exactly_when_the_cpu_has_avx512():
    width, flag, status = _probe()
    assert flag == HAS_AVX512
    assert width == (512 if HAS_AVX512 else 256)
    assert ("AVX-512F" in status) if HAS_AVX512 else ("no AVX-512F" in status)


def test_the_explicit_call_sets_512_bit_tuning_and_exports_it():
    """The 512-bit path end to end (on any x86 CPU: the reported AVX-512F is faked, the code is the host's)."""
    code = FAKE_AVX512 + """
import os
import manipctl
assert "NUMBA_CPU_FEATURES" not in os.environ
print(manipctl.configure_simd())
print(os.environ.get("NUMBA_CPU_FEATURES", "-"))
print(os.environ.get("MANIPCTL_SIMD_FEATURES", "-"))
"""
    status, feats, mark = _python(code).strip().splitlines()
    assert status == "512-bit vectors: AVX-512F: LLVM tuned for 512-bit vectors (-prefer-256-bit)"
    assert feats.split(",")[-1] == "-prefer-256-bit" and feats == mark
    # and numba compiles with it
    width, flag, status = _probe(pre=FAKE_AVX512)
    assert (width, flag) == (512, True)


def test_without_the_call_numba_keeps_llvm_default_tuning():
    width, flag, status = _probe(pre=FAKE_AVX512, call="")
    assert (width, flag) == (256, False)
    assert "before manipctl.configure_simd() was called" in status


def test_export_false_configures_this_process_only():
    code = FAKE_AVX512 + """
import os
import manipctl
before = dict(os.environ)
print(manipctl.configure_simd(export=False).split(":")[0])
print(dict(os.environ) == before)
import numba
from numba.core.registry import cpu_target
@numba.njit
def f(x):
    return x + 1.0
f(1.0)
print("-prefer-256-bit" in cpu_target.target_context.codegen()._tm_features.split(","))
"""
    assert _python(code).strip().splitlines() == ["512-bit vectors", "True", "True"]


def test_the_cli_configures_at_start_up():
    code = FAKE_AVX512 + """
import os
from manipctl.cli import main
code = main(["robots", "--json"])
from manipctl._jit import simd
print(code, simd.vector_width(), os.environ.get("NUMBA_CPU_FEATURES", "-").endswith(",-prefer-256-bit"))
"""
    assert _python(code).strip().splitlines()[-1] == "0 512 True"


def test_opt_out_keeps_llvm_default_tuning():
    for pre in ("", FAKE_AVX512):
        width, flag, status = _probe(pre=pre, MANIPCTL_SIMD="256")
        assert (width, flag) == (256, False)
        assert "MANIPCTL_SIMD=256" in status


def test_user_feature_string_wins():
    feats = ll.get_host_cpu_features().flatten()
    width, flag, status = _probe(pre=FAKE_AVX512, NUMBA_CPU_FEATURES=feats)
    assert (width, flag) == (256, False)
    assert "set by the user" in status


def test_too_late_when_numba_compiled_first_and_says_so():
    pre = FAKE_AVX512 + "import numba\n@numba.njit\ndef g(x):\n    return x\ng(1)"
    width, flag, status = _probe(pre=pre)
    assert (width, flag) == (256, False)
    assert "before manipctl.configure_simd() was called" in status


def test_child_processes_inherit_the_setting_and_say_where_it_came_from():
    feats = ll.get_host_cpu_features().flatten() + ",-prefer-256-bit"
    width, flag, status = _probe(NUMBA_CPU_FEATURES=feats, MANIPCTL_SIMD_FEATURES=feats)
    assert (width, flag) == (512, True)
    assert "manipctl process that started this one" in status
    # without calling configure_simd in the child: numba reads the inherited variable itself
    width, flag, status = _probe(call="", NUMBA_CPU_FEATURES=feats, MANIPCTL_SIMD_FEATURES=feats)
    assert (width, flag) == (512, True)

