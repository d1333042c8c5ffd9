"""Vector width of the compiled kernels: 512-bit AVX-512 vectors where the CPU has them, on request.

LLVM's tuning for many AVX-512 CPUs (Skylake-SP to Rocket Lake and later) *prefers 256-bit vectors*:
its loop vectoriser then never uses the 512-bit registers, although the instructions are there. The
lane-blocked batch (:mod:`manipctl.simulation.lanes`) is one long vectorised loop over scenarios, and on
this project's benchmark machine 512-bit vectors make its compiled part about 20-25 % faster (measured
by ``benchmarks/run.py``, which reports the width it ran with).

Nothing happens on import: ``import manipctl`` leaves ``os.environ`` and numba's settings alone. The
set-up is one explicit call, :func:`configure_simd` (also ``manipctl.configure_simd``; :func:`status` is
``manipctl.simd_status``). The ``manipctl`` command makes it at start-up; a Python user who wants
512-bit vectors makes it first, before anything compiles or imports manipctl's kernels::

    import manipctl

    manipctl.configure_simd()        # first: numba fixes its CPU features once per process
    print(manipctl.simd_status())    # "512-bit vectors: AVX-512F: ..." on an AVX-512 CPU
    rows = manipctl.simulate_batch(...)

(or sets ``NUMBA_CPU_FEATURES`` to the host's feature string plus ``,-prefer-256-bit`` before
starting Python). Without the call numba keeps LLVM's default tuning (256-bit vectors on those CPUs);
results are the same either way, only the speed differs.

numba builds its code generator once per process, when the first ``@njit`` function is *decorated*,
from the CPU feature string in ``numba.config.CPU_FEATURES`` (environment ``NUMBA_CPU_FEATURES``) or
the host's. :func:`configure_simd` adds LLVM's tuning flag ``-prefer-256-bit`` to the host's feature
string when

* the CPU has AVX-512F,
* the user has not set ``NUMBA_CPU_FEATURES`` (their choice wins) nor ``MANIPCTL_SIMD=256``, and
* numba has not yet built its code generator in this process (a kernel was decorated first): then
  nothing changes and :func:`status` says why.

Only the tuning changes (which instructions LLVM prefers), never the instruction set, and numba's own
on-disk cache keys contain the feature string, so code compiled with the other setting is never
reused. With ``export=True`` (the default) the setting also goes into ``os.environ``, so worker
processes started from this one afterwards (the local Dask cluster of a campaign, process pools)
compile the same way. Dask workers started elsewhere (``dask worker tcp://...``) get it with
``--preload manipctl._jit.simd`` (:func:`dask_setup`).
"""

from __future__ import annotations

import os
import sys

__all__ = ["configure_simd", "vector_width", "status", "dask_setup"]

_FLAG = "-prefer-256-bit"
_MARK = "MANIPCTL_SIMD_FEATURES"
_STATE: dict = {"width": None, "reason": "not configured"}


def _numba_codegen_built() -> bool:
    reg = sys.modules.get("numba.core.registry")
    return reg is not None and "_toplevel_target_context" in vars(reg.cpu_target)


def _decide() -> tuple[int, str, str | None]:
    """(width, reason, feature string to install or None) in this process now; changes nothing."""
    if os.environ.get("MANIPCTL_SIMD", "auto").strip().lower() in ("256", "off", "0", "no"):
        return 256, "MANIPCTL_SIMD=256: LLVM's default tuning", None
    user = os.environ.get("NUMBA_CPU_FEATURES")
    cfg = sys.modules.get("numba.core.config")
    if user or (cfg is not None and getattr(cfg, "CPU_FEATURES", None)):
        feats = user or cfg.CPU_FEATURES
        by = ("by the manipctl process that started this one" if os.environ.get(_MARK) == feats
              else "by the user")
        return (512 if _FLAG in feats.split(",") else 256), f"NUMBA_CPU_FEATURES set {by}", None
    if os.environ.get("NUMBA_ENABLE_AVX", "1").strip() in ("0", ""):
        return 128, "NUMBA_ENABLE_AVX=0", None
    try:
        import llvmlite.binding as ll

        host = ll.get_host_cpu_features()
    except Exception as exc:  # noqa: BLE001 - no feature map: leave numba's default alone
        return 256, f"host CPU features unavailable ({exc})", None
    if not host.get("avx512f", False):
        return 256, "no AVX-512F on this CPU", None
    if _numba_codegen_built():
        return 256, "numba's code generator was built before manipctl.configure_simd() was called", None
    return 512, "AVX-512F: LLVM tuned for 512-bit vectors (-prefer-256-bit)", host.flatten() + "," + _FLAG


def configure_simd(*, export: bool = True) -> str:
    """Ask numba for 512-bit vectors if possible (see the module docstring); returns :func:`status`.

    Call it before anything compiles (before the first ``simulate`` and before importing
    ``manipctl.simulation``, ``manipctl.decomposition`` or any other module that defines kernels).
    Idempotent: later calls only return the status. ``export``: also write the setting to
    ``os.environ`` (``NUMBA_CPU_FEATURES``, and ``MANIPCTL_SIMD_FEATURES`` so child processes can tell
    manipctl's setting from the user's), for processes started from this one.
    """
    if _STATE["width"] is not None:
        return status()
    width, reason, feats = _decide()
    if feats is not None:
        if export:
            os.environ["NUMBA_CPU_FEATURES"] = feats  # numba reads it when it is first imported
            os.environ[_MARK] = feats
        cfg = sys.modules.get("numba.core.config")
        if cfg is None and not export:
            import numba.core.config as cfg  # imports numba, which does not build the code generator yet
        if cfg is not None:
            cfg.CPU_FEATURES = feats
    _STATE.update(width=width, reason=reason)
    return status()


def _current() -> tuple[int, str]:
    if _STATE["width"] is not None:
        return int(_STATE["width"]), str(_STATE["reason"])
    width, reason, feats = _decide()
    if feats is not None:  # 512 would be possible, but nobody asked
        return 256, "not configured (LLVM's default tuning; manipctl.configure_simd() gives 512-bit vectors here)"
    return width, reason


def vector_width() -> int:
    """The preferred vector width (bits) numba's loop vectoriser uses in this process; changes nothing."""
    return _current()[0]


def status() -> str:
    """One line: the width and why; changes nothing."""
    width, reason = _current()
    return f"{width}-bit vectors: {reason}"


def dask_setup(worker=None) -> None:
    """Dask preload hook: ``dask worker ADDRESS --preload manipctl._jit.simd`` configures each worker."""
    configure_simd()
