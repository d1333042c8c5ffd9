"""manipctl: decentralized and hierarchical robust control of robot manipulators.

The pipeline (see docs/architecture.md):
robot file -> Robot -> IntegratedModel -> Decomposition -> ControllerDesign + Certificate
-> SimResult -> run folder / report.
"""

from __future__ import annotations

from manipctl import simd as _simd
from manipctl.errors import ConfigError, DesignError, ManipctlError, RobotFileError, SimulationError

_simd.configure()  # before any kernel is decorated: 512-bit vectors on AVX-512 CPUs (manipctl.simd)

__version__ = "0.1.0"

__all__ = [
    "__version__",
    "load_robot",
    "build_model",
    "design",
    "design_for_robot",
    "DesignOptions",
    "simulate",
    "simulate_batch",
    "Scenario",
    "ManipctlError",
    "RobotFileError",
    "ConfigError",
    "DesignError",
    "SimulationError",
]


_LAZY = {
    "load_robot": ("manipctl.description", "load_robot"),
    "build_model": ("manipctl.dynamics.integrated", "build_model"),
    "design": ("manipctl.design", "design"),
    "design_for_robot": ("manipctl.design", "design_for_robot"),
    "DesignOptions": ("manipctl.design", "DesignOptions"),
    "simulate": ("manipctl.simulation", "simulate"),
    "simulate_batch": ("manipctl.simulation", "simulate_batch"),
    "Scenario": ("manipctl.simulation", "Scenario"),
}


def __getattr__(name: str):
    """Lazy access to the public API (importing manipctl stays cheap: no numba, no scipy)."""
    if name in _LAZY:
        import importlib

        mod, attr = _LAZY[name]
        return getattr(importlib.import_module(mod), attr)
    raise AttributeError(f"module 'manipctl' has no attribute {name!r}")
