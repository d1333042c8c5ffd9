"""manipctl: decentralized and hierarchical robust control of robot manipulators.

The pipeline (see docs/architecture.md):
robot file -> Robot -> IntegratedModel -> Decomposition -> ControllerDesign + Certificate
-> SimResult -> run folder / report.
"""

from __future__ import annotations

from manipctl.errors import ConfigError, DesignError, ManipctlError, RobotFileError, SimulationError

__version__ = "0.1.0"

__all__ = [
    "__version__",
    "ManipctlError",
    "RobotFileError",
    "ConfigError",
    "DesignError",
    "SimulationError",
]
