"""Joint geometry in placement form (as in URDF), and its conversion from standard D-H.

A joint in placement form is a fixed placement of the joint frame in its parent link's frame, a
rotation ``R`` and a translation ``p``, followed by a rotation of ``q`` about the unit axis ``a``
(joint-frame coordinates)::

    ^{i-1}T_i(q_i) = [R_i, p_i] Rot(a_i, q_i)

Link i's frame is the joint frame of joint i (its origin lies on the joint axis); its centre of mass
and inertia are given in that frame. A placement table is an array of shape (N, 5, 3), one (5, 3) block
per joint: the three rows of ``R``, then ``p``, then ``a``. The recursive kernels take such a table
wherever they take a D-H table of shape (N, 4) and pick the recursion by the number of dimensions, a
compile-time constant for numba: the D-H specialisations are the unchanged D-H code, and the placement
code is compiled only for robots that use it.
"""

from __future__ import annotations

import numpy as np

__all__ = ["DH_COLUMNS", "FRAME_ROWS", "check_geometry", "is_dh", "frame_row", "frame_table",
           "frame_transforms", "frame_forward_kinematics"]

DH_COLUMNS = 4
FRAME_ROWS = 5


def check_geometry(geometry: np.ndarray) -> np.ndarray:
    """Return ``geometry`` as a float64 array of shape (N, 4) (D-H) or (N, 5, 3) (placements), N >= 1.

    Raises
    ------
    ValueError
        For another shape or non-finite values.
    """
    arr = np.asarray(geometry, dtype=float)
    dh = arr.ndim == 2 and arr.shape[1] == DH_COLUMNS
    frames = arr.ndim == 3 and arr.shape[1:] == (FRAME_ROWS, 3)
    if not (dh or frames) or arr.shape[0] < 1:
        raise ValueError("joint geometry must have shape (N, 4) (D-H) or (N, 5, 3) (placements) with N >= 1, "
                         f"got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError("joint geometry contains non-finite values")
    return arr


def is_dh(geometry: np.ndarray) -> bool:
    """True for a D-H table (N, 4), False for a placement table (N, 5, 3)."""
    return np.asarray(geometry).ndim == 2


def frame_row(rotation, translation, axis) -> np.ndarray:
    """One joint's placement block (5, 3) from ``R`` (3, 3), ``p`` (3,) and the unit axis ``a`` (3,)."""
    return np.concatenate([np.asarray(rotation, float).reshape(3, 3), np.asarray(translation, float).reshape(1, 3),
                           np.asarray(axis, float).reshape(1, 3)])


def frame_table(rotations, translations, axes) -> np.ndarray:
    """Placement table (N, 5, 3) from ``R`` (N, 3, 3), ``p`` (N, 3) and axes (N, 3)."""
    return np.array([frame_row(r, p, a) for r, p, a in zip(rotations, translations, axes)], dtype=float)


def _axis_rotation(axis: np.ndarray, angle: float) -> np.ndarray:
    x, y, z = axis
    c, s = np.cos(angle), np.sin(angle)
    t = 1.0 - c
    return np.array([[c + t * x * x, t * x * y - s * z, t * x * z + s * y],
                     [t * x * y + s * z, c + t * y * y, t * y * z - s * x],
                     [t * x * z - s * y, t * y * z + s * x, c + t * z * z]])


def frame_transforms(geometry: np.ndarray, q: np.ndarray) -> np.ndarray:
    """``^{i-1}T_i(q_i)`` of every joint of a placement table, shape (N, 4, 4)."""
    G = check_geometry(geometry)
    if is_dh(G):
        raise ValueError("frame_transforms takes a placement table (N, 5, 3); use kinematics.link_transforms "
                         "for D-H")
    q = np.asarray(q, float).reshape(G.shape[0])
    out = np.zeros((G.shape[0], 4, 4))
    for i, row in enumerate(G):
        out[i, :3, :3] = row[:3] @ _axis_rotation(row[4], q[i])
        out[i, :3, 3] = row[3]
        out[i, 3, 3] = 1.0
    return out


def frame_forward_kinematics(geometry: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Poses of every link frame in the base frame, shape (N + 1, 4, 4) (``T[0]`` the identity)."""
    A = frame_transforms(geometry, q)
    T = np.empty((A.shape[0] + 1, 4, 4))
    T[0] = np.eye(4)
    for k in range(A.shape[0]):
        T[k + 1] = T[k] @ A[k]
    return T
