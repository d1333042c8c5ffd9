"""manipctl: decentralized and hierarchical robust control of robot manipulators.

The pipeline (see docs/architecture.md):
robot file -> Robot -> IntegratedModel -> Decomposition -> ControllerDesign + Certificate
-> SimResult -> run folder / report.

The public API is importable from here (``from manipctl import load_robot, simulate``); each name is
loaded on first use, so ``import manipctl`` itself stays cheap (no numba, no scipy) and changes
nothing: no environment variables, no numba settings. For 512-bit vectors on AVX-512 CPUs call
:func:`configure_simd` first (the ``manipctl`` command does; see :mod:`manipctl._jit.simd`).
"""

from __future__ import annotations

import types
from typing import TYPE_CHECKING

import manipctl.design as _design_package  # cheap: the package loads its names on first use
from manipctl._lazy import lazy_attributes
from manipctl.errors import ConfigError, DesignError, ManipctlError, RobotFileError, SimulationError

__version__ = "0.1.0"

#: public name -> (module, attribute), imported on first access
_LAZY = {
    "load_robot": ("manipctl.description", "load_robot"),
    "build_model": ("manipctl.dynamics.integrated", "build_model"),
    "region_from_trajectory": ("manipctl.decomposition", "region_from_trajectory"),
    "decompose": ("manipctl.decomposition", "decompose"),
    "design_for_robot": ("manipctl.design", "design_for_robot"),
    "DesignOptions": ("manipctl.design", "DesignOptions"),
    "thesis_move": ("manipctl.trajectory", "thesis_move"),
    "simulate": ("manipctl.simulation", "simulate"),
    "simulate_batch": ("manipctl.simulation", "simulate_batch"),
    "Scenario": ("manipctl.simulation", "Scenario"),
    "SimResult": ("manipctl.results", "SimResult"),
    "read_run": ("manipctl.results", "read_run"),
    "write_run": ("manipctl.results", "write_run"),
    "configure_simd": ("manipctl._jit.simd", "configure_simd"),
    "simd_status": ("manipctl._jit.simd", "status"),
}

__all__ = [
    "__version__",
    "design",
    *_LAZY,
    "ManipctlError",
    "RobotFileError",
    "ConfigError",
    "DesignError",
    "SimulationError",
]

if TYPE_CHECKING:  # for type checkers and IDEs; at run time the names come from __getattr__
    from manipctl.decomposition import decompose, region_from_trajectory
    from manipctl.description import load_robot
    from manipctl.design import DesignOptions, design_for_robot
    from manipctl.dynamics.integrated import build_model
    from manipctl.results import SimResult, read_run, write_run
    from manipctl._jit.simd import configure_simd
    from manipctl._jit.simd import status as simd_status
    from manipctl.simulation import Scenario, simulate, simulate_batch
    from manipctl.trajectory import thesis_move


class _DesignPackage(types.ModuleType):
    """``manipctl.design`` is the design subpackage *and*, called, the function ``design(...)``.

    Python binds an imported subpackage to its parent's attribute of the same name, so the function
    :func:`manipctl.design.api.design` cannot be ``manipctl.design`` itself; calling the package calls
    it: ``from manipctl import design; design(decomposition, "local", trajectory)``.
    """

    def __call__(self, *args, **kwargs):
        from manipctl.design.api import design as _design

        return _design(*args, **kwargs)


_design_package.__class__ = _DesignPackage
design = _design_package


# lazy access to the public API (importing manipctl stays cheap: no numba, no scipy)
__getattr__, __dir__ = lazy_attributes(__name__, globals(), _LAZY)
