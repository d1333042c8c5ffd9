"""Run results: the SimResult type, per-joint metrics and run folders (NetCDF + JSON, atomic writes)."""

from __future__ import annotations

from manipctl.results.metrics import METRIC_NAMES, compute_metrics, metrics_table
from manipctl.results.store import load_decomposition, load_design, read_run, write_run
from manipctl.simulation.result import SimResult

__all__ = ["METRIC_NAMES", "SimResult", "compute_metrics", "metrics_table", "load_decomposition", "load_design",
           "read_run", "write_run"]
