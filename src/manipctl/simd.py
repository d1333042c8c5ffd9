"""Vector width of the compiled kernels: 512-bit AVX-512 vectors where the CPU has them.

LLVM's tuning for many AVX-512 CPUs (Skylake-SP to Rocket Lake and later) *prefers 256-bit vectors*:
its loop vectoriser then never uses the 512-bit registers, although the instructions are there. The
lane-blocked batch (:mod:`manipctl.simulation.lanes`) is one long vectorised loop over scenarios, and on
this project's benchmark machine 512-bit vectors make its compiled part about 20-25 % faster (measured
by ``benchmarks/run.py``, which reports the width it ran with).

numba builds its code generator once per process, when the first ``@njit`` function is *decorated*,
from the CPU feature string in ``numba.config.CPU_FEATURES`` (environment ``NUMBA_CPU_FEATURES``) or
the host's. :func:`configure` -- called by ``import manipctl``, before any of manipctl's kernels is
decorated -- adds LLVM's tuning flag ``-prefer-256-bit`` to the host's feature string when

* the CPU has AVX-512F,
* the user has not set ``NUMBA_CPU_FEATURES`` (their choice wins) nor ``MANIPCTL_SIMD=256``, and
* numba has not yet built its code generator in this process (another library decorated a function
  first): then nothing changes and :func:`vector_width` says why.

Only the tuning changes (which instructions LLVM prefers), never the instruction set, and numba's own
on-disk cache keys contain the feature string, so code compiled with the other setting is never
reused. The setting goes into ``os.environ`` when numba is not imported yet, so worker processes
(Dask) started from this one compile the same way.
"""

from __future__ import annotations

import os
import sys

__all__ = ["configure", "vector_width", "status"]

_FLAG = "-prefer-256-bit"
_MARK = "MANIPCTL_SIMD_FEATURES"
_STATE = {"width": None, "reason": "not configured"}


def _numba_codegen_built() -> bool:
    reg = sys.modules.get("numba.core.registry")
    return reg is not None and "_toplevel_target_context" in vars(reg.cpu_target)


def configure() -> str:
    """Ask numba for 512-bit vectors if possible (see the module docstring); returns :func:`status`."""
    if _STATE["width"] is not None:
        return status()
    if os.environ.get("MANIPCTL_SIMD", "auto").strip().lower() in ("256", "off", "0", "no"):
        _STATE.update(width=256, reason="MANIPCTL_SIMD=256: LLVM's default tuning")
        return status()
    user = os.environ.get("NUMBA_CPU_FEATURES")
    cfg = sys.modules.get("numba.core.config")
    if user or (cfg is not None and getattr(cfg, "CPU_FEATURES", None)):
        feats = user or cfg.CPU_FEATURES
        by = ("by the manipctl process that started this one" if os.environ.get(_MARK) == feats
              else "by the user")
        _STATE.update(width=512 if _FLAG in feats.split(",") else 256, reason=f"NUMBA_CPU_FEATURES set {by}")
        return status()
    if os.environ.get("NUMBA_ENABLE_AVX", "1").strip() in ("0", ""):
        _STATE.update(width=128, reason="NUMBA_ENABLE_AVX=0")
        return status()
    try:
        import llvmlite.binding as ll

        host = ll.get_host_cpu_features()
    except Exception as exc:  # noqa: BLE001 - no feature map: leave numba's default alone
        _STATE.update(width=256, reason=f"host CPU features unavailable ({exc})")
        return status()
    if not host.get("avx512f", False):
        _STATE.update(width=256, reason="no AVX-512F on this CPU")
        return status()
    if _numba_codegen_built():
        _STATE.update(width=256, reason="numba's code generator was built before manipctl was imported")
        return status()
    feats = host.flatten() + "," + _FLAG
    if cfg is not None:
        cfg.CPU_FEATURES = feats
    os.environ["NUMBA_CPU_FEATURES"] = feats
    os.environ[_MARK] = feats  # child processes can tell manipctl's setting from the user's
    _STATE.update(width=512, reason="AVX-512F: LLVM tuned for 512-bit vectors (-prefer-256-bit)")
    return status()


def vector_width() -> int:
    """The preferred vector width (bits) numba's loop vectoriser uses in this process (after :func:`configure`)."""
    if _STATE["width"] is None:
        configure()
    return int(_STATE["width"])


def status() -> str:
    """One line: the width and why."""
    return f"{_STATE['width']}-bit vectors: {_STATE['reason']}"
