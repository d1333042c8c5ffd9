"""Per-joint run metrics (methods §9.2) and their tables.

The metrics (including the drive-current metrics ``peak_current``, ``peak_torque``,
``frac_current_limited`` and the run's ``current_limit_exceeded``) are computed by the simulation loop's
running accumulator, which lives with the loop in
:mod:`manipctl.simulation.metrics` (the conventions and the table of every metric are documented
there): :func:`compute_metrics` finalises a result's accumulator, or accumulates a stored run's time
series. They are importable from here as before; this module adds :func:`metrics_table`.
"""

from __future__ import annotations

from manipctl.simulation.metrics import (
    A_FINALEQ,
    A_FINALEQD,
    A_LASTFLAG,
    A_LASTU,
    A_MAXEQ,
    A_MAXEQD,
    A_MAXEQDD,
    A_MAXI,
    A_MAXTAU,
    A_MAXU,
    A_N,
    A_NEXIT,
    A_NILIM,
    A_NOUT,
    A_NSAT,
    A_SSEQ,
    A_SSEQD,
    A_SSEQDD,
    A_SSU,
    A_TV,
    METRIC_NAMES,
    METRIC_UNITS,
    N_ACC,
    accumulate,
    accumulate_dataset,
    compute_metrics,
    finalize,
    metrics_from_series,
    metrics_to_dict,
    metrics_to_dicts,
    new_accumulator,
)

__all__ = [
    "A_FINALEQ", "A_FINALEQD", "A_LASTFLAG", "A_LASTU", "A_MAXEQ", "A_MAXEQD", "A_MAXEQDD", "A_MAXI", "A_MAXTAU",
    "A_MAXU", "A_N", "A_NEXIT", "A_NILIM", "A_NOUT", "A_NSAT", "A_SSEQ", "A_SSEQD", "A_SSEQDD", "A_SSU", "A_TV",
    "METRIC_NAMES",
    "METRIC_UNITS",
    "N_ACC",
    "accumulate",
    "accumulate_dataset",
    "compute_metrics",
    "finalize",
    "metrics_from_series",
    "metrics_table",
    "metrics_to_dict",
    "metrics_to_dicts",
    "new_accumulator",
]


def metrics_table(rows: list[dict]) -> object:
    """Per-scenario metric dicts as a flat table (pandas DataFrame if pandas is installed, else a list
    of flat dicts with keys like ``max_e_q[shoulder]``)."""
    flat = []
    for r in rows:
        d = {k: v for k, v in r.items() if not isinstance(v, (list, dict))}
        for name in METRIC_NAMES:
            for j, v in zip(r["joints"], r[name]):
                d[f"{name}[{j}]"] = v
        flat.append(d)
    try:
        import pandas as pd
    except ImportError:  # pragma: no cover
        return flat
    return pd.DataFrame(flat)
