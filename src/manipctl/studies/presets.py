"""Named presets of the case studies: design-option sets (methods §13.3) and structural perturbations (methods §7.4).

Design-option presets
---------------------
``literal``
    The thesis's method as written: separate element bounds (methods §3.2, §12.5 faithful default), no error
    scaling (Q_i = q I_3 in original units), constant boundary layers eps_i (the thesis sets). The
    reference values of an independent prototype (methods §13.2) say that on ``puma3`` 0-20 kg this design has
    no certificate and its closed loop diverges.
``documented``
    The options of methods §13.3 that make the robust laws effective: affine-in-b (ratio) bounds, error
    scaling with omega_c = 100 rad/s and the sampling-aware boundary layer eps_i(t) = rho_i^2 / g_i.
    No feed-forward (studies add ``feedforward: true`` where they compare with it).

A preset only fills :class:`~manipctl.design.options.DesignOptions` fields; a case's own ``options``
override it.

Structural perturbations (methods §7.4, §12.14)
-----------------------------------------
The plant's interconnections A_ij, B_ij (i != j) are multiplied by E_ij; the diagonal is ignored.

====  =====================================  ==============================================
S0    E_ij = 1                               nominal
S1    E_ij = 0.5                             interconnections halved
S2    E_ij = 0                               fully decoupled
S3    E_1j = E_j1 = 0, others 1              joint 1 decoupled, joints 2 <-> 3 kept
S4    E_ij = 1.5                             outside the design bounds (robustness margin)
====  =====================================  ==============================================
"""

from __future__ import annotations

import numpy as np

from manipctl.errors import ConfigError

__all__ = ["OPTION_PRESETS", "PERTURBATION_PRESETS", "perturbation_description", "perturbation_preset"]

#: Design-option presets (DesignOptions fields); see the module docstring.
OPTION_PRESETS: dict[str, dict] = {
    "literal": {"bounds": "element", "error_scaling": None, "boundary_layer": "constant"},
    "documented": {"bounds": "ratio", "error_scaling": 100.0, "boundary_layer": "sampled"},
}

#: One-line descriptions of the structural perturbation presets.
PERTURBATION_PRESETS: dict[str, str] = {
    "S0": "E = 1 (nominal interconnections)",
    "S1": "E_ij = 0.5 (interconnections halved)",
    "S2": "E = 0 (fully decoupled)",
    "S3": "E_1j = E_j1 = 0 (joint 1 decoupled, 2<->3 kept)",
    "S4": "E_ij = 1.5 (outside the design bounds)",
}


def perturbation_preset(name: str, n: int) -> np.ndarray:
    """The interconnection matrix E of preset ``name`` for an ``n``-joint arm.

    Parameters
    ----------
    name : {'S0', 'S1', 'S2', 'S3', 'S4'}
    n : int
        Number of joints (>= 1; S3 needs n >= 2 to mean anything, for n = 1 it equals S0).

    Returns
    -------
    ndarray, shape (n, n)
        E with ones on the diagonal (the diagonal is ignored by the plant).

    Raises
    ------
    ConfigError
        If ``name`` is not a preset.
    """
    key = str(name).strip().upper()
    if key not in PERTURBATION_PRESETS:
        raise ConfigError(f"perturbation: unknown preset {name!r} (one of {', '.join(PERTURBATION_PRESETS)})")
    off = ~np.eye(n, dtype=bool)
    E = np.ones((n, n))
    if key == "S1":
        E[off] = 0.5
    elif key == "S2":
        E[off] = 0.0
    elif key == "S3":
        E[0, 1:] = 0.0
        E[1:, 0] = 0.0
    elif key == "S4":
        E[off] = 1.5
    return E


def perturbation_description(name: str) -> str:
    """One-line description of a preset (``''`` for anything else)."""
    return PERTURBATION_PRESETS.get(str(name).strip().upper(), "")
