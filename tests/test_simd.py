"""manipctl.simd: 512-bit vectors for numba's kernels on AVX-512 CPUs, never against the user's settings.

Each case runs in a fresh interpreter: numba fixes its code generator's CPU features once per process.
"""

from __future__ import annotations

import os
import subprocess
import sys

import llvmlite.binding as ll
import pytest

HAS_AVX512 = bool(ll.get_host_cpu_features().get("avx512f", False))

# compile one function and report what numba's code generator was built with
PROBE = """
import sys
{pre}
import manipctl
from manipctl import simd
import numba
from numba.core.registry import cpu_target

@numba.njit
def f(x):
    return x + 1.0

f(1.0)
feats = cpu_target.target_context.codegen()._tm_features
print(simd.vector_width(), '-prefer-256-bit' in feats.split(','), simd.status())
"""


def _probe(pre: str = "", **env) -> tuple[int, bool, str]:
    e = {k: v for k, v in os.environ.items()
         if k not in ("NUMBA_CPU_FEATURES", "MANIPCTL_SIMD", "MANIPCTL_SIMD_FEATURES")}
    e.update(env)
    out = subprocess.run([sys.executable, "-c", PROBE.format(pre=pre)], env=e, capture_output=True, text=True,
                         timeout=120)
    assert out.returncode == 0, out.stderr
    width, flag, status = out.stdout.strip().split(" ", 2)
    return int(width), flag == "True", status


def test_default_uses_512_bit_vectors_exactly_when_the_cpu_has_avx512():
    width, flag, status = _probe()
    assert flag == HAS_AVX512
    assert width == (512 if HAS_AVX512 else 256)
    assert ("AVX-512F" in status) if HAS_AVX512 else ("no AVX-512F" in status)


def test_opt_out_keeps_llvm_default_tuning():
    width, flag, status = _probe(MANIPCTL_SIMD="256")
    assert (width, flag) == (256, False)
    assert "MANIPCTL_SIMD=256" in status


def test_user_feature_string_wins():
    feats = ll.get_host_cpu_features().flatten()
    width, flag, status = _probe(NUMBA_CPU_FEATURES=feats)
    assert (width, flag) == (256, False)
    assert "set by the user" in status


@pytest.mark.skipif(not HAS_AVX512, reason="the flag is only ever added on AVX-512 CPUs")
def test_too_late_when_numba_compiled_first_and_says_so():
    pre = "import numba\n@numba.njit\ndef g(x):\n    return x\ng(1)"
    width, flag, status = _probe(pre=pre)
    assert (width, flag) == (256, False)
    assert "before manipctl was imported" in status


@pytest.mark.skipif(not HAS_AVX512, reason="the flag is only ever added on AVX-512 CPUs")
def test_child_processes_inherit_the_setting_and_say_where_it_came_from():
    feats = ll.get_host_cpu_features().flatten() + ",-prefer-256-bit"
    width, flag, status = _probe(NUMBA_CPU_FEATURES=feats, MANIPCTL_SIMD_FEATURES=feats)
    assert (width, flag) == (512, True)
    assert "manipctl process that started this one" in status
