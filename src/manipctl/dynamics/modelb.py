"""Compiled evaluation of the model-B coefficients at many points (used by the decomposition).

For each point ``z = (q, qd, qdd, payload)`` it computes, exactly as
:meth:`manipctl.dynamics.integrated.IntegratedModel.matrices_b` in the additive-gravity form::

    Psi_1 = -H^-1 (R_L B_r + K_E + R_L Dbar + D~ + G_q),   Psi_2 = -H^-1 (B_r + R_L J_r + R_L M + C~)
    B_theta = H^-1 K_u,   gamma = -H^-1 R_L G

with ``Dbar = D V(qd)``, ``C~ = Mdot + D V(qd)``, ``D~ = Ddot V(qd) + D V(qdd)`` from the exact
(forward-mode) kernels of :mod:`manipctl.dynamics.recursive`. The numpy method is the reference the
tests hold this kernel to.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from manipctl._jit.cache import keyed_all
from manipctl.dynamics.recursive import (_coriolis_factor_dot_kernel, _coriolis_factor_kernel,
                                         _gravity_jacobian_kernel, _mass_matrix_dot_kernel, crba_kernel,
                                         factor_times_velocity, geometry_array, rnea_kernel)
from manipctl._jit.threads import for_each

__all__ = ["coefficients_batch", "jerk_parts"]


@njit(cache=True, nogil=True)
def _batch_range(lo, hi, dh, mass0, fm0, Io0, dmass, dfm, dIo, grav, Jr, Br, RL, KE, Ku, Z, A3, Bth, gam):
    """Points ``lo <= s < hi`` (run on several threads at once by :func:`coefficients_batch`)."""
    for s in range(lo, hi):
        _point(s, dh, mass0, fm0, Io0, dmass, dfm, dIo, grav, Jr, Br, RL, KE, Ku, Z, A3, Bth, gam)


# inlined into _batch_range, its only caller: compiled on its own as well, it would be optimised and
# compiled to machine code twice (numba re-optimises every function a caller links)
@njit(cache=True, inline="always")
def _point(s, dh, mass0, fm0, Io0, dmass, dfm, dIo, grav, Jr, Br, RL, KE, Ku, Z, A3, Bth, gam):
    n = dh.shape[0]
    nc = n * (n + 1) // 2
    if True:
        m = Z[s, 3 * n]
        mass = mass0 + m * dmass
        fm = fm0 + m * dfm
        Io = Io0 + m * dIo
        q = np.ascontiguousarray(Z[s, 0:n])
        qd = np.ascontiguousarray(Z[s, n:2 * n])
        qdd = np.ascontiguousarray(Z[s, 2 * n:3 * n])
        M = np.empty((n, n))
        crba_kernel(dh, mass, fm, Io, q, M)
        D = np.empty((n, nc))
        _coriolis_factor_kernel(dh, mass, fm, Io, grav, q, D)
        Dd = np.empty((n, nc))
        _coriolis_factor_dot_kernel(dh, mass, fm, Io, grav, q, qd, Dd)
        Md = np.empty((n, n))
        _mass_matrix_dot_kernel(dh, mass, fm, Io, grav, q, qd, Md)
        Gq = np.empty((n, n))
        _gravity_jacobian_kernel(dh, mass, fm, Io, grav, q, Gq)
        z = np.zeros(n)
        G = np.empty(n)
        rnea_kernel(dh, mass, fm, Io, grav, q, z, z, True, G)
        Dbar = np.empty((n, n))
        factor_times_velocity(D, qd, Dbar)
        DdV = np.empty((n, n))
        factor_times_velocity(Dd, qd, DdV)
        DVa = np.empty((n, n))
        factor_times_velocity(D, qdd, DVa)
        H = M.copy()
        for i in range(n):
            H[i, i] += Jr[i]
        Hinv = np.linalg.inv(H)
        X2 = np.empty((n, n))
        X1 = np.empty((n, n))
        for i in range(n):
            for j in range(n):
                X2[i, j] = RL[i] * M[i, j] + Md[i, j] + Dbar[i, j]
                X1[i, j] = RL[i] * Dbar[i, j] + DdV[i, j] + DVa[i, j] + Gq[i, j]
            X2[i, i] += Br[i] + RL[i] * Jr[i]
            X1[i, i] += RL[i] * Br[i] + KE[i]
        P2 = -Hinv @ X2
        P1 = -Hinv @ X1
        for i in range(n):
            acc = 0.0
            for j in range(n):
                A3[s, i, j, 0] = 0.0
                A3[s, i, j, 1] = P1[i, j]
                A3[s, i, j, 2] = P2[i, j]
                Bth[s, i, j] = Hinv[i, j] * Ku[j]
                acc -= Hinv[i, j] * RL[j] * G[j]
            gam[s, i] = acc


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
            c(mo.J_r), c(mo.B_r), c(mo.R_L), c(mo.K_E), c(mo.K_u), Z, A3, B, g)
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
