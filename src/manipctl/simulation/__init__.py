"""Sampled-data closed-loop simulation: engine, compiled controllers and plant, scenarios, batches, and
what a run yields: :class:`~manipctl.simulation.result.SimResult` (``result``) and its metric
accumulator (``metrics``).

>>> from manipctl.simulation import simulate, Scenario
>>> result = simulate("puma3", design, Scenario(payload=10.0))      # doctest: +SKIP

Names are loaded on first use (PEP 562), like :mod:`manipctl.design`: a submodule such as
``manipctl.simulation.result`` or ``manipctl.simulation.metrics`` imports without the engine.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING

_LAZY = {
    "DesignLike": "manipctl.simulation.engine",
    "ParameterScale": "manipctl.simulation.scenario",
    "Scenario": "manipctl.simulation.scenario",
    "SimResult": "manipctl.simulation.result",
    "simulate": "manipctl.simulation.engine",
    "simulate_batch": "manipctl.simulation.batch",
    "simulate_reference": "manipctl.simulation.reference",
}

__all__ = [
           "DesignLike",
           "ParameterScale",
           "Scenario",
           "SimResult",
           "simulate",
           "simulate_batch",
           "simulate_reference",
]

if TYPE_CHECKING:  # pragma: no cover
    from manipctl.simulation.batch import simulate_batch  # noqa: F401
    from manipctl.simulation.engine import DesignLike, simulate  # noqa: F401
    from manipctl.simulation.reference import simulate_reference  # noqa: F401
    from manipctl.simulation.result import SimResult  # noqa: F401
    from manipctl.simulation.scenario import ParameterScale, Scenario  # noqa: F401


def __getattr__(name: str):
    target = _LAZY.get(name)
    if target is None:
        raise AttributeError(f"module 'manipctl.simulation' has no attribute {name!r}")
    value = getattr(importlib.import_module(target), name)
    globals()[name] = value
    return value


def __dir__():
    return sorted(set(globals()) | set(__all__))
