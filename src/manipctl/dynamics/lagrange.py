"""Lagrange-Euler reference model: the literal formulas of methods §1.

Slow numpy code meant as the reference that the compiled recursive kernels
(:mod:`manipctl.dynamics.recursive`) are checked against. All indices are 0-based: ``U[i, j]`` is
``dT_{i+1}/dq_{j+1}`` of methods §1.1, where ``T_k = ^0T_k``.

Formulas (methods §1.1-§1.4)::

    U_ij   = ^0T_{j-1} Q_r ^{j-1}T_i                          (j <= i, else 0)
    U_ijk  = ^0T_{j-1} Q_r ^{j-1}T_{k-1} Q_r ^{k-1}T_i         (j <= k <= i, symmetric in j, k)
    J_i    = [[S_i, m_i r_i], [m_i r_i^T, m_i]],  S_i = 1/2 tr(I_o,i) I_3 - I_o,i
    M_ik   = sum_{j >= max(i,k)} Tr(U_jk J_j U_ji^T)
    h_ikm  = sum_{j >= max(i,k,m)} Tr(U_jkm J_j U_ji^T)
    D_i    = sum_{k,m} h_ikm qd_k qd_m
    G_i    = - sum_{j >= i} m_j g U_ji [r_j; 1],   g = [g_x, g_y, g_z, 0]
"""

from __future__ import annotations

import numpy as np

from manipctl.dynamics.kinematics import check_q, link_transforms
from manipctl.dynamics.params import RigidBodyParams

__all__ = [
    "Q_R",
    "pseudo_inertia",
    "u_matrices",
    "u2_matrices",
    "mass_matrix",
    "h_tensor",
    "coriolis",
    "gravity",
    "coriolis_factor",
    "velocity_factor",
    "coriolis_pairs",
    "inverse_dynamics",
]

#: Revolute derivative operator Q_r of methods §1.1: d Rot_z(theta)/d theta = Q_r Rot_z(theta).
Q_R = np.array([[0.0, -1.0, 0.0, 0.0], [1.0, 0.0, 0.0, 0.0], [0.0] * 4, [0.0] * 4])
Q_R.setflags(write=False)


def pseudo_inertia(params: RigidBodyParams) -> np.ndarray:
    """Pseudo-inertia matrices ``J_i = integral of [r;1][r;1]^T dm`` (methods §1.2).

    Parameters
    ----------
    params : RigidBodyParams

    Returns
    -------
    ndarray, shape (N, 4, 4)
        kg m^2 (upper-left block), kg m (last column/row), kg (corner).
    """
    n = params.n
    J = np.zeros((n, 4, 4))
    for i in range(n):
        Io = params.inertia_origin[i]
        J[i, :3, :3] = 0.5 * np.trace(Io) * np.eye(3) - Io
        J[i, :3, 3] = params.first_moment[i]
        J[i, 3, :3] = params.first_moment[i]
        J[i, 3, 3] = params.mass[i]
    return J


def _chain(dh: np.ndarray, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Base poses ``T[k] = ^0T_k`` and relative poses ``R[j, i] = ^jT_i`` (identity for j >= i).

    The relative poses are products of link transforms ``A_{j+1} ... A_i`` (no inversion).
    """
    A = link_transforms(dh, q)
    n = A.shape[0]
    rel = np.zeros((n + 1, n + 1, 4, 4))
    for j in range(n + 1):
        rel[j, j] = np.eye(4)
        for i in range(j + 1, n + 1):
            rel[j, i] = rel[j, i - 1] @ A[i - 1]
    return rel[0], rel


def u_matrices(dh: np.ndarray, q: np.ndarray) -> np.ndarray:
    """First partials ``U[i, j] = d(^0T_{i+1})/dq_{j+1}`` (0-based; zero for j > i).

    Parameters
    ----------
    dh : ndarray, shape (N, 4)
    q : ndarray, shape (N,)
        rad.

    Returns
    -------
    ndarray, shape (N, N, 4, 4)
    """
    T, rel = _chain(dh, q)
    n = T.shape[0] - 1
    U = np.zeros((n, n, 4, 4))
    for i in range(n):
        for j in range(i + 1):
            # spec (1-based): U_ij = ^0T_{j-1} Q_r ^{j-1}T_i;
            # 0-based link i -> T[i+1], joint j -> T[j]
            U[i, j] = T[j] @ Q_R @ rel[j, i + 1]
    return U


def u2_matrices(dh: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Second partials ``U2[i, j, k] = d^2(^0T_{i+1})/dq_{j+1} dq_{k+1}`` (0-based).

    Parameters
    ----------
    dh : ndarray, shape (N, 4)
    q : ndarray, shape (N,)
        rad.

    Returns
    -------
    ndarray, shape (N, N, N, 4, 4)
        Symmetric in (j, k); zero if j > i or k > i.
    """
    T, rel = _chain(dh, q)
    n = T.shape[0] - 1
    U2 = np.zeros((n, n, n, 4, 4))
    for i in range(n):
        for j in range(i + 1):
            for k in range(j, i + 1):
                val = T[j] @ Q_R @ rel[j, k] @ Q_R @ rel[k, i + 1]
                U2[i, j, k] = val
                U2[i, k, j] = val
    return U2


def mass_matrix(params: RigidBodyParams, q: np.ndarray) -> np.ndarray:
    """Inertia matrix ``M_ik = sum_{j >= max(i,k)} Tr(U_jk J_j U_ji^T)``.

    Parameters
    ----------
    params : RigidBodyParams
    q : ndarray, shape (N,)
        rad.

    Returns
    -------
    ndarray, shape (N, N)
        kg m^2 (symmetric positive definite).
    """
    q = check_q(q, params.n)
    U = u_matrices(params.dh, q)
    J = pseudo_inertia(params)
    n = params.n
    M = np.zeros((n, n))
    for i in range(n):
        for k in range(n):
            for j in range(max(i, k), n):
                M[i, k] += np.trace(U[j, k] @ J[j] @ U[j, i].T)
    return M


def h_tensor(params: RigidBodyParams, q: np.ndarray) -> np.ndarray:
    """Coriolis/centrifugal coefficients ``h[i, k, m] = sum_j Tr(U_jkm J_j U_ji^T)``.

    Parameters
    ----------
    params : RigidBodyParams
    q : ndarray, shape (N,)
        rad.

    Returns
    -------
    ndarray, shape (N, N, N)
        kg m^2, symmetric in (k, m).
    """
    q = check_q(q, params.n)
    U = u_matrices(params.dh, q)
    U2 = u2_matrices(params.dh, q)
    J = pseudo_inertia(params)
    n = params.n
    h = np.zeros((n, n, n))
    for i in range(n):
        for k in range(n):
            for m in range(n):
                for j in range(max(i, k, m), n):
                    h[i, k, m] += np.trace(U2[j, k, m] @ J[j] @ U[j, i].T)
    return h


def coriolis(params: RigidBodyParams, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
    """Coriolis/centrifugal vector ``D_i = sum_{k,m} h_ikm qd_k qd_m``.

    Parameters
    ----------
    params : RigidBodyParams
    q, qd : ndarray, shape (N,)
        rad, rad/s.

    Returns
    -------
    ndarray, shape (N,)
        N m.
    """
    qd = check_q(qd, params.n, "qd")
    return np.einsum("ikm,k,m->i", h_tensor(params, q), qd, qd)


def gravity(params: RigidBodyParams, q: np.ndarray) -> np.ndarray:
    """Gravity vector ``G_i = - sum_{j >= i} m_j g U_ji [r_j; 1]``.

    Parameters
    ----------
    params : RigidBodyParams
    q : ndarray, shape (N,)
        rad.

    Returns
    -------
    ndarray, shape (N,)
        N m (the torque that holds the arm still).
    """
    q = check_q(q, params.n)
    U = u_matrices(params.dh, q)
    g = np.append(params.gravity, 0.0)
    n = params.n
    G = np.zeros(n)
    for i in range(n):
        for j in range(i, n):
            mr = np.append(params.first_moment[j], params.mass[j])  # m_j [r_j; 1]
            G[i] -= g @ U[j, i] @ mr
    return G


def coriolis_pairs(n: int) -> list[tuple[int, int]]:
    """Column order of the Coriolis factorisation (methods §1.4).

    ``(0,0), (0,1), .., (0,N-1), (1,1), .., (N-1,N-1)``.

    Parameters
    ----------
    n : int
        Number of joints N.

    Returns
    -------
    list of (k, m) with k <= m, length N(N+1)/2 (0-based).
    """
    return [(k, m) for k in range(n) for m in range(k, n)]


def coriolis_factor(params: RigidBodyParams, q: np.ndarray) -> np.ndarray:
    """The matrix D(q) of methods §1.4: ``D[i, col(k,m)] = (2 - delta_km) h_ikm``.

    Parameters
    ----------
    params : RigidBodyParams
    q : ndarray, shape (N,)
        rad.

    Returns
    -------
    ndarray, shape (N, N(N+1)/2)
        kg m^2; ``coriolis = D @ velocity_factor(qd) @ qd``.
    """
    h = h_tensor(params, q)
    pairs = coriolis_pairs(params.n)
    D = np.empty((params.n, len(pairs)))
    for c, (k, m) in enumerate(pairs):
        D[:, c] = (1.0 if k == m else 2.0) * h[:, k, m]
    return D


def velocity_factor(qd: np.ndarray) -> np.ndarray:
    """The matrix V(qd) of methods §1.4 (linear in ``qd``), with ``V(qd) qd = [qd_k qd_m]_{k <= m}``.

    Parameters
    ----------
    qd : ndarray, shape (N,)
        rad/s.

    Returns
    -------
    ndarray, shape (N(N+1)/2, N)
        Row ``col(k, m)`` holds ``qd_k`` in column ``m``.
    """
    qd = np.asarray(qd, dtype=float)
    if qd.ndim != 1 or qd.shape[0] < 1:
        raise ValueError(f"qd must be a non-empty vector, got shape {qd.shape}")
    n = qd.shape[0]
    pairs = coriolis_pairs(n)
    V = np.zeros((len(pairs), n))
    for c, (k, m) in enumerate(pairs):
        V[c, m] = qd[k]
    return V


def inverse_dynamics(params: RigidBodyParams, q: np.ndarray, qd: np.ndarray,
                     qdd: np.ndarray) -> np.ndarray:
    """Link torque ``T = M qdd + D + G`` (thesis eq. 1.1).

    Parameters
    ----------
    params : RigidBodyParams
    q, qd, qdd : ndarray, shape (N,)
        rad, rad/s, rad/s^2.

    Returns
    -------
    ndarray, shape (N,)
        N m.
    """
    qdd = check_q(qdd, params.n, "qdd")
    return mass_matrix(params, q) @ qdd + coriolis(params, q, qd) + gravity(params, q)
