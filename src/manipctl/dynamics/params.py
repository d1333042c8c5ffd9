"""Flat rigid-body parameters of a serial arm, ready for the numba kernels.

:class:`RigidBodyParams` holds, for every link i (0-based row), the inertial parameters in the
frame of that link (D-H frame i+1 in the 1-based numbering of methods §1):

* ``mass[i]`` (kg),
* ``first_moment[i] = m_i * com_i`` (kg m), and
* ``inertia_origin[i]``, the inertia tensor about the *frame origin*, frame axes (kg m^2),

which is the parametrisation in which rigid-body dynamics is linear (and pseudo-inertias are
additive, methods §1.2). The payload point mass ``m_L`` at ``r_L`` (last frame) is added exactly to
the last link, so every quantity derived from the parameters is affine in ``m_L``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from manipctl.description.robot import Robot
from manipctl.dynamics.frames import check_geometry
from manipctl.errors import ConfigError

__all__ = ["RigidBodyParams", "inertia_about_origin", "rigid_body_arrays", "rigid_body_params",
           "rigid_body_params_from_arrays"]


def _frozen(x, shape: tuple[int, ...], name: str) -> np.ndarray:
    arr = np.ascontiguousarray(np.array(x, dtype=np.float64))
    if arr.shape != shape:
        raise ValueError(f"{name} must have shape {shape}, got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} contains non-finite values")
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True)
class RigidBodyParams:
    """Rigid-body parameters of an N-link revolute arm (frozen, read-only float64 arrays).

    Attributes
    ----------
    dh : ndarray, shape (N, 4) or (N, 5, 3)
        Joint geometry: a standard D-H table, columns ``(a, alpha, d, offset)`` (m, rad, m, rad), or a
        placement table (URDF form, :mod:`manipctl.dynamics.frames`); the kernels pick the recursion by
        the number of dimensions.
    mass : ndarray, shape (N,)
        Link masses, kg; the last one includes the payload.
    first_moment : ndarray, shape (N, 3)
        ``m_i * com_i`` in frame i, kg m.
    inertia_origin : ndarray, shape (N, 3, 3)
        Inertia tensor about the origin of frame i, frame-i axes, kg m^2.
    gravity : ndarray, shape (3,)
        Gravity acceleration vector in the base frame, m/s^2 (e.g. ``(0, 0, -9.81)``).
    """

    dh: np.ndarray
    mass: np.ndarray
    first_moment: np.ndarray
    inertia_origin: np.ndarray
    gravity: np.ndarray

    def __post_init__(self):
        dh = check_geometry(self.dh)
        n = dh.shape[0]
        object.__setattr__(self, "dh", _frozen(dh, dh.shape, "dh"))
        object.__setattr__(self, "mass", _frozen(self.mass, (n,), "mass"))
        object.__setattr__(self, "first_moment", _frozen(self.first_moment, (n, 3), "first_moment"))
        object.__setattr__(self, "inertia_origin",
                           _frozen(self.inertia_origin, (n, 3, 3), "inertia_origin"))
        object.__setattr__(self, "gravity", _frozen(self.gravity, (3,), "gravity"))

    @property
    def n(self) -> int:
        """Number of joints N."""
        return self.dh.shape[0]

    @property
    def com(self) -> np.ndarray:
        """Centres of mass in their own frames, shape (N, 3), m (zero where the mass is zero)."""
        m = self.mass[:, None]
        safe = np.where(m > 0.0, m, 1.0)
        return np.where(m > 0.0, self.first_moment / safe, 0.0)


def inertia_about_origin(mass, com: np.ndarray, inertia_com: np.ndarray) -> np.ndarray:
    """Parallel-axis theorem: inertia about the frame origin from the one about the COM.

    Parameters
    ----------
    mass : float or ndarray, shape (...)
        kg (an array: one body per entry, all with the same COM).
    com : ndarray, shape (3,)
        COM in the frame, m.
    inertia_com : ndarray, shape (3, 3) or (..., 3, 3)
        Inertia about the COM, frame axes, kg m^2.

    Returns
    -------
    ndarray, shape (3, 3) or (..., 3, 3)
        ``I_c + m (|c|^2 I_3 - c c^T)``, kg m^2 (elementwise in ``mass``: entry by entry the scalar result).
    """
    c = np.asarray(com, dtype=float)
    m = np.asarray(mass, dtype=float)[..., None, None]
    return np.asarray(inertia_com, dtype=float) + m * (np.dot(c, c) * np.eye(3) - np.outer(c, c))


def rigid_body_arrays(mass: np.ndarray, com: np.ndarray, inertia_com: np.ndarray, payload_mass=0.0,
                      payload_com: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Mass, first moment and inertia about the frame origin of every link, payload added (unvalidated).

    The arithmetic of :func:`rigid_body_params_from_arrays`, for one arm or a stack of arms sharing the
    COM positions (a batch of parameter-scaled plants): every operation is elementwise over the leading
    axes, so a stacked row equals the one arm's arrays bit for bit.

    Parameters
    ----------
    mass : ndarray, shape (..., N)
        kg.
    com : ndarray, shape (N, 3)
        COM of link i in frame i, m.
    inertia_com : ndarray, shape (..., N, 3, 3)
        Inertia about the COM, frame-i axes, kg m^2 (symmetrised here).
    payload_mass : float or ndarray, shape (...)
        Point mass m_L >= 0 added to the last link where it is not 0, kg.
    payload_com : ndarray, shape (3,), optional
        Its position r_L in the last frame, m (required if some ``payload_mass != 0``).

    Returns
    -------
    mass (..., N), first_moment (..., N, 3), inertia_origin (..., N, 3, 3)
        New arrays, kg, kg m, kg m^2.
    """
    mass = np.asarray(mass, dtype=float)
    com = np.asarray(com, dtype=float)
    inertia_com = np.asarray(inertia_com, dtype=float)
    inertia_com = 0.5 * (inertia_com + np.swapaxes(inertia_com, -1, -2))
    first = mass[..., None] * com
    inertia = np.empty(inertia_com.shape)
    for i in range(com.shape[0]):
        inertia[..., i, :, :] = inertia_about_origin(mass[..., i], com[i], inertia_com[..., i, :, :])
    pm = np.asarray(payload_mass, dtype=float)
    add = pm != 0.0
    mass = mass.copy()
    if np.any(add):
        if payload_com is None:
            raise ConfigError("payload_com is required when payload_mass != 0")
        r = np.array(payload_com, dtype=float).reshape(3)
        # methods §1.2: J_N(xi) = J_N + m_L [r_L; 1][r_L; 1]^T, i.e. additive mass, first moment and
        # second moment; the point mass has no inertia about its own centre.
        mass[..., -1] = np.where(add, mass[..., -1] + pm, mass[..., -1])
        first[..., -1, :] = np.where(add[..., None], first[..., -1, :] + pm[..., None] * r, first[..., -1, :])
        inertia[..., -1, :, :] = np.where(add[..., None, None], inertia[..., -1, :, :]
                                          + inertia_about_origin(pm, r, np.zeros((3, 3))), inertia[..., -1, :, :])
    return mass, first, inertia


def rigid_body_params_from_arrays(
    dh: np.ndarray,
    mass: np.ndarray,
    com: np.ndarray,
    inertia_com: np.ndarray,
    gravity: np.ndarray,
    payload_mass: float = 0.0,
    payload_com: np.ndarray | None = None,
) -> RigidBodyParams:
    """Build :class:`RigidBodyParams` from per-link COM inertials.

    Parameters
    ----------
    dh : ndarray, shape (N, 4) or (N, 5, 3)
        D-H columns ``(a, alpha, d, offset)``, or a placement table (:mod:`manipctl.dynamics.frames`).
    mass : ndarray, shape (N,)
        kg.
    com : ndarray, shape (N, 3)
        COM of link i in frame i, m.
    inertia_com : ndarray, shape (N, 3, 3)
        Inertia about the COM, frame-i axes, kg m^2 (symmetrised here).
    gravity : ndarray, shape (3,)
        Base-frame gravity, m/s^2.
    payload_mass : float
        Point mass m_L >= 0 added to the last link, kg.
    payload_com : ndarray, shape (3,), optional
        Its position r_L in the last frame, m (required if ``payload_mass != 0``).

    Returns
    -------
    RigidBodyParams
    """
    dh = check_geometry(dh)
    n = dh.shape[0]
    mass = np.array(mass, dtype=float).reshape(n)
    com = np.array(com, dtype=float).reshape(n, 3)
    inertia_com = np.array(inertia_com, dtype=float).reshape(n, 3, 3)
    payload_mass = float(payload_mass)
    if not np.isfinite(payload_mass) or payload_mass < 0.0:
        raise ConfigError(f"payload mass must be finite and >= 0 kg, got {payload_mass!r}")
    mass, first, inertia = rigid_body_arrays(mass, com, inertia_com, payload_mass, payload_com)
    return RigidBodyParams(dh=dh, mass=mass, first_moment=first, inertia_origin=inertia,
                           gravity=np.asarray(gravity, dtype=float))


def rigid_body_params(robot: Robot, payload_mass: float = 0.0) -> RigidBodyParams:
    """Rigid-body parameters of ``robot`` carrying a payload of ``payload_mass`` kg.

    Parameters
    ----------
    robot : Robot
        Frozen robot description.
    payload_mass : float
        Payload point mass m_L >= 0, kg, at ``robot.payload.com`` in the last frame. It need not
        lie inside ``robot.payload.mass_range`` (the plant may be run outside the design range).

    Returns
    -------
    RigidBodyParams
        Link N includes the payload exactly (methods §1.2), so the result is affine in m_L.

    Raises
    ------
    ConfigError
        If ``payload_mass`` is negative or not finite.
    """
    links = [j.link for j in robot.joints]
    return rigid_body_params_from_arrays(
        dh=robot.joint_geometry(),
        mass=np.array([lk.mass for lk in links], dtype=float),
        com=np.array([lk.com for lk in links], dtype=float),
        inertia_com=np.array([lk.inertia for lk in links], dtype=float),
        gravity=robot.gravity,
        payload_mass=payload_mass,
        payload_com=robot.payload.com,
    )
