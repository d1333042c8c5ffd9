"""Model B's coefficients (methods §2.4): ONE compiled kernel, at one point or at many.

:func:`model_b_matrices` computes, at ``(q, qd, qdd)``, exactly the grouping of
:meth:`manipctl.dynamics.integrated.IntegratedModel.matrices_b` (the numpy reference the tests hold it to)::

    Psi_1 = -H^-1 (R_L B_r + K_E + R_L Dbar + D~ + G_q),   Psi_2 = -H^-1 (B_r + R_L J_r + R_L M + C~)
    B_theta = H^-1 K_u,   gamma = -H^-1 R_L G                     (additive gravity; Psi_0 = 0)

(the factored form: Psi_0 = -H^-1 R_L Gbar with the mean-value factor Gbar and gamma = 0), with
``Dbar = D V(qd)``, ``C~ = Mdot + D V(qd)``, ``D~ = Ddot V(qd) + D V(qdd)`` from exact forward-mode
directional derivatives of the Newton-Euler recursion (:mod:`manipctl.dynamics.recursive`). The simulator's
factorised model B with structural perturbation (:func:`manipctl.simulation.plant.rhs_b_factorised`) calls it
at every RK4 stage; :func:`coefficients_batch` calls it at the many points of a decomposition's bounds.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from manipctl._jit.cache import keyed_all
from manipctl._jit.intrinsics import borrow
from manipctl._jit.threads import for_each
from manipctl.dynamics.motor_table import MOT_BR, MOT_JR, MOT_KE, MOT_KU, MOT_LA, MOT_RA, motor_table
from manipctl.dynamics.recursive import (_frames_once, chol_factor, chol_solve, coriolis_factor_dot_into,
                                         coriolis_factor_into, dynamics_terms, factor_times_velocity, geometry_array,
                                         gravity_jacobian_into, mass_matrix_dot_into, rnea_directional_kernel)
from manipctl._jit.options import JIT as _JIT, JIT_INLINE as _JIT_INLINE

__all__ = ["model_b_matrices", "coefficients_batch", "jerk_parts"]


@njit(**_JIT_INLINE)
def _solve_column(L, X, j, sign, rhs):
    """Column j of X replaced by ``sign * H^{-1} X[:, j]`` (H = L L', ``rhs`` scratch (N,)); sign is +-1, an
    exact scaling."""
    n = X.shape[0]
    for i in range(n):
        rhs[i] = X[i, j]
    chol_solve(L, rhs, rhs)
    for i in range(n):
        X[i, j] = sign * rhs[i]


@njit(**_JIT)
def model_b_matrices(dh, mass, fm, Io, grav, mot, q, qd, qdd, factored, gl_nodes, gl_weights,
                     Psi0, Psi1, Psi2, Bth, gamma, ws_nn, ws_nc, ws_v):
    """Psi0, Psi1, Psi2, B_theta (N, N) and gamma (N,) of model B at ``(q, qd, qdd)`` (methods §2.4).

    Scratch: ``ws_nn`` (8, N, N), ``ws_nc`` (2, N, N(N+1)/2), ``ws_v`` (8, N). Returns False if H is not
    positive definite. ``factored``: gravity as Psi0 q with the mean-value factor
    ``Gbar = sum_s w_s G_q(s q)`` (nodes/weights on [0, 1]) and gamma = 0; else Psi0 = 0.
    """
    n = q.shape[0]
    M = ws_nn[0]
    L = ws_nn[1]
    Md = ws_nn[2]
    Gq = ws_nn[3]
    Dbar = ws_nn[4]
    DdV = ws_nn[5]
    DVa = ws_nn[6]
    Gb = ws_nn[7]
    D = ws_nc[0]
    Dd = ws_nc[1]
    z = ws_v[0]
    e1 = ws_v[1]
    e2 = ws_v[2]
    tau = ws_v[3]
    dtau = ws_v[4]
    G = ws_v[5]
    dk = ws_v[6]
    col_rhs = ws_v[7]
    for i in range(n):
        z[i] = 0.0
        e1[i] = 0.0
        e2[i] = 0.0
    # mass matrix (the bias output is not needed)
    dynamics_terms(dh, mass, fm, Io, grav, q, z, M, tau)
    fb = _frames_once(dh, q)  # placement form: the joint rotations at q, shared by the passes below
    # gravity and its Jacobian (RNEA(q, 0, 0) with gravity, along dq = e_j), Mdot, D(q), Ddot: the
    # recursive kernels' own cores (Gb: Ddot's scratch d/dt c(e_k) here), on borrowed views (their ~20
    # directional passes are calls: without reference counting on the arguments)
    bdh, bfb, bm, bfm, bIo = borrow(dh), borrow(fb), borrow(mass), borrow(fm), borrow(Io)
    bg, bq = borrow(grav), borrow(q)
    bz, be1, btau, bdtau, bqd = borrow(z), borrow(e1), borrow(tau), borrow(dtau), borrow(qd)
    gravity_jacobian_into(bdh, bfb, bm, bfm, bIo, bg, bq, borrow(Gq), bz, be1, btau, bdtau)
    for i in range(n):
        G[i] = tau[i]
    mass_matrix_dot_into(bdh, bfb, bm, bfm, bIo, bg, bq, bqd, borrow(Md), bz, be1, btau, bdtau)
    coriolis_factor_into(bdh, bfb, bm, bfm, bIo, bg, bq, borrow(D), bz, be1, borrow(e2), btau, bdtau)
    coriolis_factor_dot_into(bdh, bfb, bm, bfm, bIo, bg, bq, bqd, borrow(Dd), bz, be1, borrow(Gb), btau, bdtau)
    # mean-value gravity factor (factored form only)
    if factored:
        for i in range(n):
            for j in range(n):
                Gb[i, j] = 0.0
        for s in range(gl_nodes.shape[0]):
            for i in range(n):
                dk[i] = gl_nodes[s] * q[i]
            for j in range(n):
                e1[j] = 1.0
                rnea_directional_kernel(dh, mass, fm, Io, grav, dk, z, z, e1, z, z, True, tau, dtau)
                for i in range(n):
                    Gb[i, j] += gl_weights[s] * dtau[i]
                e1[j] = 0.0
    factor_times_velocity(D, qd, Dbar)
    factor_times_velocity(Dd, qd, DdV)
    factor_times_velocity(D, qdd, DVa)
    # X2 = diag(B_r + R_L J_r) + R_L M + Mdot + D V(qd)   -> Psi2 = -H^{-1} X2
    # X1 = diag(R_L B_r + K_E) + R_L Dbar + Ddot V(qd) + D V(qdd) + G_q   -> Psi1 = -H^{-1} X1
    for i in range(n):
        rl = mot[MOT_RA, i] / mot[MOT_LA, i]
        for j in range(n):
            Psi2[i, j] = rl * M[i, j] + (Md[i, j] + Dbar[i, j])
            Psi1[i, j] = rl * Dbar[i, j] + (DdV[i, j] + DVa[i, j]) + Gq[i, j]
            Psi0[i, j] = rl * Gb[i, j] if factored else 0.0
            Bth[i, j] = 0.0
        Psi2[i, i] += mot[MOT_BR, i] + rl * mot[MOT_JR, i]
        Psi1[i, i] += rl * mot[MOT_BR, i] + mot[MOT_KE, i]
        Bth[i, i] = mot[MOT_KU, i]
        gamma[i] = 0.0 if factored else rl * G[i]
        M[i, i] += mot[MOT_JR, i]
    if not chol_factor(M, L):
        return False
    # H Y = X column by column; Psi = -Y, B_theta = +Y, gamma = -Y
    for j in range(n):
        _solve_column(L, Psi2, j, -1.0, col_rhs)
        _solve_column(L, Psi1, j, -1.0, col_rhs)
        if factored:
            _solve_column(L, Psi0, j, -1.0, col_rhs)
        _solve_column(L, Bth, j, 1.0, col_rhs)
    chol_solve(L, gamma, gamma)
    for i in range(n):
        gamma[i] = -gamma[i]
    return True


@njit(**_JIT)
def _batch_range(lo, hi, dh, mass0, fm0, Io0, dmass, dfm, dIo, grav, mot, Z, A3, Bth, gam):
    """Points ``lo <= s < hi`` of :func:`coefficients_batch` (several threads run ranges at once)."""
    n = dh.shape[0]
    nc = n * (n + 1) // 2
    mass = np.empty_like(mass0)
    fm = np.empty_like(fm0)
    Io = np.empty_like(Io0)
    q = np.empty(n)
    qd = np.empty(n)
    qdd = np.empty(n)
    Psi0 = np.empty((n, n))
    Psi1 = np.empty((n, n))
    Psi2 = np.empty((n, n))
    B = np.empty((n, n))
    g = np.empty(n)
    ws_nn = np.empty((8, n, n))
    ws_nc = np.empty((2, n, nc))
    ws_v = np.empty((8, n))
    nodes = np.empty(0)
    for s in range(lo, hi):
        m = Z[s, 3 * n]
        for i in range(n):
            mass[i] = mass0[i] + m * dmass[i]
            q[i] = Z[s, i]
            qd[i] = Z[s, n + i]
            qdd[i] = Z[s, 2 * n + i]
        for i in range(n):
            for k in range(3):
                fm[i, k] = fm0[i, k] + m * dfm[i, k]
                for l in range(3):
                    Io[i, k, l] = Io0[i, k, l] + m * dIo[i, k, l]
        if not model_b_matrices(dh, mass, fm, Io, grav, mot, q, qd, qdd, False, nodes, nodes,
                                Psi0, Psi1, Psi2, B, g, ws_nn, ws_nc, ws_v):
            for i in range(n):  # H not positive definite: no coefficients at this point
                gam[s, i] = np.nan
                for j in range(n):
                    A3[s, i, j, 0] = np.nan
                    A3[s, i, j, 1] = np.nan
                    A3[s, i, j, 2] = np.nan
                    Bth[s, i, j] = np.nan
            continue
        for i in range(n):
            for j in range(n):
                A3[s, i, j, 0] = 0.0
                A3[s, i, j, 1] = Psi1[i, j]
                A3[s, i, j, 2] = Psi2[i, j]
                Bth[s, i, j] = B[i, j]
            gam[s, i] = g[i]


keyed_all(globals())  # cached with the hot-path source hash: they call manipctl.dynamics.recursive


def coefficients_batch(model, Z: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Model-B coefficients at the points ``Z`` (S, 3N + 1) = (q, qd, qdd, payload) per row.

    Returns ``A3`` (S, N, N, 3) with ``A3[s, i, j, k] = (Psi_k)_ij``, ``B_theta`` (S, N, N), ``gamma`` (S, N).
    Only the additive-gravity form (Psi_0 = 0) is compiled; the factored form uses the numpy method.
    """
    if model.gravity_form != "additive":
        raise ValueError("coefficients_batch supports the additive gravity form only")
    base = model.params(0.0)
    unit = model.params(1.0)
    mo = model.motors
    Z = np.ascontiguousarray(np.atleast_2d(Z), dtype=float)
    S, n = Z.shape[0], model.n
    A3 = np.empty((S, n, n, 3))
    B = np.empty((S, n, n))
    g = np.empty((S, n))
    c = np.ascontiguousarray
    # the geometry as a 3-D array (a D-H table as (N, 1, 4)): one compiled batch for D-H and URDF arms
    args = (geometry_array(base.dh), c(base.mass), c(base.first_moment), c(base.inertia_origin),
            c(unit.mass - base.mass), c(unit.first_moment - base.first_moment),
            c(unit.inertia_origin - base.inertia_origin), c(base.gravity),
            motor_table(mo), Z, A3, B, g)
    chunk = 256  # points per call: threads for large batches, one call for small ones

    def part(k: int) -> None:
        _batch_range(k * chunk, min(S, (k + 1) * chunk), *args)

    for_each(part, (S + chunk - 1) // chunk)
    return A3, B, g


def jerk_parts(model, Z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Model B's jerk rows at the points ``Z`` (S, 3N + 1) = (q, qd, qdd, payload), split as
    ``qddd = rest + B u``: ``rest = Psi_1 qd + Psi_2 qdd + gamma`` (S, N) and ``B_theta`` (S, N, N)."""
    Z = np.ascontiguousarray(np.atleast_2d(Z), dtype=float)
    n = model.n
    A3, B, g = coefficients_batch(model, Z)
    rest = (np.einsum("sij,sj->si", A3[..., 1], Z[:, n:2 * n]) + np.einsum("sij,sj->si", A3[..., 2], Z[:, 2 * n:3 * n])
            + g)
    return rest, B
