"""Sampled-data closed-loop simulation: engine, compiled controllers and plant, scenarios, batches.

>>> from manipctl.simulation import simulate, Scenario
>>> result = simulate("puma3", design, Scenario(payload=10.0))      # doctest: +SKIP
"""

from __future__ import annotations

from manipctl.results.simresult import SimResult
from manipctl.simulation.batch import simulate_batch
from manipctl.simulation.engine import DesignLike, simulate
from manipctl.simulation.reference import simulate_reference
from manipctl.simulation.scenario import ParameterScale, Scenario

__all__ = [
           "DesignLike",
           "ParameterScale",
           "Scenario",
           "SimResult",
           "simulate",
           "simulate_batch",
           "simulate_reference",
]
