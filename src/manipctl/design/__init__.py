"""Controller design: the frozen designs with their certificates, and the mathematical primitives.

``design(decomposition, options, trajectory)`` (``api``) dispatches to ``decentralized`` (linear, pd,
local, global), ``hierarchical`` (hier1, hier2) and ``centralized``; ``options`` holds every choice;
``types`` the frozen results; ``runtime`` the flat arrays handed to the compiled simulator.

Modules
-------
lyapunov
    The ONE owner of the sign convention ``A^T P + P A = -Q`` (``Q > 0``, ``A`` Hurwitz).
linear
    Companion-form pole placement (spec §4.1), general pole placement and LQR (centralized
    design, spec §6), PD baseline, pole-choice warnings, error scaling (spec Q9).
robust
    Corless-Leitmann saturating law, scalar and vector, both switching-surface variants
    (spec §4.1, §4.3, Q4), and the CL lemma.
certificate
    Comparison and test matrices ``C``, ``W_L``, ``W_G``, ``W_H2``, the implicit bound solver
    (``rho_0``, ``rho_G``), M-matrix tools and the ultimate-boundedness radii (spec §4.3, §5,
    §6, §7).

All functions are pure, operate on small numpy arrays in the subsystem-major ordering of the
spec, and raise :class:`manipctl.errors.DesignError` on input they cannot process.
"""

from __future__ import annotations

from manipctl.design import certificate, linear, lyapunov, robust
from manipctl.design.api import DesignBundle, default_trajectory, design, design_for_robot
from manipctl.design.options import CONTROLLERS, THESIS_EPS, THESIS_EPS_SETS, DesignOptions
from manipctl.design.types import Certificate, ControllerDesign, SubsystemDesign

__all__ = ["certificate", "linear", "lyapunov", "robust", "design", "design_for_robot", "DesignBundle",
           "DesignOptions", "ControllerDesign", "Certificate", "SubsystemDesign", "CONTROLLERS", "THESIS_EPS",
           "THESIS_EPS_SETS", "default_trajectory"]
