"""Digital control laws as compiled kernels over flat arrays (and their numpy references).

A design (``manipctl.design``) is unpacked once, outside the loop, into a :class:`ControllerArrays`
for the sample times of a run; the simulation engine then calls, at every control sample k:

1. at coordinator samples only (hierarchical kinds): :func:`coordinator_update` -> ``coord`` (N,), held;
2. :func:`control_law` -> ``u`` (N,) and the boundary-layer flags, held on [t_k, t_{k+1}).

Inputs are the *measured* state ``x`` (3N,) in model-B layout (q, qd, qdd per joint, subsystem-major),
the tracking error ``xt = x - x_d(t_k)`` (3N,), and the last applied voltages ``u_prev`` (N,).

Laws (``kind``):

* ``LINEAR``: u = uff[k] - K xt  (independent-joint state feedback; PD is K = [kp, kd, 0]).
* ``ROBUST``: u = uff[k] - K xt + phi, phi_i = -rho_i sat(mu_i / eps_i), mu_i = rho_i s_i (``variant`` 0,
  Corless-Leitmann 1981) or mu_i = s_i (``variant`` 1, Leitmann 1981), s = S_rows xt (s_i = B_i^T P_i xt_i),
  rho = G ||xi|| + r0[k] with ||xi||_i = ||sigma_i * xt_i|| (scaled error norm of methods §12.9). Local: G
  diagonal; global: G full (the solved linear system of methods §5). With ``layer_gain`` g_i > 0 the boundary
  layer is sampling-aware: eps_i = max(rho_i^2, tiny) / g_i (cl81) or rho_i / g_i (leitmann81), i.e. the
  gain inside the layer is exactly g_i on s_i.
* ``HIER1``: lower u = uff[k] - K xt; the coordinator at its own period sends phi_U = -rho_U sat(rho_U s/eps)
  with rho_U = G ||xi|| + r0c[kc] (methods §7.1); ``coord_mode`` 1 sends rho_U only and the lower level forms
  phi with its current s (methods §12.8).
* ``HIER2``: lower u = uff[k] - K xt + phi_I (ROBUST with the local-only rho of methods §7.2); the coordinator
  sends u_U = -rho_U sat(rho_U s/eps_U) with rho_U,i = sum_m Gx[i, m] |x_m| + sum_j Bu[i, j] |u_prev_j|
  (+ r0c[kc, i]) (methods §7.2: it knows all states and the last controls). ``layer_gain_c`` > 0 makes the
  coordinator's boundary layer sampling-aware as well (gain layer_gain_c on s inside it).
* ``CENTRAL``: u = uff[k] - K xt + p, mu = rho S_rows xt (N-vector), p = -rho mu/||mu|| outside the layer,
  -rho mu/eps inside; rho = G[0, 0] ||sigma * xt|| + r0[k, 0] (scalar, methods §6).
* ``PD_GRAVITY``: u = uff[k] - K xt + R_a K_r^-1 g(q_m), the PD law plus the steady-state voltage of the
  nominal gravity torque at the measured angle (methods §9.3).
* ``COMPUTED_TORQUE``: u = uff[k] - K xt (zero: K = 0, uff = 0) + R_a i + K_b n qd_m + L_a di/dt with the
  commanded current i = K_r^-1 (H(q_m) v + B_r qd_m + C(q_m, qd_m) qd_m + g(q_m)), v = qdd_d - K_p e_q - K_d e_qd,
  and its exact rate along the measured motion (methods §9.3). Both evaluate the nominal model ``m_*`` of the
  :class:`ControllerArrays` (one RNEA with its directional derivative, the kernel the factorised model-B
  plant already uses) at the measured state, every sample.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from manipctl.design.runtime import (CENTRAL, COMPUTED_TORQUE, HIER1, HIER2, KIND_NAMES, LINEAR, PD_GRAVITY, ROBUST,
                                     ControllerArrays, linear_arrays)
from manipctl._jit.cache import keyed_all
from manipctl._jit.options import JIT as _JIT, JIT_INLINE as _JIT_INLINE
from manipctl.dynamics.recursive import rnea_directional_kernel

__all__ = ["LINEAR", "ROBUST", "HIER1", "HIER2", "CENTRAL", "PD_GRAVITY", "COMPUTED_TORQUE", "KIND_NAMES",
           "ControllerArrays",
           "control_law", "coordinator_update", "control_law_into", "model_term_into", "coordinator_update_into",
           "control_law_reference", "coordinator_update_reference", "model_voltage_reference", "linear_arrays", "estimator_start",
           "estimator_update"]

_TINY = 1e-12


# ----------------------------------------------------------------------------------------------
@njit(**_JIT_INLINE)
def _scaled_norms(sigma, xt, out):
    n = sigma.shape[0]
    for i in range(n):
        acc = 0.0
        for k in range(3):
            v = sigma[i, k] * xt[3 * i + k]
            acc += v * v
        out[i] = np.sqrt(acc)


@njit(**_JIT_INLINE)
def _sat_term(rho, s, eps, gain, variant):
    """phi = -rho sat(mu/eps) and the flag |mu| > eps (1.0) for one joint."""
    if rho <= 0.0:
        return 0.0, 0.0
    mu = rho * s if variant == 0 else s
    if gain > 0.0:
        eps = (rho * rho if variant == 0 else rho) / gain
        if eps < _TINY:
            eps = _TINY
    if abs(mu) > eps:
        return (-rho if mu > 0.0 else rho), 1.0
    return -rho * mu / eps, 0.0


@njit(**_JIT)
def coordinator_update(kind, K, S_rows, sigma, G, r0, uff, eps, layer_gain, variant, Gc, r0c, Gx, Bu, eps_c,
                       coord_mode, layer_gain_c, m_dh, m_mass, m_fm, m_Io, m_grav, m_mot, m_gain, m_xd, kc, xt, x,
                       u_prev, coord):
    """Upper level of HIER1 / HIER2 at coordinator sample ``kc``: fills ``coord`` (N,), held until the next."""
    xi = np.empty(K.shape[0])
    coordinator_update_into(kind, K, S_rows, sigma, G, r0, uff, eps, layer_gain, variant, Gc, r0c, Gx, Bu,
                            eps_c, coord_mode, layer_gain_c, kc, xt, x, u_prev, coord, xi)


@njit(**_JIT_INLINE)
def coordinator_update_into(kind, K, S_rows, sigma, G, r0, uff, eps, layer_gain, variant, Gc, r0c, Gx, Bu, eps_c,
                            coord_mode, layer_gain_c, kc, xt, x, u_prev, coord, xi):
    """:func:`coordinator_update` with the scratch vector ``xi`` (N,) supplied (no allocation)."""
    n = K.shape[0]
    if kind != 2 and kind != 3:
        for i in range(n):
            coord[i] = 0.0
        return
    kc = min(kc, r0c.shape[0] - 1)
    _scaled_norms(sigma, xt, xi)
    for i in range(n):
        s = 0.0
        for m in range(3 * n):
            s += S_rows[i, m] * xt[m]
        rho = r0c[kc, i]
        if kind == 2:
            for j in range(n):
                rho += Gc[i, j] * xi[j]
        else:
            for m in range(3 * n):
                rho += Gx[i, m] * abs(x[m])
            for j in range(n):
                rho += Bu[i, j] * abs(u_prev[j])
        if kind == 2 and coord_mode == 1:
            coord[i] = rho
        else:
            phi, _ = _sat_term(rho, s, eps_c[i], layer_gain_c[i], variant)
            coord[i] = phi


@njit(**_JIT)
def control_law(kind, K, S_rows, sigma, G, r0, uff, eps, layer_gain, variant, Gc, r0c, Gx, Bu, eps_c,
                coord_mode, layer_gain_c, m_dh, m_mass, m_fm, m_Io, m_grav, m_mot, m_gain, m_xd, k, xt, x, coord,
                u_out, flags):
    """Control voltages at control sample ``k`` into ``u_out`` (N,); ``flags`` (N,) = 1 outside the layer."""
    n = K.shape[0]
    control_law_into(kind, K, S_rows, sigma, G, r0, uff, eps, layer_gain, variant, Gc, r0c, Gx, Bu, eps_c,
                     coord_mode, layer_gain_c, k, xt, x, coord, u_out, flags, np.empty(n), np.empty(n))
    if kind == 5 or kind == 6:
        model_term_into(kind, m_dh, m_mass, m_fm, m_Io, m_grav, m_mot, m_gain, m_xd, k, xt, x, u_out,
                        np.empty((8, n)))


@njit(**_JIT_INLINE)
def model_term_into(kind, m_dh, m_mass, m_fm, m_Io, m_grav, m_mot, m_gain, m_xd, k, xt, x, u_out, cw):
    """The nominal-model voltage of PD_GRAVITY (kind 5) and COMPUTED_TORQUE (kind 6), added to ``u_out``.

    One RNEA with its directional derivative on the controller's nominal model at the measured state:
    ``tau = M(q) v + C(q, qd) qd + g(q)`` and ``dtau`` its derivative along (qd, qdd, v_dot); the commanded
    current ``i = K_r^-1 (tau + J_r v + B_r qd)``, its rate ``di = K_r^-1 (dtau + J_r v_dot + B_r qdd)`` and the
    armature voltage ``R_a i + K_b n qd + L_a di``. PD_GRAVITY: qd = v = 0 and zero directions (the steady
    gravity voltage R_a K_r^-1 g(q)); COMPUTED_TORQUE: v = qdd_d - K_p e_q - K_d e_qd and
    v_dot = qddd_d - K_p e_qd - K_d e_qdd (e = measured - desired). ``cw`` (8, N) is scratch.

    The caller adds it after :func:`control_law_into` (which stops after the linear part for these kinds):
    two calls, each under CPython's 30-argument limit of a plain call (beyond it a call compiles to
    ``f(*args)``, which numba's inliner refuses).
    """
    n = m_mass.shape[0]
    kk = min(k, m_xd.shape[0] - 1)
    q = cw[0]
    qd = cw[1]
    v = cw[2]
    dq = cw[3]
    dqd = cw[4]
    dv = cw[5]
    tau = cw[6]
    dtau = cw[7]
    for i in range(n):
        q[i] = x[3 * i]
        if kind == 6:
            kp = m_gain[i, 0]
            kd = m_gain[i, 1]
            qd[i] = x[3 * i + 1]
            v[i] = (m_xd[kk, 0, i] - kp * xt[3 * i]) - kd * xt[3 * i + 1]
            dq[i] = x[3 * i + 1]
            dqd[i] = x[3 * i + 2]
            dv[i] = (m_xd[kk, 1, i] - kp * xt[3 * i + 1]) - kd * xt[3 * i + 2]
        else:
            qd[i] = 0.0
            v[i] = 0.0
            dq[i] = 0.0
            dqd[i] = 0.0
            dv[i] = 0.0
    rnea_directional_kernel(m_dh, m_mass, m_fm, m_Io, m_grav, q, qd, v, dq, dqd, dv, True, tau, dtau)
    for i in range(n):
        kr = m_mot[2, i]
        cur = ((tau[i] + m_mot[0, i] * v[i]) + m_mot[1, i] * qd[i]) / kr
        dcur = ((dtau[i] + m_mot[0, i] * dv[i]) + m_mot[1, i] * dqd[i]) / kr
        u_out[i] += (m_mot[3, i] * cur + m_mot[5, i] * qd[i]) + m_mot[4, i] * dcur


# Compiled on its own and called (not inlined at numba-IR level like the small helpers): the single-run loop
# calls it once per control sample. numba's IR inliner copies a callee's IR block by block, each copy
# duplicating the callee's whole variable scope: inlined, this law added about 6.5 s to the loop's compilation
# in a cold first simulate (25.8 against 19.2 s for the loop's body), on its own it compiles in about 1.5 s; the
# call costs the 5 s puma3 loop 2-5 %. The lane blocks have their own lane form of the laws.
@njit(**_JIT)
def control_law_into(kind, K, S_rows, sigma, G, r0, uff, eps, layer_gain, variant, Gc, r0c, Gx, Bu, eps_c,
                     coord_mode, layer_gain_c, k, xt, x, coord, u_out, flags, s, xi):
    """:func:`control_law` with the scratch vectors ``s``, ``xi`` (N,) supplied (no allocation per sample).
    The model-based kinds stop after the linear part: their caller adds :func:`model_term_into`."""
    n = K.shape[0]
    k = min(k, r0.shape[0] - 1)
    for i in range(n):
        acc = uff[k, i]
        for m in range(3 * n):
            acc -= K[i, m] * xt[m]
        u_out[i] = acc
        flags[i] = 0.0
    if kind == 0:
        return
    if kind == 5 or kind == 6:  # the model-based baselines: the caller adds model_term_into
        return
    for i in range(n):
        acc = 0.0
        for m in range(3 * n):
            acc += S_rows[i, m] * xt[m]
        s[i] = acc
    if kind == 4:  # centralized: vector CL term with scalar rho
        nrm = 0.0
        for m in range(3 * n):
            v = sigma[m // 3, m % 3] * xt[m]
            nrm += v * v
        rho = G[0, 0] * np.sqrt(nrm) + r0[k, 0]
        if rho <= 0.0:
            return
        mu_norm = 0.0
        for i in range(n):
            mu_norm += (rho * s[i]) ** 2
        mu_norm = np.sqrt(mu_norm)
        e = eps[0]
        if layer_gain[0] > 0.0:
            e = max(rho * rho / layer_gain[0], _TINY)
        for i in range(n):
            if mu_norm > e:
                u_out[i] -= rho * (rho * s[i]) / mu_norm
                flags[i] = 1.0
            else:
                u_out[i] -= rho * (rho * s[i]) / e
        return
    if kind == 2:  # HIER1: linear lower level plus the held coordinator term
        for i in range(n):
            if coord_mode == 1:
                phi, fl = _sat_term(coord[i], s[i], eps_c[i], layer_gain_c[i], variant)
                u_out[i] += phi
                flags[i] = fl
            else:
                u_out[i] += coord[i]
        return
    # ROBUST and the lower level of HIER2
    _scaled_norms(sigma, xt, xi)
    for i in range(n):
        rho = r0[k, i]
        for j in range(n):
            rho += G[i, j] * xi[j]
        phi, fl = _sat_term(rho, s[i], eps[i], layer_gain[i], variant)
        u_out[i] += phi
        flags[i] = fl
        if kind == 3:
            u_out[i] += coord[i]


# ------------------------------------------------------------------------------------------------
# the per-joint estimators' per-sample update (manipctl.simulation.sensing), written once: the single run
# and the lane blocks both call it
# ------------------------------------------------------------------------------------------------
@njit(**_JIT_INLINE)
def estimator_start(Z, zoff, zs, m, y, Z0, l, i):
    """z(0) = (y, Z0[l, i, 1], .., Z0[l, i, m-1]) at ``Z[zoff + r * zs]``, r < m (Z0: the rest of the initial
    state, zero from rest; with current sensing its current bias is the first measured current); returns the
    estimates (q^, qd^, qdd^)."""
    Z[zoff] = y
    for r in range(1, m):
        Z[zoff + r * zs] = Z0[l, i, r]
    return y, Z[zoff + zs], Z[zoff + 2 * zs]


@njit(**_JIT_INLINE)
def estimator_update(F, G, H, l, i, Z, zoff, zs, y, u, y2):
    """z(k) = F z(k-1) + g [y(k), y2(k)] + h u(k-1) for joint i (arrays of lane/run ``l``: ``F[l, i]`` (m, m),
    ``G[l, i]`` (m, p), ``H[l, i]`` (m,); m <= 5), the state at ``Z[zoff + r * zs]``; returns (q^, qd^, qdd^).
    ``y`` is the measured angle, ``y2`` the measured current (read only when p = 2: current sensing).

    Each row sums in one order, ``(((((F_r0 z0 + F_r1 z1) + F_r2 z2) + F_r3 z3) + F_r4 z4) + g_r0 y) [+ g_r1 y2]
    + h_r u``, in every path that calls it (the same bits for the same inputs)."""
    m = F.shape[2]
    p = G.shape[3]
    z0 = Z[zoff]
    z1 = Z[zoff + zs]
    z2 = Z[zoff + 2 * zs]
    z3 = Z[zoff + 3 * zs] if m > 3 else 0.0
    z4 = Z[zoff + 4 * zs] if m > 4 else 0.0
    for r in range(m):
        v = F[l, i, r, 0] * z0 + F[l, i, r, 1] * z1
        v = v + F[l, i, r, 2] * z2
        if m > 3:
            v = v + F[l, i, r, 3] * z3
        if m > 4:
            v = v + F[l, i, r, 4] * z4
        v = v + G[l, i, r, 0] * y
        if p > 1:
            v = v + G[l, i, r, 1] * y2
        v = v + H[l, i, r] * u
        Z[zoff + r * zs] = v
    return Z[zoff], Z[zoff + zs], Z[zoff + 2 * zs]


keyed_all(globals())


# ---- numpy references (for the tests that cross-check the compiled kernels) ---------------------
def _sat_ref(rho, s, eps, gain, variant):
    if rho <= 0.0:
        return 0.0, 0.0
    mu = rho * s if variant == 0 else s
    if gain > 0.0:
        eps = max((rho * rho if variant == 0 else rho) / gain, _TINY)
    if abs(mu) > eps:
        return -rho * np.sign(mu), 1.0
    return -rho * mu / eps, 0.0


def coordinator_update_reference(ca: ControllerArrays, kc: int, xt, x, u_prev) -> np.ndarray:
    """Plain-numpy twin of :func:`coordinator_update`."""
    n = ca.n
    if ca.kind not in (HIER1, HIER2):
        return np.zeros(n)
    kc = min(kc, ca.r0c.shape[0] - 1)
    xi = np.linalg.norm(ca.sigma * np.asarray(xt).reshape(n, 3), axis=1)
    s = ca.S_rows @ xt
    if ca.kind == HIER1:
        rho = ca.r0c[kc] + ca.Gc @ xi
        if ca.coord_mode == 1:
            return rho
    else:
        rho = ca.r0c[kc] + ca.Gx @ np.abs(x) + ca.Bu @ np.abs(u_prev)
    return np.array([_sat_ref(rho[i], s[i], ca.eps_c[i], ca.layer_gain_c[i], ca.variant)[0] for i in range(n)])


def control_law_reference(ca: ControllerArrays, k: int, xt, x, coord) -> tuple[np.ndarray, np.ndarray]:
    """Plain-numpy twin of :func:`control_law`: returns (u, flags)."""
    n = ca.n
    k = min(k, ca.n_samples - 1)
    xt = np.asarray(xt, float)
    u = ca.uff[k] - ca.K @ xt
    flags = np.zeros(n)
    if ca.kind == LINEAR:
        return u, flags
    if ca.kind in (PD_GRAVITY, COMPUTED_TORQUE):
        return u + model_voltage_reference(ca, k, xt, x), flags
    s = ca.S_rows @ xt
    if ca.kind == CENTRAL:
        rho = ca.G[0, 0] * np.linalg.norm(ca.sigma.ravel() * xt) + ca.r0[k, 0]
        if rho <= 0:
            return u, flags
        mu = rho * s
        e = ca.eps[0] if ca.layer_gain[0] <= 0 else max(rho * rho / ca.layer_gain[0], _TINY)
        if np.linalg.norm(mu) > e:
            return u - rho * mu / np.linalg.norm(mu), np.ones(n)
        return u - rho * mu / e, flags
    if ca.kind == HIER1:
        if ca.coord_mode == 1:
            for i in range(n):
                phi, flags[i] = _sat_ref(coord[i], s[i], ca.eps_c[i], ca.layer_gain_c[i], ca.variant)
                u[i] += phi
            return u, flags
        return u + np.asarray(coord), flags
    xi = np.linalg.norm(ca.sigma * xt.reshape(n, 3), axis=1)
    rho = ca.r0[k] + ca.G @ xi
    for i in range(n):
        phi, flags[i] = _sat_ref(rho[i], s[i], ca.eps[i], ca.layer_gain[i], ca.variant)
        u[i] += phi
    if ca.kind == HIER2:
        u = u + np.asarray(coord)
    return u, flags


def model_voltage_reference(ca: ControllerArrays, k: int, xt, x) -> np.ndarray:
    """Plain-numpy twin of the model term of PD_GRAVITY / COMPUTED_TORQUE (:func:`model_term_into`), on the
    Lagrange-Euler formulas of :mod:`manipctl.dynamics.lagrange` (an independent computation of M, C qd and g;
    D-H geometry only) with the torque's rate by a fourth-order central difference along (qd, qdd, v_dot)."""
    from manipctl.dynamics import lagrange
    from manipctl.dynamics.params import RigidBodyParams

    n = ca.n
    xt = np.asarray(xt, float).reshape(n, 3)
    x = np.asarray(x, float).reshape(n, 3)
    p = RigidBodyParams(dh=ca.m_dh, mass=ca.m_mass, first_moment=ca.m_fm, inertia_origin=ca.m_Io,
                        gravity=ca.m_grav)
    Jr, Br, Kr, Ra, La, Kb = (ca.m_mot[r] for r in range(6))
    q = x[:, 0]
    if ca.kind == PD_GRAVITY:
        return Ra * lagrange.gravity(p, q) / Kr
    kk = min(k, ca.m_xd.shape[0] - 1)
    kp, kd = ca.m_gain[:, 0], ca.m_gain[:, 1]
    qd, qdd = x[:, 1], x[:, 2]
    v = ca.m_xd[kk, 0] - kp * xt[:, 0] - kd * xt[:, 1]
    dv = ca.m_xd[kk, 1] - kp * xt[:, 1] - kd * xt[:, 2]

    def torque(e):
        qq, vv, aa = q + e * qd, qd + e * qdd, v + e * dv
        return lagrange.mass_matrix(p, qq) @ aa + lagrange.coriolis(p, qq, vv) + lagrange.gravity(p, qq)

    h = 1e-4
    dtau = (8.0 * (torque(h) - torque(-h)) - (torque(2 * h) - torque(-2 * h))) / (12.0 * h)
    cur = (torque(0.0) + Jr * v + Br * qd) / Kr
    dcur = (dtau + Jr * dv + Br * qdd) / Kr
    return Ra * cur + Kb * qd + La * dcur
