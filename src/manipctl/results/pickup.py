"""Per-joint metrics of a run whose payload changes mid-run (scenario ``payload_change: [time, new_mass]``).

Two numbers per joint, computed from the run's position error time series ``e_q`` (pure numpy):

``max_e_q_after_change``
    :func:`peak_after`: ``max |e_q,i(t)|`` over the samples ``t >= t_change``, rad.
``recovery_time``
    :func:`recovery_time`: the time from ``t_change`` until ``|e_q,i|`` falls below the tolerance and
    stays below it to the end of the run, s. 0 when it is below from ``t_change`` on; ``inf`` when the
    last sample is not below it (the run never recovers within its horizon).
``recovery_tol``
    the tolerance used for ``recovery_time``, rad.

The tolerance (:func:`pickup_metrics`) is per joint: ``tol_i = max(factor * max_{t < t_change} |e_q,i|,
floor)`` -- ``factor`` (default :data:`DEFAULT_TOL_FACTOR` = 2) times the joint's largest error of the same
run before the change (the law's own tracking level before the pick-up), never below ``floor`` (default
:data:`DEFAULT_TOL_FLOOR` = 1e-5 rad, so that a joint that did not move before the change still has a
tolerance).
"""

from __future__ import annotations

import math

import numpy as np

from manipctl.errors import ConfigError

__all__ = ["DEFAULT_TOL_FACTOR", "DEFAULT_TOL_FLOOR", "PICKUP_NAMES", "peak_after", "pickup_metrics",
           "recovery_time"]

#: Record values of a run with a payload change (per joint).
PICKUP_NAMES = ("max_e_q_after_change", "recovery_time", "recovery_tol")
#: Recovery tolerance: this factor times the joint's largest error before the change ...
DEFAULT_TOL_FACTOR = 2.0
#: ... but never below this, rad.
DEFAULT_TOL_FLOOR = 1e-5


def _check(t, e, t_change) -> tuple[np.ndarray, np.ndarray, int, bool]:
    """(t, e as (n_t, N), index of the first sample >= t_change, e was 1-D)."""
    t = np.asarray(t, dtype=float)
    e = np.asarray(e, dtype=float)
    if t.ndim != 1 or t.size == 0:
        raise ConfigError(f"t: must be a non-empty 1-D array of sample times (got shape {t.shape})")
    if not np.all(np.isfinite(t)) or np.any(np.diff(t) <= 0):
        raise ConfigError("t: sample times must be finite and strictly increasing")
    one_d = e.ndim == 1
    if one_d:
        e = e[:, None]
    if e.ndim != 2 or e.shape[0] != t.size:
        raise ConfigError(f"e: must have shape (len(t),) or (len(t), N) = ({t.size}, N) (got {np.shape(e)})")
    if not np.all(np.isfinite(e)):
        raise ConfigError("e: must be finite (a diverged run has no recovery metrics)")
    if isinstance(t_change, bool) or not isinstance(t_change, (int, float, np.floating, np.integer)) \
            or not math.isfinite(float(t_change)):
        raise ConfigError(f"t_change: must be a finite number of seconds (got {t_change!r})")
    t_change = float(t_change)
    if t_change > t[-1]:
        raise ConfigError(f"t_change: {t_change:g} s is after the last sample ({t[-1]:g} s)")
    k0 = int(np.searchsorted(t, t_change, side="left"))
    return t, e, k0, one_d


def peak_after(t, e, t_change) -> np.ndarray | float:
    """``max |e|`` over the samples ``t >= t_change`` (per column of a 2-D ``e``; a float for a 1-D ``e``)."""
    t, e, k0, one_d = _check(t, e, t_change)
    out = np.max(np.abs(e[k0:]), axis=0)
    return float(out[0]) if one_d else out


def recovery_time(t, e, t_change, tol) -> np.ndarray | float:
    """Time from ``t_change`` until ``|e|`` is below ``tol`` (strictly) at every later sample, s.

    ``tol`` is a number or one per column of ``e`` (> 0). 0 when ``|e| < tol`` from the first sample
    ``>= t_change`` on; ``inf`` when the last sample is not below ``tol``. Otherwise the time of the first
    sample of the final below-tolerance stretch minus ``t_change`` (resolution: the sample spacing).
    """
    t, e, k0, one_d = _check(t, e, t_change)
    tol_a = np.asarray(tol, dtype=float)
    if tol_a.ndim == 0:
        tol_a = np.full(e.shape[1], float(tol_a))
    if tol_a.shape != (e.shape[1],):
        raise ConfigError(f"tol: must be a number or one value per joint ({e.shape[1]}) (got shape {tol_a.shape})")
    if not np.all(np.isfinite(tol_a)) or np.any(tol_a <= 0):
        raise ConfigError(f"tol: must be finite and > 0 (got {tol_a.tolist()})")
    a = np.abs(e[k0:])
    out = np.empty(e.shape[1])
    for j in range(e.shape[1]):
        bad = np.flatnonzero(a[:, j] >= tol_a[j])
        if bad.size == 0:
            out[j] = 0.0
        elif bad[-1] == a.shape[0] - 1:
            out[j] = math.inf
        else:
            out[j] = max(t[k0 + bad[-1] + 1] - float(t_change), 0.0)
    return float(out[0]) if one_d else out


def pickup_metrics(t, e, t_change, *, factor: float = DEFAULT_TOL_FACTOR,
                   floor: float = DEFAULT_TOL_FLOOR) -> dict[str, list[float]]:
    """``{max_e_q_after_change, recovery_time, recovery_tol}`` per joint (lists), with the tolerance of the
    module docstring: ``max(factor * max_{t < t_change} |e_i|, floor)``."""
    for name, v in (("factor", factor), ("floor", floor)):
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v <= 0:
            raise ConfigError(f"{name}: must be a finite number > 0 (got {v!r})")
    t, e, k0, _ = _check(t, e, t_change)
    before = np.max(np.abs(e[:k0]), axis=0) if k0 > 0 else np.zeros(e.shape[1])
    tol = np.maximum(factor * before, floor)
    return {"max_e_q_after_change": peak_after(t, e, t_change).tolist(),
            "recovery_time": recovery_time(t, e, t_change, tol).tolist(),
            "recovery_tol": tol.tolist()}
