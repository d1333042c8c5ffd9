"""Per-joint run metrics (methods §9.2), computed by ONE running accumulator.

The metrics of a run are the simulation loop's own accumulator (:func:`accumulate`, called at every
control sample; no time series kept in a batch): a :class:`~manipctl.simulation.result.SimResult` of
:func:`manipctl.simulation.simulate` carries it and :func:`compute_metrics` only finalises it. A run read
back from disk (or any result without the loop's accumulator) runs the same compiled :func:`accumulate`
over its stored time series (:func:`metrics_from_series`), which gives the same numbers: the loop
accumulates exactly the values it logs (tests/simulation/test_metrics_once.py). So a batch run one
scenario per thread has the single runs' metrics bit for bit. The lane-blocked batches
(:mod:`manipctl.simulation.lanes`) carry a lane-form twin of it, statement for statement the same
arithmetic (their metrics differ from single runs by the plant's round-off only).

Conventions
-----------
Every statistic is over the run's control samples k = 0 .. n-1 (t_k = k T), each standing for the
interval [t_k, t_k + T) on which its control is held; a diverged run's statistics cover its valid
samples. Errors are true (not measured) ``x - x_d``; ``u`` is the applied voltage (after delay and
saturation).

=====================  ======================================================  ======
name                   definition                                              unit
=====================  ======================================================  ======
``max_e_q``            max_k |e_q|                                             rad
``rms_e_q``            sqrt(mean_k e_q^2)                                      rad
``max_e_qd``, ...      same for e_qd, e_qdd                                    rad/s, rad/s^2
``final_e_q``          e_q at the last sample (signed)                         rad
``final_e_qd``         e_qd at the last sample (signed)                        rad/s
``max_u``, ``rms_u``   of the applied voltage                                  V
``frac_saturated``     fraction of samples whose voltage was clipped           -
``time_outside``       T x number of samples outside the boundary layer        s
``layer_exits``        number of inside -> outside transitions (a run that     -
                       starts outside counts one)
``tv_u_per_s``         sum_k |u_k - u_{k-1}| / ((n - 1) T): total variation    V/s
                       of u per second (a chattering measure)
``peak_current``       max_k |i_a| (the true armature current)                 A
``peak_torque``        max_k K_a |i_a|: the motor's torque at its shaft        N m
``frac_current_       fraction of samples with |i_a| >= I_ref, the drive's     -
limited``              current limit (else the robot file's rating; none: 0)
=====================  ======================================================  ======

Besides the per-joint metrics, every metrics dict has ``current_limit_exceeded`` (bool): some joint's
current reached its drive's limit at a sample (with a limit, the current saturates there: the drive
could not deliver what the voltage asked for), or, without a limit, exceeded its rating. The limit and
K_a are the motor table's rows :data:`~manipctl.simulation.plant.MOT_IREF` and
:data:`~manipctl.simulation.plant.MOT_KA`; a stored run keeps them in its ``drive_currents`` attribute.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from manipctl._jit.options import JIT as _JIT, JIT_INLINE as _JIT_INLINE

__all__ = [
    "METRIC_NAMES",
    "METRIC_UNITS",
    "N_ACC",
    "accumulate",
    "compute_metrics",
    "drive_currents_attr",
    "finalize",
    "metrics_from_series",
    "metrics_to_dict",
    "metrics_to_dicts",
    "new_accumulator",
]

(A_MAXEQ, A_SSEQ, A_MAXEQD, A_SSEQD, A_MAXEQDD, A_SSEQDD, A_MAXU, A_SSU, A_NSAT, A_NOUT, A_NEXIT,
 A_TV, A_LASTFLAG, A_LASTU, A_FINALEQ, A_FINALEQD, A_N, A_MAXI, A_MAXTAU, A_NILIM) = range(20)
N_ACC = 20

# the motor-table rows the accumulator reads (manipctl.simulation.plant.MOT_IREF, MOT_KA; not imported:
# this module must stay free of the plant's compiled kernels)
_MOT_IREF, _MOT_KA = 9, 10

METRIC_NAMES: tuple[str, ...] = ("max_e_q", "rms_e_q", "max_e_qd", "rms_e_qd", "max_e_qdd", "rms_e_qdd",
                                 "final_e_q", "final_e_qd", "max_u", "rms_u", "frac_saturated",
                                 "time_outside", "layer_exits", "tv_u_per_s", "peak_current", "peak_torque",
                                 "frac_current_limited")
METRIC_UNITS: dict[str, str] = {"max_e_q": "rad", "rms_e_q": "rad", "max_e_qd": "rad/s", "rms_e_qd": "rad/s",
                                "max_e_qdd": "rad/s^2", "rms_e_qdd": "rad/s^2", "final_e_q": "rad",
                                "final_e_qd": "rad/s", "max_u": "V", "rms_u": "V", "frac_saturated": "1",
                                "time_outside": "s", "layer_exits": "1", "tv_u_per_s": "V/s",
                                "peak_current": "A", "peak_torque": "N m", "frac_current_limited": "1"}


def new_accumulator(n: int) -> np.ndarray:
    """A zeroed accumulator, shape (N_ACC, N)."""
    return np.zeros((N_ACC, n))


@njit(**_JIT_INLINE)
def accumulate(acc, k, eq, eqd, eqdd, u, flags, sat, ia, mot):
    """Add control sample ``k`` (0, 1, ...; in order) to ``acc`` (N_ACC, N). Vectors are (N,); ``ia`` the
    true armature currents, ``mot`` the motor table (its rows I_ref and K_a are read)."""
    n = eq.shape[0]
    for i in range(n):
        a = abs(ia[i])
        acc[A_MAXI, i] = max(acc[A_MAXI, i], a)
        acc[A_MAXTAU, i] = max(acc[A_MAXTAU, i], mot[_MOT_KA, i] * a)
        if a >= mot[_MOT_IREF, i]:
            acc[A_NILIM, i] += 1.0
        a = abs(eq[i])
        acc[A_MAXEQ, i] = max(acc[A_MAXEQ, i], a)
        acc[A_SSEQ, i] += eq[i] * eq[i]
        a = abs(eqd[i])
        acc[A_MAXEQD, i] = max(acc[A_MAXEQD, i], a)
        acc[A_SSEQD, i] += eqd[i] * eqd[i]
        a = abs(eqdd[i])
        acc[A_MAXEQDD, i] = max(acc[A_MAXEQDD, i], a)
        acc[A_SSEQDD, i] += eqdd[i] * eqdd[i]
        a = abs(u[i])
        acc[A_MAXU, i] = max(acc[A_MAXU, i], a)
        acc[A_SSU, i] += u[i] * u[i]
        if sat[i] != 0.0:
            acc[A_NSAT, i] += 1.0
        if flags[i] != 0.0:
            acc[A_NOUT, i] += 1.0
            if k == 0 or acc[A_LASTFLAG, i] == 0.0:
                acc[A_NEXIT, i] += 1.0
        if k > 0:
            acc[A_TV, i] += abs(u[i] - acc[A_LASTU, i])
        acc[A_LASTFLAG, i] = flags[i]
        acc[A_LASTU, i] = u[i]
        acc[A_FINALEQ, i] = eq[i]
        acc[A_FINALEQD, i] = eqd[i]
        acc[A_N, i] += 1.0


def finalize(acc: np.ndarray, control_period: float) -> np.ndarray:
    """Metrics from an accumulator: array (len(METRIC_NAMES), N) in the order of :data:`METRIC_NAMES`.

    ``acc`` may be a stack of accumulators, (..., N_ACC, N) -> (..., len(METRIC_NAMES), N) (a batch's
    (S, N_ACC, N)): the arithmetic is elementwise, so each row equals its own accumulator's result.
    """
    acc = np.asarray(acc, dtype=float)
    n = acc[..., A_N, :]
    safe = np.where(n > 0, n, 1.0)
    span = np.where(n > 1, (n - 1.0) * control_period, np.inf)
    out = np.stack([
        acc[..., A_MAXEQ, :], np.sqrt(acc[..., A_SSEQ, :] / safe), acc[..., A_MAXEQD, :],
        np.sqrt(acc[..., A_SSEQD, :] / safe), acc[..., A_MAXEQDD, :], np.sqrt(acc[..., A_SSEQDD, :] / safe),
        acc[..., A_FINALEQ, :], acc[..., A_FINALEQD, :], acc[..., A_MAXU, :], np.sqrt(acc[..., A_SSU, :] / safe),
        acc[..., A_NSAT, :] / safe, acc[..., A_NOUT, :] * control_period, acc[..., A_NEXIT, :],
        acc[..., A_TV, :] / span, acc[..., A_MAXI, :], acc[..., A_MAXTAU, :], acc[..., A_NILIM, :] / safe], axis=-2)
    return out


def compute_metrics(result) -> dict:
    """Metrics of a :class:`~manipctl.simulation.result.SimResult` (or a stored run) as a dict.

    A result of the simulator carries the loop's accumulator: it is finalised, the time series are not
    read. Otherwise the metrics are computed from the stored time series (:func:`metrics_from_series`).

    Returns
    -------
    dict
        ``{"joints": [...], "units": {...}, "status": str, "n_samples": int,
        name: [per-joint values] for name in METRIC_NAMES}``.
    """
    from manipctl.simulation.result import SimResult

    acc = getattr(result, "_accumulator", None) if isinstance(result, SimResult) else None
    if acc is not None:
        tc = float(result._attr("control_period"))
        return metrics_to_dict(finalize(acc, tc), result.joints, result.status, int(result.time.shape[0]))
    return metrics_from_series(result)


def metrics_from_series(result) -> dict:
    """:func:`compute_metrics` from a run's time series (the errors, the applied voltage and the two flags
    of every stored sample), ignoring any accumulator the result carries."""
    from manipctl.simulation.result import SimResult

    if isinstance(result, SimResult):  # its arrays directly: no Dataset needs to be assembled
        r = result
        acc = _accumulate_arrays(r["q"] - r["q_d"], r["qd"] - r["qd_d"], r["qdd"] - r["qdd_d"], r["u"],
                                 r["outside_layer"], r["saturated"], r["i_a"], _drive_rows(_stored_attr(r), len(r.joints)))
        tc = float(r._attr("control_period"))
        return metrics_to_dict(finalize(acc, tc), r.joints, r.status, int(r["q"].shape[0]))
    ds = result.dataset
    acc = accumulate_dataset(ds)
    tc = float(ds.attrs["control_period"])
    return metrics_to_dict(finalize(acc, tc), list(ds["joint"].values), result.status, int(ds.sizes["time"]))


def accumulate_dataset(ds) -> np.ndarray:
    """Run :func:`accumulate` over a run's time series (xarray Dataset with the SimResult layout)."""
    n = int(ds.sizes["joint"])
    return _accumulate_arrays((ds["q"] - ds["q_d"]).values, (ds["qd"] - ds["qd_d"]).values,
                              (ds["qdd"] - ds["qdd_d"]).values, ds["u"].values, ds["outside_layer"].values,
                              ds["saturated"].values, ds["i_a"].values,
                              _drive_rows(ds.attrs.get("drive_currents"), n))


def drive_currents_attr(current_limit, current_reference, torque_constant) -> dict:
    """The run attribute ``drive_currents`` (JSON-ready; None where a limit is inf): what the accumulator's
    current metrics of a stored run are computed against."""
    def plain(v):
        return [None if not math.isfinite(float(x)) else float(x) for x in np.asarray(v, dtype=float).ravel()]

    return {"current_limit": plain(current_limit), "current_reference": plain(current_reference),
            "torque_constant": plain(torque_constant)}


def _stored_attr(result):
    try:
        return result._attr("drive_currents")
    except KeyError:
        return None


def _drive_rows(attr, n: int) -> np.ndarray:
    """A motor-table stand-in (11, N) whose rows I_ref and K_a are the stored ``drive_currents`` attribute
    (a dict or its JSON text; absent, from a run written before it existed: I_ref inf, K_a NaN)."""
    import json

    if isinstance(attr, (str, bytes)):
        attr = json.loads(attr)
    mot = np.full((11, n), np.nan)
    mot[_MOT_IREF] = np.inf
    if isinstance(attr, dict):
        ref = attr.get("current_reference") or [None] * n
        ka = attr.get("torque_constant") or [None] * n
        mot[_MOT_IREF] = [np.inf if v is None else float(v) for v in ref]
        mot[_MOT_KA] = [np.nan if v is None else float(v) for v in ka]
    return mot


def _accumulate_arrays(eq, eqd, eqdd, u, fl, sat, ia, mot) -> np.ndarray:
    """:func:`accumulate` over (n_t, N) arrays of the errors, the voltage, the two flags and the current."""
    eq = np.ascontiguousarray(eq)
    eqd = np.ascontiguousarray(eqd)
    eqdd = np.ascontiguousarray(eqdd)
    u = np.ascontiguousarray(u, dtype=float)
    fl = np.ascontiguousarray(fl, dtype=float)
    sat = np.ascontiguousarray(sat, dtype=float)
    ia = np.ascontiguousarray(ia, dtype=float)
    mot = np.ascontiguousarray(mot, dtype=float)
    acc = new_accumulator(eq.shape[1])
    _accumulate_series(acc, eq, eqd, eqdd, u, fl, sat, ia, mot)
    return acc


@njit(**_JIT)
def _accumulate_series(acc, eq, eqd, eqdd, u, fl, sat, ia, mot):
    for k in range(eq.shape[0]):
        accumulate(acc, k, eq[k], eqd[k], eqdd[k], u[k], fl[k], sat[k], ia[k], mot)


def metrics_to_dict(values: np.ndarray, joints: list[str], status: str, n_samples: int) -> dict:
    """Pack a (len(METRIC_NAMES), N) array as the JSON-ready dict of :func:`compute_metrics`."""
    return metrics_to_dicts(np.asarray(values, dtype=float)[None], joints, [status], [n_samples])[0]


def metrics_to_dicts(values: np.ndarray, joints: list[str], statuses: list[str], n_samples) -> list[dict]:
    """:func:`metrics_to_dict` of a stack: ``values`` (S, len(METRIC_NAMES), N), one status and sample
    count per row; one dict per row (non-finite values as None)."""
    values = np.asarray(values, dtype=float)
    rows = values.tolist()
    finite = np.isfinite(values).all(axis=(1, 2)).tolist()
    names = [str(j) for j in joints]
    out = []
    for s, vals in enumerate(rows):
        d: dict = {"joints": list(names), "units": dict(METRIC_UNITS), "status": statuses[s],
                   "n_samples": int(n_samples[s])}
        if not finite[s]:
            vals = [[v if math.isfinite(v) else None for v in row] for row in vals]
        d.update(zip(METRIC_NAMES, vals))
        d["current_limit_exceeded"] = any(v is not None and v > 0.0 for v in d["frac_current_limited"])
        out.append(d)
    return out
