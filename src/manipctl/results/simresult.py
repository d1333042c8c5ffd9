"""The result of one simulation run, :class:`SimResult`: defined with the simulator that builds it, in
:mod:`manipctl.simulation.result` (a lower layer than results), and importable from here as before."""

from __future__ import annotations

from manipctl.simulation.result import STATUSES, VARIABLE_UNITS, SimResult, build_result

__all__ = ["STATUSES", "VARIABLE_UNITS", "SimResult", "build_result"]
