"""Controller design: the frozen designs with their certificates, and the mathematical primitives.

``design(decomposition, options, trajectory)`` (``api``) dispatches to ``decentralized`` (linear, pd,
local, global), ``hierarchical`` (hier1, hier2) and ``centralized``; ``options`` holds every choice;
``types`` the frozen results; ``runtime`` the flat arrays handed to the compiled simulator.

Modules
-------
lyapunov
    The ONE owner of the sign convention ``A^T P + P A = -Q`` (``Q > 0``, ``A`` Hurwitz).
linear
    Companion-form pole placement (methods §4.1), general pole placement and LQR (centralized
    design, methods §6), PD baseline, pole-choice warnings, error scaling (methods §12.9).
robust
    Corless-Leitmann saturating law, scalar and vector, both switching-surface variants
    (methods §4.1, §4.3, §12.4), and the CL lemma.
certificate
    Comparison and test matrices ``C``, ``W_L``, ``W_G``, ``W_H2``, the implicit bound solver
    (``rho_0``, ``rho_G``), M-matrix tools and the ultimate-boundedness radii (methods §4.3, §5,
    §6, §7).

All functions are pure, operate on small numpy arrays in the subsystem-major ordering of the
spec, and raise :class:`manipctl.errors.DesignError` on input they cannot process.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from manipctl._lazy import lazy_attributes

# Names are loaded on first use (PEP 562): the simulator imports only ``manipctl.design.runtime``, and
# importing this package eagerly would pull in scipy.signal / scipy.stats (~0.6 s) for every run.
_LAZY = {
    "certificate": "manipctl.design.certificate", "linear": "manipctl.design.linear",
    "lyapunov": "manipctl.design.lyapunov", "robust": "manipctl.design.robust",
    "DesignBundle": "manipctl.design.api", "default_trajectory": "manipctl.trajectory",
    "robot_default_trajectory": "manipctl.trajectory",
    "design": "manipctl.design.api", "design_for_robot": "manipctl.design.api",
    "CONTROLLERS": "manipctl.design.options", "THESIS_EPS": "manipctl.design.options",
    "THESIS_EPS_SETS": "manipctl.design.options", "DesignOptions": "manipctl.design.options",
    "Certificate": "manipctl.design.types", "ControllerDesign": "manipctl.design.types",
    "SubsystemDesign": "manipctl.design.types",
}

__all__ = ["certificate", "linear", "lyapunov", "robust", "design", "design_for_robot", "DesignBundle",
           "DesignOptions", "ControllerDesign", "Certificate", "SubsystemDesign", "CONTROLLERS", "THESIS_EPS",
           "THESIS_EPS_SETS", "default_trajectory", "robot_default_trajectory"]

if TYPE_CHECKING:  # pragma: no cover
    from manipctl.design import certificate, linear, lyapunov, robust  # noqa: F401
    from manipctl.design.api import DesignBundle, design, design_for_robot  # noqa: F401
    from manipctl.trajectory import default_trajectory, robot_default_trajectory  # noqa: F401
    from manipctl.design.options import CONTROLLERS, THESIS_EPS, THESIS_EPS_SETS, DesignOptions  # noqa: F401
    from manipctl.design.types import Certificate, ControllerDesign, SubsystemDesign  # noqa: F401


__getattr__, __dir__ = lazy_attributes(__name__, globals(), _LAZY)
