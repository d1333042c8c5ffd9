"""Run results: the SimResult type, per-joint metrics and run folders (NetCDF + JSON, atomic writes).

The names below are loaded on first use, so the light modules of this package (:mod:`.atomic`,
:mod:`.folders`) can be imported without xarray and pandas (a campaign's Dask workers do).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from manipctl._lazy import lazy_attributes

#: public name -> module, imported on first access
_LAZY = {
    "METRIC_NAMES": "manipctl.results.metrics",
    "compute_metrics": "manipctl.results.metrics",
    "metrics_table": "manipctl.results.metrics",
    "load_decomposition": "manipctl.results.store",
    "load_design": "manipctl.results.store",
    "read_run": "manipctl.results.store",
    "write_run": "manipctl.results.store",
    "SimResult": "manipctl.simulation.result",
}

__all__ = ["METRIC_NAMES", "SimResult", "compute_metrics", "metrics_table", "load_decomposition", "load_design",
           "read_run", "write_run"]

if TYPE_CHECKING:
    from manipctl.results.metrics import METRIC_NAMES, compute_metrics, metrics_table
    from manipctl.results.store import load_decomposition, load_design, read_run, write_run
    from manipctl.simulation.result import SimResult


__getattr__, __dir__ = lazy_attributes(__name__, globals(), _LAZY)
