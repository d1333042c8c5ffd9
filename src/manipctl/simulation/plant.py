"""Compiled plant kernels of the simulator: model A, factorised model B with structural perturbation,
RK4 with a held input, the acceleration sensor, and a counter-based Gaussian noise source.

Everything here is ``@njit(cache=True)``, fastmath off, and works on flat float64 arrays that the engine
allocates once per run (no allocation in the per-step path).

Drive current limit (model A)
-----------------------------
Row :data:`MOT_IMAX` of the motor table is each drive's armature-current limit I_max (inf: none). A
drive with current limiting keeps ``|i_a| <= I_max``: the state is the projected ODE of the armature
circuit, ``di_a/dt = 0`` where ``i_a = +I_max`` and the circuit pushes it up (or ``-I_max`` and down), so
the drive's effective voltage is then ``R_a i_a + K_b n qd`` and the motor torque ``K_a I_max``. In RK4
(:func:`rk4_step_a`, and the lane twin in :mod:`manipctl.simulation.lanes`) every stage state's current
is projected onto [-I_max, I_max], every stage's current rate is clamped there, and the new state is
projected. With I_max = inf (or a current that never reaches it) every comparison is false and the
arithmetic is bit for bit the unlimited plant's. Rows :data:`MOT_IREF` (the current the reports compare
with: the limit, else the motor's rating, else inf) and :data:`MOT_KA` (K_a, motor side) are read by the
metric accumulator only. The factorised model B has no current state: a current limit is refused there
(:meth:`manipctl.simulation.scenario.Scenario.resolve_settings`).

Two model-A paths
-----------------
* :func:`rk4_step_a` -- the hot path of the engine: the joint acceleration comes from a compiled
  dynamics callback ``accel(P, mot, x, qdd)`` of :mod:`manipctl.dynamics.codegen` (generated closed
  forms for the robot's geometry, or the recursive kernels behind the same signature) with the
  parameter vector ``P`` of the true plant;
* :func:`accel_a`, :func:`rhs_a` and :func:`rk4_step` -- the same model on the recursive kernels of
  :mod:`manipctl.dynamics.recursive` (the factorised model B always uses these).

Flat data
---------
Rigid body: ``dh (N, 4), mass (N,), fm (N, 3), Io (N, 3, 3), grav (3,)`` as in
:class:`~manipctl.dynamics.params.RigidBodyParams`. Motors: ``mot (8, N)`` with rows
:data:`MOT_JR` .. :data:`MOT_KU` (joint-side shorthand of methods §2.1)::

    0 J_r = J_m n^2   1 B_r = B_m n^2   2 K_r = K_a n   3 R_a   4 L_a   5 K_b n   6 K_E   7 K_u

States are subsystem-major (3N,): model A ``(q, qd, i_a)``, model B ``(q, qd, qdd)`` per joint.

Models
------
* model A (the default plant, methods §2.5)::

      H qdd = K_r i_a - B_r qd - coriolis - G,      L_a di_a/dt = u - R_a i_a - K_b n qd

* model B factorised with the interconnection matrix E (methods §2.4, §7.4), jerk row of joint i::

      qddd_i = sum_j E_ij [ (Psi0)_ij q_j + (Psi1)_ij qd_j + (Psi2)_ij qdd_j + (B_theta)_ij u_j ] + gamma_i

  with ``E_ii = 1`` and the grouping of :meth:`manipctl.dynamics.integrated.IntegratedModel.matrices_b`
  (``C~ = Mdot + D V(qd)``, ``D~ = Ddot V(qd) + D V(qdd)``), so that E = 1 is exactly model B. The torque
  derivatives are exact (forward-mode AD of the Newton-Euler recursion, composed from
  ``rnea_directional_kernel``: 18 directional evaluations per right-hand side for N = 3).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, uint64

from manipctl._jit.cache import keyed_all, plain_bools
from manipctl._jit.intrinsics import data_ptr
from manipctl._jit.options import JIT as _JIT, JIT_INLINE as _JIT_INLINE
from manipctl.dynamics.modelb import model_b_matrices
from manipctl.dynamics.motor_table import (MOT_BR, MOT_JR, MOT_KB, MOT_KE, MOT_KR, MOT_KU, MOT_LA, MOT_RA,
                                           motor_table)
from manipctl.dynamics.recursive import chol_factor, chol_solve, dynamics_terms

__all__ = [
    "MOT_BR",
    "MOT_IMAX",
    "MOT_IREF",
    "MOT_JR",
    "MOT_KA",
    "MOT_KB",
    "MOT_KE",
    "MOT_KR",
    "MOT_KU",
    "MOT_LA",
    "MOT_RA",
    "N_MOT",
    "PLANT_A",
    "PLANT_B",
    "accel_a",
    "chol_factor",
    "chol_solve",
    "current_from_accel",
    "drive_table",
    "gauss",
    "model_b_matrices",
    "motor_table",
    "project_current",
    "quantize",
    "rhs_a",
    "rhs_b_factorised",
    "rk4_step",
    "rk4_step_a",
]

#: Rows 8-10 of the simulator's motor table: the drive's current limit I_max (A, inf: none), the current
#: the metrics compare with (A, inf: none) and the motor-side torque constant K_a (N m/A). The dynamics
#: callbacks read rows 0-7 only (their (8, N) layout is the first 8 N entries).
MOT_IMAX, MOT_IREF, MOT_KA = 8, 9, 10
N_MOT = 11
PLANT_A, PLANT_B = 0, 1


def drive_table(motors, current_limit=None, current_reference=None) -> np.ndarray:
    """The simulator's (11, N) motor table: :func:`motor_table` and the rows :data:`MOT_IMAX`,
    :data:`MOT_IREF`, :data:`MOT_KA`. Stacked motors (arrays (S, N)) give (11, S, N).

    ``current_limit`` and ``current_reference`` (N,) or (S, N), A (default inf: none).
    """
    ka = np.asarray(motors.torque_constant, dtype=np.float64)
    inf = np.full(ka.shape, np.inf)
    ilim = inf if current_limit is None else np.broadcast_to(np.asarray(current_limit, dtype=np.float64), ka.shape)
    iref = inf if current_reference is None else np.broadcast_to(np.asarray(current_reference, dtype=np.float64),
                                                                 ka.shape)
    return np.ascontiguousarray(np.concatenate([motor_table(motors), np.stack([ilim, iref, ka])]), dtype=np.float64)


def project_current(x0: np.ndarray, current_limit) -> np.ndarray:
    """A model-A state (..., 3N) with each current clipped to [-I_max, I_max] (``current_limit`` (..., N), inf:
    none; a no-op, bit for bit, where the current is within its limit). A new array."""
    x = np.array(x0, dtype=np.float64, copy=True)
    n = x.shape[-1] // 3
    x3 = x.reshape(x.shape[:-1] + (n, 3))
    lim = np.asarray(current_limit, dtype=np.float64)
    x3[..., 2] = np.where(x3[..., 2] > lim, lim, np.where(x3[..., 2] < -lim, -lim, x3[..., 2]))
    return x


@njit(**_JIT_INLINE)
def _limit_rate(di, ia, imax):
    """The current rate with the drive's limit: 0 where ``i_a`` is at (or beyond) +-I_max and ``di``
    pushes outward, else ``di`` unchanged (the projected ODE of the module notes)."""
    if ia >= imax and di > 0.0:
        return 0.0
    if ia <= -imax and di < 0.0:
        return 0.0
    return di


@njit(**_JIT_INLINE)
def _limit_current(ia, imax):
    """``i_a`` projected onto [-I_max, I_max] (unchanged within it, and NaN stays NaN)."""
    if ia > imax:
        return imax
    if ia < -imax:
        return -imax
    return ia


# ------------------------------------------------------------------------------------------------
# model A
# ------------------------------------------------------------------------------------------------
@njit(**_JIT_INLINE)
def accel_a(dh, mass, fm, Io, grav, mot, q, qd, ia, M, bias, L, qdd):
    """Joint acceleration of model A (the acceleration sensor of methods §2.5), into ``qdd`` (N,).

    ``qdd = H^{-1} (K_r i_a - B_r qd - coriolis - G)``; ``M``, ``L`` (N, N) and ``bias`` (N,) are scratch
    (on return ``M`` holds H and ``L`` its Cholesky factor). Returns False if H is not positive definite.
    """
    n = q.shape[0]
    dynamics_terms(dh, mass, fm, Io, grav, q, qd, M, bias)
    for i in range(n):
        M[i, i] += mot[MOT_JR, i]
        qdd[i] = mot[MOT_KR, i] * ia[i] - mot[MOT_BR, i] * qd[i] - bias[i]
    if not chol_factor(M, L):
        return False
    chol_solve(L, qdd, qdd)
    return True


@njit(**_JIT_INLINE)
def current_from_accel(dh, mass, fm, Io, grav, mot, q, qd, qdd, M, bias, ia):
    """Armature currents that produce ``qdd``: ``K_r^{-1} (H qdd + B_r qd + coriolis + G)`` into ``ia``."""
    n = q.shape[0]
    dynamics_terms(dh, mass, fm, Io, grav, q, qd, M, bias)
    for i in range(n):
        t = bias[i] + mot[MOT_JR, i] * qdd[i] + mot[MOT_BR, i] * qd[i]
        for j in range(n):
            t += M[i, j] * qdd[j]
        ia[i] = t / mot[MOT_KR, i]


# Not inlined: its one caller, rk4_step, is the model-B path of the engine (model A runs on rk4_step_a), and
# four inlined copies in every rk4_step specialisation cost compile time for code the engine never runs
@plain_bools
@njit(**_JIT)
def rhs_a(dh, mass, fm, Io, grav, mot, x, u, out, q, qd, ia, qdd, M, bias, L, mech_ready):
    """Model A right-hand side ``out = f(x, u)`` (3N,).

    With ``mech_ready`` the q and qd rows of ``out`` already hold ``qd`` and ``qdd`` at ``x`` (the engine
    computed them for the acceleration sensor); only the current rows are filled. Returns False if H is
    not positive definite.
    """
    n = q.shape[0]
    for i in range(n):
        q[i] = x[3 * i]
        qd[i] = x[3 * i + 1]
        ia[i] = x[3 * i + 2]
    if not mech_ready:
        if not accel_a(dh, mass, fm, Io, grav, mot, q, qd, ia, M, bias, L, qdd):
            return False
        for i in range(n):
            out[3 * i] = qd[i]
            out[3 * i + 1] = qdd[i]
    for i in range(n):
        out[3 * i + 2] = (u[i] - mot[MOT_RA, i] * ia[i] - mot[MOT_KB, i] * qd[i]) / mot[MOT_LA, i]
    return True


# ------------------------------------------------------------------------------------------------
# model B, factorised (structural perturbation, methods §7.4)
# ------------------------------------------------------------------------------------------------
@njit(**_JIT)
def rhs_b_factorised(dh, mass, fm, Io, grav, mot, E, factored, gl_nodes, gl_weights, x, u, out,
                     q, qd, qdd, Psi, ws_nn, ws_nc, ws_v):
    """Model B right-hand side with interconnections scaled by E (E_ii treated as 1), ``out`` (3N,).

    ``Psi`` (5, N, N) scratch receives Psi0, Psi1, Psi2, B_theta and (row 0 of slot 4) gamma.
    Returns False if H is not positive definite.
    """
    n = q.shape[0]
    for i in range(n):
        q[i] = x[3 * i]
        qd[i] = x[3 * i + 1]
        qdd[i] = x[3 * i + 2]
    gam = Psi[4, 0]
    if not model_b_matrices(dh, mass, fm, Io, grav, mot, q, qd, qdd, factored, gl_nodes, gl_weights,
                            Psi[0], Psi[1], Psi[2], Psi[3], gam, ws_nn, ws_nc, ws_v):
        return False
    for i in range(n):
        acc = 0.0
        for j in range(n):
            t = Psi[0, i, j] * q[j] + Psi[1, i, j] * qd[j] + Psi[2, i, j] * qdd[j] + Psi[3, i, j] * u[j]
            acc += t if i == j else E[i, j] * t
        out[3 * i] = qd[i]
        out[3 * i + 1] = qdd[i]
        out[3 * i + 2] = acc + gam[i]
    return True


# ------------------------------------------------------------------------------------------------
# one RK4 step with the input held
# ------------------------------------------------------------------------------------------------
@njit(**_JIT_INLINE)
def _rhs(plant, dh, mass, fm, Io, grav, mot, E, factored, gl_nodes, gl_weights, x, u, out, mech_ready,
         q, qd, ia, qdd, M, bias, L, Psi, ws_nn, ws_nc, ws_v):
    if plant == 0:
        return rhs_a(dh, mass, fm, Io, grav, mot, x, u, out, q, qd, ia, qdd, M, bias, L, mech_ready)
    return rhs_b_factorised(dh, mass, fm, Io, grav, mot, E, factored, gl_nodes, gl_weights, x, u, out,
                            q, qd, qdd, Psi, ws_nn, ws_nc, ws_v)


@njit(**_JIT)
def rk4_step(plant, dh, mass, fm, Io, grav, mot, E, factored, gl_nodes, gl_weights, x, u, h,
             k1_ready, k1, k2, k3, k4, xt, q, qd, ia, qdd, M, bias, L, Psi, ws_nn, ws_nc, ws_v):
    """Advance ``x`` (3N,) in place by one classical RK4 step of size ``h`` with ``u`` held.

    ``k1 .. k4`` (3N,) receive the stages; with ``k1_ready`` (model A only) the mechanical rows of stage 1
    are already filled. Returns False if H lost positive definiteness at some stage. No current limit here:
    the simulator runs model B through it (no current state); its model-A path is :func:`rk4_step_a`.
    """
    m = x.shape[0]
    hh = 0.5 * h
    if not _rhs(plant, dh, mass, fm, Io, grav, mot, E, factored, gl_nodes, gl_weights, x, u, k1, k1_ready,
                q, qd, ia, qdd, M, bias, L, Psi, ws_nn, ws_nc, ws_v):
        return False
    for r in range(m):
        xt[r] = x[r] + hh * k1[r]
    if not _rhs(plant, dh, mass, fm, Io, grav, mot, E, factored, gl_nodes, gl_weights, xt, u, k2, False,
                q, qd, ia, qdd, M, bias, L, Psi, ws_nn, ws_nc, ws_v):
        return False
    for r in range(m):
        xt[r] = x[r] + hh * k2[r]
    if not _rhs(plant, dh, mass, fm, Io, grav, mot, E, factored, gl_nodes, gl_weights, xt, u, k3, False,
                q, qd, ia, qdd, M, bias, L, Psi, ws_nn, ws_nc, ws_v):
        return False
    for r in range(m):
        xt[r] = x[r] + h * k3[r]
    if not _rhs(plant, dh, mass, fm, Io, grav, mot, E, factored, gl_nodes, gl_weights, xt, u, k4, False,
                q, qd, ia, qdd, M, bias, L, Psi, ws_nn, ws_nc, ws_v):
        return False
    h6 = h / 6.0
    for r in range(m):
        x[r] = x[r] + h6 * (k1[r] + 2.0 * k2[r] + 2.0 * k3[r] + k4[r])
    return True


@njit(**_JIT_INLINE)
def _stage_a(accel, p_P, p_mot, mot, xs, u, k, qdd, has_ilim):
    """Model-A right-hand side at ``xs`` into ``k`` (3N,) with the acceleration from ``accel``."""
    n = qdd.shape[0]
    if not accel(p_P, p_mot, data_ptr(xs), data_ptr(qdd)):
        return False
    for i in range(n):
        k[3 * i] = xs[3 * i + 1]
        k[3 * i + 1] = qdd[i]
        di = (u[i] - mot[MOT_RA, i] * xs[3 * i + 2] - mot[MOT_KB, i] * xs[3 * i + 1]) / mot[MOT_LA, i]
        k[3 * i + 2] = _limit_rate(di, xs[3 * i + 2], mot[MOT_IMAX, i]) if has_ilim else di
    return True


@njit(**_JIT_INLINE)
def _project_stage(xs, mot, n):
    """Stage state ``xs`` (3N,): each current projected onto its drive's limit."""
    for i in range(n):
        xs[3 * i + 2] = _limit_current(xs[3 * i + 2], mot[MOT_IMAX, i])


@njit(**_JIT_INLINE)
def rk4_step_a(accel, p_P, mot, x, u, h, k1_ready, k1, k2, k3, k4, xt, qdd, has_ilim):
    """One classical RK4 step of model A, ``x`` (3N,) advanced in place with ``u`` (N,) held.

    ``accel`` is a dynamics callback (:data:`manipctl.dynamics.codegen.ACCEL_SIG`) and ``p_P`` the data
    pointer of its parameter vector (:func:`manipctl._jit.intrinsics.data_ptr`); ``mot`` the (8, N)
    motor table. With ``k1_ready`` the mechanical rows of ``k1``
    already hold ``(qd, qdd)`` at ``x`` (the engine's acceleration sensor computed them). ``k1 .. k4``,
    ``xt`` (3N,) and ``qdd`` (N,) are scratch. Returns False if H lost positive definiteness at a stage.
    Same arithmetic as :func:`rk4_step` on :func:`rhs_a`, plus the drive's current limit (row
    :data:`MOT_IMAX`; the module notes): stage states and the new state projected, current rates clamped.
    ``has_ilim``: some joint has a finite limit (without one the projections are the identity, skipped).
    """
    n = qdd.shape[0]
    m = x.shape[0]
    hh = 0.5 * h
    p_mot = data_ptr(mot)
    if k1_ready:
        for i in range(n):
            di = (u[i] - mot[MOT_RA, i] * x[3 * i + 2] - mot[MOT_KB, i] * x[3 * i + 1]) / mot[MOT_LA, i]
            k1[3 * i + 2] = _limit_rate(di, x[3 * i + 2], mot[MOT_IMAX, i]) if has_ilim else di
    elif not _stage_a(accel, p_P, p_mot, mot, x, u, k1, qdd, has_ilim):
        return False
    for r in range(m):
        xt[r] = x[r] + hh * k1[r]
    if has_ilim:
        _project_stage(xt, mot, n)
    if not _stage_a(accel, p_P, p_mot, mot, xt, u, k2, qdd, has_ilim):
        return False
    for r in range(m):
        xt[r] = x[r] + hh * k2[r]
    if has_ilim:
        _project_stage(xt, mot, n)
    if not _stage_a(accel, p_P, p_mot, mot, xt, u, k3, qdd, has_ilim):
        return False
    for r in range(m):
        xt[r] = x[r] + h * k3[r]
    if has_ilim:
        _project_stage(xt, mot, n)
    if not _stage_a(accel, p_P, p_mot, mot, xt, u, k4, qdd, has_ilim):
        return False
    h6 = h / 6.0
    for r in range(m):
        x[r] = x[r] + h6 * (k1[r] + 2.0 * k2[r] + 2.0 * k3[r] + k4[r])
    if has_ilim:
        _project_stage(x, mot, n)
    return True


# ------------------------------------------------------------------------------------------------
# measurement noise: counter-based (stateless) standard normals
# ------------------------------------------------------------------------------------------------
@njit(**_JIT)
def _splitmix64(z):
    z = z + uint64(0x9E3779B97F4A7C15)
    z = (z ^ (z >> uint64(30))) * uint64(0xBF58476D1CE4E5B9)
    z = (z ^ (z >> uint64(27))) * uint64(0x94D049BB133111EB)
    return z ^ (z >> uint64(31))


@njit(**_JIT)
def gauss(seed, sample, channel):
    """Standard normal number keyed by (seed, sample, channel): a pure function (SplitMix64 + Box-Muller).

    The same key gives the same bits in any thread and any run, so single runs, serial batches and
    parallel batches see identical noise.
    """
    key = _splitmix64(uint64(seed)) ^ _splitmix64(uint64(sample) * uint64(0x100000001B3) + uint64(channel))
    h1 = _splitmix64(key)
    h2 = _splitmix64(h1 ^ uint64(0xD1B54A32D192ED03))
    u1 = (float(h1 >> uint64(11)) + 0.5) * (1.0 / 9007199254740992.0)
    u2 = float(h2 >> uint64(11)) * (1.0 / 9007199254740992.0)
    return math.sqrt(-2.0 * math.log(u1)) * math.cos(2.0 * math.pi * u2)


@njit(**_JIT)
def quantize(v, res):
    """Encoder reading ``res * floor(v / res + 1/2)`` (res > 0)."""
    return res * math.floor(v / res + 0.5)


keyed_all(globals())
