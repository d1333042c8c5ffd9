"""Forward kinematics of a serial revolute arm in standard (distal) D-H form.

Convention (Fu, Gonzalez & Lee 1987; methods §1.1)::

    A_i^{i-1}(q_i) = Rot_z(q_i + offset_i) Trans_z(d_i) Trans_x(a_i) Rot_x(alpha_i)

so joint i rotates about z_{i-1} and frame i sits at the distal end of link i. D-H tables are
arrays of shape (N, 4) with columns ``(a, alpha, d, offset)`` (m, rad, m, rad), as returned by
:meth:`manipctl.description.robot.Robot.dh_table`. Indices in code are 0-based: row ``i`` of the
table is joint/link ``i + 1`` of methods §1.
"""

from __future__ import annotations

import numpy as np

__all__ = ["dh_transform", "link_transforms", "forward_kinematics", "check_dh", "check_q"]


def check_dh(dh: np.ndarray) -> np.ndarray:
    """Return ``dh`` as a float64 array of shape (N, 4), N >= 1, or raise ``ValueError``."""
    arr = np.asarray(dh, dtype=float)
    if arr.ndim != 2 or arr.shape[1] != 4 or arr.shape[0] < 1:
        raise ValueError(f"D-H table must have shape (N, 4) with N >= 1, got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError("D-H table contains non-finite values")
    return arr


def check_q(x: np.ndarray, n: int, name: str = "q") -> np.ndarray:
    """Return ``x`` as a contiguous float64 vector of shape (n,), or raise ``ValueError``."""
    arr = np.ascontiguousarray(x, dtype=float)
    if arr.shape != (n,):
        raise ValueError(f"{name} must have shape ({n},), got {arr.shape}")
    return arr


def dh_transform(a: float, alpha: float, d: float, theta: float) -> np.ndarray:
    """Homogeneous transform of one standard D-H row.

    Parameters
    ----------
    a : float
        Link length, m.
    alpha : float
        Link twist, rad.
    d : float
        Link offset, m.
    theta : float
        Joint angle including the constant offset (``q_i + offset_i``), rad.

    Returns
    -------
    ndarray, shape (4, 4)
        ``Rot_z(theta) Trans_z(d) Trans_x(a) Rot_x(alpha)`` (methods §1.1).
    """
    ct, st = np.cos(theta), np.sin(theta)
    ca, sa = np.cos(alpha), np.sin(alpha)
    return np.array(
        [
            [ct, -ca * st, sa * st, a * ct],
            [st, ca * ct, -sa * ct, a * st],
            [0.0, sa, ca, d],
            [0.0, 0.0, 0.0, 1.0],
        ]
    )


def link_transforms(dh: np.ndarray, q: np.ndarray) -> np.ndarray:
    """All link transforms ``A_i^{i-1}(q_i)``.

    Parameters
    ----------
    dh : ndarray, shape (N, 4)
        Columns ``(a, alpha, d, offset)``.
    q : ndarray, shape (N,)
        Joint angles, rad.

    Returns
    -------
    ndarray, shape (N, 4, 4)
        Element ``i`` is the pose of frame ``i+1`` in frame ``i`` (0-based rows).
    """
    dh = check_dh(dh)
    n = dh.shape[0]
    q = check_q(q, n)
    a, alpha, d, offset = dh.T
    theta = q + offset
    ct, st = np.cos(theta), np.sin(theta)
    ca, sa = np.cos(alpha), np.sin(alpha)
    out = np.zeros((n, 4, 4))
    out[:, 0, 0] = ct
    out[:, 0, 1] = -ca * st
    out[:, 0, 2] = sa * st
    out[:, 0, 3] = a * ct
    out[:, 1, 0] = st
    out[:, 1, 1] = ca * ct
    out[:, 1, 2] = -sa * ct
    out[:, 1, 3] = a * st
    out[:, 2, 1] = sa
    out[:, 2, 2] = ca
    out[:, 2, 3] = d
    out[:, 3, 3] = 1.0
    return out


def forward_kinematics(dh: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Poses of every D-H frame in the base frame.

    Parameters
    ----------
    dh : ndarray, shape (N, 4)
        Columns ``(a, alpha, d, offset)``.
    q : ndarray, shape (N,)
        Joint angles, rad.

    Returns
    -------
    ndarray, shape (N + 1, 4, 4)
        ``T[k] = ^0T_k``: ``T[0]`` is the identity, ``T[N]`` the last frame.
    """
    A = link_transforms(dh, q)
    n = A.shape[0]
    T = np.empty((n + 1, 4, 4))
    T[0] = np.eye(4)
    for k in range(n):
        T[k + 1] = T[k] @ A[k]
    return T
