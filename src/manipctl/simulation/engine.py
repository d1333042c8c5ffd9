"""The sampled-data closed-loop simulator: one compiled loop per run.

Timing convention (docs/conventions.md, "Simulation timing")
----------------------------------------------------
Time is counted in integer ticks of the base step h (``Scenario.step``); tick j is t = j h. The
control period is ``T = r h`` (r integer) and control sample k is tick ``k r``; the coordinator
period is ``T_c = c T`` and coordinator sample kc is control sample ``kc c``. At control sample k
the loop, in this order,

1. switches the plant's payload if a payload change falls on this tick (so the sensors see the
   right limit of the acceleration);
2. measures: ``q_m = Q(q + n_q)``, ``qd_m = qd + n_qd``, ``qdd_m = qdd + n_qdd``, where qdd is the
   acceleration-sensor reading computed from the plant's true current (methods §2.5; model A:
   ``H^{-1}(K_r i_a - B_r qd - coriolis - G)``; factorised model B: its qdd state), n are the
   scenario's seeded Gaussian noises and Q the encoder quantisation. With a measurement delay of D ticks
   (``Scenario.measurement_delay``) the sensors read the state of tick ``k r - D`` instead (a ring
   buffer of past states; the initial state before t = 0). With a per-joint estimator
   (``Scenario.observer``, :mod:`manipctl.simulation.sensing`) only ``q_m`` is read: the law gets each
   joint's estimate (q^, qd^, qdd^) = z_i(k), ``z_i(k) = F_i z_i(k-1) + g_i q_m,i + h_i u_i(k-1)``
   (:func:`~manipctl.simulation.controllers.estimator_update`), u(k-1) the voltage applied on
   [t_{k-1}, t_k);
3. forms the error ``xt = x_m - x_d(t_k)`` with ``x_d = (q_d, qd_d, qdd_d)`` (the jerk reaches the
   controller only through the design's schedules);
4. at coordinator samples runs ``coordinator_update`` (its output is held until the next one);
5. runs ``control_law`` -> ``u_cmd(t_k)``;
6. delay: without it the voltage applied on [t_k, t_{k+1}) is ``u_cmd(t_k)``; with the one-sample
   computation delay it is ``u_cmd(t_{k-1})``, and on [t_0, t_1) the static holding voltage
   ``R_a i_a(0) + K_b n qd(0)`` (which keeps di_a/dt = 0 at t = 0);
7. saturation: the applied voltage is clipped to +-``voltage_limit``;
8. logs sample k and advances the plant by r RK4 steps of size h with that voltage held (each drive's
   armature current kept within its current limit, if it has one: :mod:`manipctl.simulation.plant`,
   "Drive current limit").

The coordinator's "last controls" ``u(t_k^-)`` are the voltages applied on [t_{k-1}, t_k) (the
holding voltage before t_0). The last sample (t = duration) is measured, controlled and logged but
its voltage is never applied.

Divergence is an answer: a non-finite state or voltage, an H that is not positive definite, a
tracking error above ``divergence_error`` (checked at control samples), or |qd| / |i_a| above the
sanity limits (checked after every step) stop the run with status "diverged"; the samples logged
up to that point are kept.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any, Protocol, runtime_checkable

import numpy as np
from numba import njit

from manipctl.description.robot import Robot
from manipctl.dynamics.integrated import IntegratedModel, build_model
from manipctl.errors import ConfigError, SimulationError
from manipctl.simulation.metrics import accumulate, new_accumulator
from manipctl.simulation.result import SimResult, build_result
from manipctl.dynamics.codegen import DynamicsKernels, dynamics_kernels
from manipctl._jit.cache import keyed_all
from manipctl._jit.intrinsics import borrow_tuple, data_ptr
from manipctl._jit.options import JIT as _JIT, JIT_INLINE as _JIT_INLINE
from manipctl.dynamics.recursive import geometry_array
from manipctl.dynamics.recursive import gravity as recursive_gravity
from manipctl.simulation.controllers import (
    COMPUTED_TORQUE,
    PD_GRAVITY,
    ControllerArrays,
    control_law_into,
    coordinator_update_into,
    estimator_start,
    estimator_update,
    model_term_into,
)
from manipctl.simulation.plant import (
    MOT_IMAX,
    MOT_KB,
    MOT_RA,
    PLANT_A,
    PLANT_B,
    accel_a,
    current_from_accel,
    gauss,
    drive_table,
    project_current,
    quantize,
    rk4_step,
    rk4_step_a,
)
from manipctl.simulation.records import (ControlRecord, LimitRecord, OutputRecord, PlantRecord, ScheduleRecord,
                                         SensorRecord, record_stop)
from manipctl.simulation.scenario import ResolvedScenario, Scenario
from manipctl.simulation.sensing import EstimatorArrays, estimator_arrays
from manipctl.trajectory import Trajectory, run_trajectory, sample_grid

__all__ = [
    "CAUSES",
    "LOG_VARS",
    "DesignLike",
    "PreparedRun",
    "as_model",
    "closed_loop",
    "prepare_run",
    "simulate",
]

#: Logged per-sample variables (axis 1 of the log array), in order.
LOG_VARS: tuple[str, ...] = ("q", "qd", "qdd", "i_a", "q_meas", "qd_meas", "qdd_meas", "u", "u_cmd",
                             "outside_layer", "saturated")
(_LQ, _LQD, _LQDD, _LIA, _LQM, _LQDM, _LQDDM, _LU, _LUC, _LFL, _LSAT) = range(len(LOG_VARS))

#: Divergence causes (code -> text); 0 = none.
CAUSES = {0: "", 1: "non-finite state", 2: "tracking error above the divergence limit",
          3: "joint velocity above the sanity limit", 4: "armature current above the sanity limit",
          5: "total inertia H not positive definite", 6: "non-finite control voltage"}

# Gauss-Legendre nodes on [0, 1] for the factored-gravity mean-value factor (as in dynamics.integrated)
_GL_NODES, _GL_WEIGHTS = np.polynomial.legendre.leggauss(24)
_GL_NODES = np.ascontiguousarray(0.5 * (_GL_NODES + 1.0))
_GL_WEIGHTS = np.ascontiguousarray(0.5 * _GL_WEIGHTS)


@runtime_checkable
class DesignLike(Protocol):
    """What the simulator needs from a controller design.

    Attributes
    ----------
    name : str
        Label for reports.
    controller : str
        Kind of law (``"linear"``, ``"robust"``, ``"hier1"``, ...), for reports.
    control_period_s : float
        Control sampling period T, s (a scenario may override it).
    coordinator_period_s : float or None
        Coordinator period, s (None: no coordinator).
    """

    name: str
    controller: str
    control_period_s: float
    coordinator_period_s: float | None

    def controller_arrays(self, sample_times: np.ndarray, coordinator_times: np.ndarray,
                          trajectory: Trajectory) -> ControllerArrays:
        """Flat controller arrays for the run's control samples (n_s,) and coordinator samples (n_c,)."""
        ...

    def to_dict(self) -> dict:
        """JSON-serialisable description."""
        ...


# ------------------------------------------------------------------------------------------------
# the compiled loop
# ------------------------------------------------------------------------------------------------
# The controller's arguments are the tuple ControllerArrays.kernel_args(), unpacked here (numba's IR inliner
# does not take *args). These wrappers are inlined; the law itself, control_law_into, is a call (its
# definition in simulation/controllers.py says why).
@njit(**_JIT_INLINE)
def _control(kind, ca_args, k, xt, x, coord, u_out, flags, s, xi):
    (K, S_rows, sigma, G, r0, uff, eps, layer_gain, variant, Gc, r0c, Gx, Bu, eps_c, coord_mode,
     layer_gain_c, m_dh, m_mass, m_fm, m_Io, m_grav, m_mot, m_gain, m_xd) = ca_args
    control_law_into(kind, K, S_rows, sigma, G, r0, uff, eps, layer_gain, variant, Gc, r0c, Gx, Bu, eps_c,
                     coord_mode, layer_gain_c, k, xt, x, coord, u_out, flags, s, xi)


@njit(**_JIT_INLINE)
def _model_term(kind, ca_args, k, xt, x, u_out, cw):
    """The nominal-model voltage of the model-based baselines (PD_GRAVITY, COMPUTED_TORQUE), added to ``u_out``."""
    (K, S_rows, sigma, G, r0, uff, eps, layer_gain, variant, Gc, r0c, Gx, Bu, eps_c, coord_mode,
     layer_gain_c, m_dh, m_mass, m_fm, m_Io, m_grav, m_mot, m_gain, m_xd) = ca_args
    if kind == PD_GRAVITY or kind == COMPUTED_TORQUE:  # the loop's marker allows it; the run's law decides
        model_term_into(kind, m_dh, m_mass, m_fm, m_Io, m_grav, m_mot, m_gain, m_xd, k, xt, x, u_out, cw)


@njit(**_JIT_INLINE)
def _coordinator(kind, ca_args, kc, xt, x, u_prev, coord, xi):
    (K, S_rows, sigma, G, r0, uff, eps, layer_gain, variant, Gc, r0c, Gx, Bu, eps_c, coord_mode,
     layer_gain_c, m_dh, m_mass, m_fm, m_Io, m_grav, m_mot, m_gain, m_xd) = ca_args
    coordinator_update_into(kind, K, S_rows, sigma, G, r0, uff, eps, layer_gain, variant, Gc, r0c, Gx, Bu, eps_c,
                            coord_mode, layer_gain_c, kc, xt, x, u_prev, coord, xi)


def closed_loop(dyn_accel, plant, sensors, limits, schedule, control, out) -> None:
    """One closed-loop run (see the module docstring for the timing): :func:`_closed_loop` specialised to the run.

    The compiled loop's code for a model-B plant and for the model-based laws (PD_GRAVITY, COMPUTED_TORQUE: an
    RNEA with its directional derivative every sample) sits behind two of its arguments, ``None`` when the run
    does not need that code: numba removes the branches on ``arg is None`` of a ``None`` argument before it types
    a function, so such a run's loop compiles without it (a model-A plant with any other law: the common case,
    and a cold first ``simulate``'s compilation in under half the time). The other runs compile their own
    specialisation, once; numba's cache keeps each. Arguments as :func:`_closed_loop`'s, less the two.
    """
    model_b = None if int(plant.model) == PLANT_A else int(plant.model)
    kind = int(control.kind)
    model_law = kind if kind in (PD_GRAVITY, COMPUTED_TORQUE) else None
    _closed_loop(dyn_accel, plant, model_b, sensors, limits, schedule, control, model_law, out)


@njit(**_JIT)
def _closed_loop(dyn_accel, plant, model_b, sensors, limits, schedule, control, model_law, out):
    """The compiled closed loop of :func:`closed_loop`.

    Parameters (arrays float64 and C-contiguous unless noted; the records of
    :mod:`manipctl.simulation.records`)
    ----------
    dyn_accel : numba cfunc
        Model-A acceleration callback (:data:`manipctl.dynamics.codegen.ACCEL_SIG`) of the plant's
        geometry (generated closed forms or the recursive kernels); the model-A path uses it for the
        acceleration sensor and every RK4 stage, with ``plant.params1`` / ``plant.params2`` (before / after
        the payload change).
    plant : PlantRecord
        The true plant: model A or B, rigid-body parameters before and after the payload change, motor table
        (row ``MOT_IMAX``: the drives' current limits, :mod:`manipctl.simulation.plant`, "Drive current
        limit"; model A only), initial state.
    model_b : None or int
        ``None`` for a model-A plant (the loop compiles without model B's code), else ``plant.model``.
    sensors : SensorRecord
        Noise, resolutions, seed, measurement delay (the sensors read the plant state of tick
        ``k ratio - measurement_ticks``, the initial state before t = 0, kept in a ring buffer of
        ``measurement_ticks // ratio + 1`` past states) and the per-joint estimator: with it the law reads
        its (q^, qd^, qdd^) from the measured angle (and, p = 2, the measured armature current) instead of
        the measured qd and qdd.
    limits : LimitRecord
        Saturation limits, V, and the divergence limits (rad, rad/s, A).
    schedule : ScheduleRecord
        Base step h, ticks per control sample, samples, coordinator ratio (0: never) and the desired motion
        (n_samples, 4, N).
    control : ControlRecord
        The law (``kind``, ``args`` passed on as ``control_law(kind, *args, k, ...)``), the computation delay
        and the bumpless start's offset.
    model_law : None or int
        ``None`` unless the law is model-based (PD_GRAVITY, COMPUTED_TORQUE; then its kind): without it the loop
        compiles without the nominal model's terms.
    out : OutputRecord
        ``log`` / ``clog`` filled if ``do_log``; the metric accumulator ``acc`` (:mod:`manipctl.simulation.metrics`),
        updated at every sample: the run's metrics (:func:`simulate` hands it to the result; nothing recomputes
        them from the time series); ``status`` [cause code, tick of detection, joint index, number of valid
        samples] and ``value`` (the offending value).
    """
    n = plant.mass.shape[0]
    m3 = 3 * n
    nc = n * (n + 1) // 2
    ratio = schedule.ratio
    mticks = sensors.measurement_ticks
    vec = np.zeros((_N_VEC3, m3))  # per-run scratch (3N,) rows
    vecn = np.zeros((_N_VECN, n))  # per-run scratch (N,) rows
    nb = mticks // ratio + 1 if mticks > 0 else 1
    # the working rigid-body parameters (switched at the payload change), the delayed measurement's ring
    # buffer (states and their accelerations), the estimators' states (joint-major), per-run scratch
    work = (plant.mass.copy(), plant.first_moment.copy(), plant.inertia_origin.copy(), np.zeros((nb, m3)),
            np.zeros((nb, n)), np.zeros(n * max(sensors.F.shape[2], 1)), vec, vecn, np.zeros((n, n)),
            np.zeros((n, n)), np.zeros((5, n, n)), np.zeros((8, n, n)), np.zeros((2, n, nc)), np.zeros((8, n)))
    # Everything below runs on borrowed views (no reference counting in the per-step path): the
    # owners (arguments and the arrays above) stay alive until _closed_loop_body returns.
    _closed_loop_body(dyn_accel, borrow_tuple(plant), model_b, borrow_tuple(sensors), borrow_tuple(limits),
                      borrow_tuple(schedule), borrow_tuple(control), model_law, borrow_tuple(out),
                      borrow_tuple(work))


_N_VEC3 = 8
_N_VECN = 33  # rows 24-31: the model-based laws' scratch (controllers.model_term_into); 32: the current sensors


@njit(**_JIT)
def _closed_loop_body(dyn_accel, plant, model_b, sensors, limits, schedule, control, model_law, out, work):
    pk = plant.model
    dh = plant.geometry
    grav = plant.gravity
    mass2 = plant.mass2
    fm2 = plant.first_moment2
    Io2 = plant.inertia_origin2
    change_tick = plant.change_tick
    mot = plant.motors
    E = plant.interconnection
    factored = plant.factored
    gl_nodes = plant.gl_nodes
    gl_weights = plant.gl_weights
    P1 = plant.params1
    P2 = plant.params2
    x0a = plant.x0
    noise = sensors.noise
    quant = sensors.resolution
    seed = sensors.seed
    mticks = sensors.measurement_ticks
    est = sensors.estimator
    EF = sensors.F
    EG = sensors.G
    EH = sensors.H
    EZ0 = sensors.z0
    vlim = limits.voltage
    div_err = limits.error
    div_vel = limits.velocity
    div_cur = limits.current
    h = schedule.h
    ratio = schedule.ratio
    n_samples = schedule.n_samples
    cratio = schedule.cratio
    xd = schedule.desired
    kind = control.kind
    ca_args = control.args
    delay = control.delay
    bump = control.bumpless
    U0 = control.offset
    do_log = out.do_log
    log = out.log
    clog = out.clog
    acc = out.acc
    status = out.status
    value = out.value
    wm, wfm, wIo, XB, QB, ZE, vec, vecn, M, L, Psi, ws_nn, ws_nc, ws_v = work
    n = wm.shape[0]
    x = vec[0]
    k1 = vec[1]
    k2 = vec[2]
    k3 = vec[3]
    k4 = vec[4]
    xrk = vec[5]
    xm = vec[6]
    xe = vec[7]
    q = vecn[0]
    qd = vecn[1]
    ia = vecn[2]
    qdd = vecn[3]
    bias = vecn[4]
    qs = vecn[5]
    qds = vecn[6]
    ias = vecn[7]
    qdds = vecn[8]
    coord = vecn[9]
    ucmd = vecn[10]
    flags = vecn[11]
    upend = vecn[12]
    uapp = vecn[13]
    uprev = vecn[14]
    sat = vecn[15]
    eq = vecn[16]
    eqd = vecn[17]
    eqdd = vecn[18]
    cs = vecn[19]  # controller scratch
    cxi = vecn[20]
    qm = vecn[21]  # the delayed sensors' q, qd, qdd
    qdm = vecn[22]
    qddm = vecn[23]
    cw = vecn[24:32]  # the model-based laws' scratch (8, N)
    iam = vecn[32]  # the (delayed) current sensors' i_a
    nb = XB.shape[0]
    me = EF.shape[2]
    for r in range(3 * n):
        x[r] = x0a[r]
    Pc = P1  # the dynamics callback's parameters of the current plant
    # raw pointers for the C callback (fixed for the run; no reference counting per call)
    p_mot = data_ptr(mot)
    p_P = data_ptr(Pc)
    p_x = data_ptr(x)
    p_qdds = data_ptr(qdds)
    for r in range(4):
        status[r] = 0
    value[0] = 0.0
    # holding voltage: di_a/dt = 0 at t = 0
    for i in range(n):
        upend[i] = mot[MOT_RA, i] * x0a[3 * i + 2] + mot[MOT_KB, i] * x0a[3 * i + 1]
        uprev[i] = upend[i]
        uapp[i] = upend[i]
    if model_b is not None:
        for i in range(n):
            q[i] = x0a[3 * i]
            qd[i] = x0a[3 * i + 1]
            ia[i] = x0a[3 * i + 2]
        if not accel_a(dh, wm, wfm, wIo, grav, mot, q, qd, ia, M, bias, L, qdd):
            status[0] = 5
            return
        for i in range(n):
            x[3 * i + 2] = qdd[i]
    if mticks > 0:  # before t = 0 the sensors read the initial state
        if not est:
            if model_b is None:
                if not dyn_accel(p_P, p_mot, p_x, data_ptr(QB[0])):
                    status[0] = 5
                    return
            else:
                for i in range(n):
                    QB[0, i] = x[3 * i + 2]
        for b in range(nb):
            for r in range(3 * n):
                XB[b, r] = x[r]
            for i in range(n):
                QB[b, i] = QB[0, i]
    has_ilim = False  # some drive has a current limit (else the plant's projections are skipped)
    for i in range(n):
        if mot[MOT_IMAX, i] < np.inf:
            has_ilim = True
    n_ticks = ratio * (n_samples - 1)
    kc = 0
    for tick in range(n_ticks + 1):
        if tick == change_tick:
            if model_b is not None:  # keep the current continuous: qdd jumps with the mass
                for i in range(n):
                    q[i] = x[3 * i]
                    qd[i] = x[3 * i + 1]
                    qdd[i] = x[3 * i + 2]
                current_from_accel(dh, wm, wfm, wIo, grav, mot, q, qd, qdd, M, bias, ia)
            for i in range(n):
                wm[i] = mass2[i]
                for a in range(3):
                    wfm[i, a] = fm2[i, a]
                    for b in range(3):
                        wIo[i, a, b] = Io2[i, a, b]
            Pc = P2
            p_P = data_ptr(Pc)
            if model_b is not None:
                if not accel_a(dh, wm, wfm, wIo, grav, mot, q, qd, ia, M, bias, L, qdd):
                    status[0] = 5
                    status[1] = tick
                    return
                for i in range(n):
                    x[3 * i + 2] = qdd[i]
        if mticks > 0 and (tick + mticks) % ratio == 0:  # the state sample (tick + mticks) / ratio will read
            b = ((tick + mticks) // ratio) % nb
            for r in range(3 * n):
                XB[b, r] = x[r]
            if not est:  # the acceleration sensor of this state (model B: its qdd state)
                if model_b is None:
                    if not dyn_accel(p_P, p_mot, p_x, data_ptr(QB[b])):
                        status[0] = 5
                        status[1] = tick
                        return
                else:
                    for i in range(n):
                        QB[b, i] = x[3 * i + 2]
        k1_ready = False
        if tick % ratio == 0:
            k = tick // ratio
            for i in range(n):
                qs[i] = x[3 * i]
                qds[i] = x[3 * i + 1]
            if model_b is None:
                for i in range(n):
                    ias[i] = x[3 * i + 2]
                if not dyn_accel(p_P, p_mot, p_x, p_qdds):
                    status[0] = 5
                    status[1] = tick
                    return
                for i in range(n):
                    k1[3 * i] = qds[i]
                    k1[3 * i + 1] = qdds[i]
                k1_ready = True
            else:
                for i in range(n):
                    qdds[i] = x[3 * i + 2]
                current_from_accel(dh, wm, wfm, wIo, grav, mot, qs, qds, qdds, M, bias, ias)
            # what the sensors read: the state now, or mticks ticks ago
            if mticks > 0:
                b = k % nb
                for i in range(n):
                    qm[i] = XB[b, 3 * i]
                    qdm[i] = XB[b, 3 * i + 1]
                    qddm[i] = QB[b, i]
                    iam[i] = XB[b, 3 * i + 2]  # model A: the current (current sensing runs model A only)
            else:
                for i in range(n):
                    qm[i] = qs[i]
                    qdm[i] = qds[i]
                    qddm[i] = qdds[i]
                    iam[i] = ias[i]
            # true errors and the measurement
            for i in range(n):
                eq[i] = qs[i] - xd[k, 0, i]
                eqd[i] = qds[i] - xd[k, 1, i]
                eqdd[i] = qdds[i] - xd[k, 2, i]
                vq = qm[i]
                if noise[0, i] > 0.0:
                    vq = vq + noise[0, i] * gauss(seed, k, i)
                if quant[i] > 0.0:
                    vq = quantize(vq, quant[i])
                if est:  # the joint's estimator: its angle (and current) and the voltage applied on [t_k-1, t_k)
                    if k == 0:
                        vq, vqd, vqdd = estimator_start(ZE, i * me, 1, me, vq, EZ0, 0, i)
                    else:
                        vi = iam[i]
                        if quant[n + i] > 0.0:
                            vi = quantize(vi, quant[n + i])
                        vq, vqd, vqdd = estimator_update(EF, EG, EH, 0, i, ZE, i * me, 1, vq, uprev[i], vi)
                else:
                    vqd = qdm[i]
                    if noise[1, i] > 0.0:
                        vqd = vqd + noise[1, i] * gauss(seed, k, n + i)
                    vqdd = qddm[i]
                    if noise[2, i] > 0.0:
                        vqdd = vqdd + noise[2, i] * gauss(seed, k, 2 * n + i)
                xm[3 * i] = vq
                xm[3 * i + 1] = vqd
                xm[3 * i + 2] = vqdd
                xe[3 * i] = vq - xd[k, 0, i]
                xe[3 * i + 1] = vqd - xd[k, 1, i]
                xe[3 * i + 2] = vqdd - xd[k, 2, i]
            if cratio > 0 and k % cratio == 0:
                _coordinator(kind, ca_args, kc, xe, xm, uprev, coord, cxi)
                if do_log:
                    for i in range(n):
                        clog[kc, i] = coord[i]
                kc += 1
            _control(kind, ca_args, k, xe, xm, coord, ucmd, flags, cs, cxi)
            if model_law is not None:  # the model-based laws' nominal-model voltage
                _model_term(kind, ca_args, k, xe, xm, ucmd, cw)
            if bump:  # the bumpless start's offset: the voltage that held the arm at t = 0
                for i in range(n):
                    ucmd[i] = ucmd[i] + U0[i]
            bad_u = False
            for i in range(n):
                if delay:
                    v = upend[i]
                    upend[i] = ucmd[i]
                else:
                    v = ucmd[i]
                if v > vlim[i]:
                    uapp[i] = vlim[i]
                    sat[i] = 1.0
                elif v < -vlim[i]:
                    uapp[i] = -vlim[i]
                    sat[i] = 1.0
                else:
                    uapp[i] = v
                    sat[i] = 0.0
                if not np.isfinite(v):
                    bad_u = True
                uprev[i] = uapp[i]
            if do_log:
                for i in range(n):
                    log[k, 0, i] = qs[i]
                    log[k, 1, i] = qds[i]
                    log[k, 2, i] = qdds[i]
                    log[k, 3, i] = ias[i]
                    log[k, 4, i] = xm[3 * i]
                    log[k, 5, i] = xm[3 * i + 1]
                    log[k, 6, i] = xm[3 * i + 2]
                    log[k, 7, i] = uapp[i]
                    log[k, 8, i] = ucmd[i]
                    log[k, 9, i] = flags[i]
                    log[k, 10, i] = sat[i]
            accumulate(acc, k, eq, eqd, eqdd, uapp, flags, sat, ias, mot)
            status[3] = k + 1
            for i in range(n):
                if not abs(eq[i]) <= div_err:
                    record_stop(status, value, 2 if np.isfinite(eq[i]) else 1, tick, i, eq[i])
                    return
                if model_b is not None:
                    if not abs(ias[i]) <= div_cur:
                        record_stop(status, value, 4, tick, i, ias[i])
                        return
            if bad_u:
                for i in range(n):
                    if not np.isfinite(uapp[i]):
                        status[2] = i
                        value[0] = uapp[i]
                status[0] = 6
                status[1] = tick
                return
            if k == n_samples - 1:
                break
        if model_b is None:
            ok = rk4_step_a(dyn_accel, p_P, mot, x, uapp, h, k1_ready, k1, k2, k3, k4, xrk, qdd, has_ilim)
        else:
            ok = rk4_step(pk, dh, wm, wfm, wIo, grav, mot, E, factored, gl_nodes, gl_weights, x, uapp, h,
                          False, k1, k2, k3, k4, xrk, q, qd, ia, qdd, M, bias, L, Psi, ws_nn, ws_nc, ws_v)
        if not ok:
            status[0] = 5
            status[1] = tick + 1
            return
        for i in range(n):
            a = x[3 * i]
            b = x[3 * i + 1]
            c = x[3 * i + 2]
            if not (np.isfinite(a) and np.isfinite(b) and np.isfinite(c)):
                record_stop(status, value, 1, tick + 1, i, np.nan)
                return
            if abs(b) > div_vel:
                record_stop(status, value, 3, tick + 1, i, b)
                return
            if model_b is None:
                if abs(c) > div_cur:
                    record_stop(status, value, 4, tick + 1, i, c)
                    return


keyed_all(globals())


# ------------------------------------------------------------------------------------------------
# preparation (Python): unpack model, design, scenario and trajectory into flat arrays, once
# ------------------------------------------------------------------------------------------------
def as_model(model_or_robot: IntegratedModel | Robot | str) -> IntegratedModel:
    """An :class:`IntegratedModel` from a model, a :class:`Robot` or a catalog name / path."""
    if isinstance(model_or_robot, IntegratedModel):
        return model_or_robot
    from manipctl.description import load_robot  # here: running a model needs no robot-file schema (pydantic)

    return build_model(load_robot(model_or_robot))


@dataclass(frozen=True)
class PreparedRun:
    """The kernel inputs of one run: the records :func:`closed_loop` takes besides its outputs
    (:mod:`manipctl.simulation.records`), and what they were made from."""

    resolved: ResolvedScenario
    plant_model: IntegratedModel  # the true plant (parameter-scaled robot)
    trajectory: Trajectory
    ca: ControllerArrays
    xd: np.ndarray  # (n_s, 4, N)
    x0a: np.ndarray  # (3N,)
    plant: PlantRecord
    sensors: SensorRecord
    limits: LimitRecord
    schedule: ScheduleRecord
    control: ControlRecord
    kernels: DynamicsKernels  # the plant's compiled dynamics (model-A hot path)
    estimator: EstimatorArrays | None = None  # the per-joint estimator (sensing), as plain data
    start_offset: np.ndarray | None = None  # (N,) V: a bumpless start's constant offset u0 (None: start at rest)

    def kernel_args(self) -> tuple:
        """``(dyn_accel, plant, sensors, limits, schedule, control)``: :func:`closed_loop`'s arguments but
        the outputs."""
        return (self.kernels.accel, self.plant, self.sensors, self.limits, self.schedule, self.control)


def _normalised(args) -> tuple:
    """Writable C-contiguous float64 copies of arrays, plain ints / floats / bools of scalars.

    One numba signature for every design: read-only (frozen) and writable arrays are different numba
    types, and each new signature costs a full compilation of the loop.
    """
    out = []
    for a in args:
        if isinstance(a, np.ndarray):
            out.append(np.array(a, dtype=np.float64 if a.dtype.kind == "f" else a.dtype, order="C", copy=True))
        elif isinstance(a, (bool, np.bool_)):
            out.append(bool(a))
        elif isinstance(a, (int, np.integer)):
            out.append(int(a))
        elif isinstance(a, (float, np.floating)):
            out.append(float(a))
        else:
            out.append(a)
    return tuple(out)


def _ca_check(ca: ControllerArrays, n: int, n_s: int, n_c: int) -> None:
    if not isinstance(ca, ControllerArrays):
        raise ConfigError(f"design.controller_arrays: must return ControllerArrays, got {type(ca).__name__}")
    if ca.n != n:
        raise ConfigError(f"design.controller_arrays: controller is for {ca.n} joints, the robot has {n}")
    if ca.r0.shape[0] not in (1,) and ca.r0.shape[0] < n_s:
        raise ConfigError(f"design.controller_arrays: schedules r0/uff have {ca.r0.shape[0]} rows for {n_s} "
                          "control samples")
    if n_c > 0 and ca.r0c.shape[0] not in (1,) and ca.r0c.shape[0] < n_c:
        raise ConfigError(f"design.controller_arrays: schedule r0c has {ca.r0c.shape[0]} rows for {n_c} "
                          "coordinator samples")


def run_inputs(design: DesignLike, trajectory: Trajectory, resolved: ResolvedScenario,
               n: int) -> tuple[np.ndarray, ControllerArrays]:
    """The run-invariant inputs of a run: ``xd`` (n_samples, 4, N) on its control samples and the design's
    controller arrays (checked against N joints and the grid), memoised per (frozen design, trajectory,
    grid) (:mod:`manipctl.simulation.runcache`): fresh copies either way. Single runs and batches share them.

    Raises
    ------
    ConfigError
        If the design's arrays do not fit the robot or the grid.
    """
    from manipctl.simulation import runcache

    rs = resolved
    key = runcache.run_key(design, trajectory, rs.n_samples, rs.ratio, rs.scenario.step, rs.cratio)
    hit = None if key is None else runcache.lookup(design, key)
    if hit is not None:
        return hit
    xd = np.ascontiguousarray(sample_grid(trajectory, rs.ratio * rs.scenario.step, rs.n_samples), dtype=np.float64)
    ca = design.controller_arrays(rs.sample_times, rs.coordinator_times, trajectory)
    _ca_check(ca, n, rs.n_samples, rs.n_coord)
    if key is not None:
        runcache.store(design, key, xd, ca)
    return xd, ca


def prepare_run(model: IntegratedModel, design: DesignLike, scenario: Scenario,
                trajectory: Trajectory | None = None, controller_arrays: ControllerArrays | None = None,
                resolved: ResolvedScenario | None = None, dynamics: str = "auto",
                xd: np.ndarray | None = None) -> PreparedRun:
    """Unpack one run into flat arrays (validating the combination of model, design and scenario).

    ``dynamics`` selects the plant's compiled model-A dynamics (:func:`manipctl.dynamics.codegen.dynamics_kernels`:
    ``'auto'``, ``'expanded'``, ``'unrolled'`` or ``'recursive'``); every choice simulates the same plant
    (to round-off). ``xd`` (n_samples, 4, N), C-contiguous float64, is the desired trajectory on the run's
    control samples if the caller already has it (batches share one; it is not copied). Without ``xd`` and
    ``controller_arrays``, both are memoised per frozen design, trajectory and time grid
    (:mod:`manipctl.simulation.runcache`): a repeated run gets copies of the same arrays.

    Raises
    ------
    ConfigError
        Naming the scenario field or the design's arrays that do not fit, or an unknown ``dynamics``.
    """
    traj = run_trajectory(model.robot, design, trajectory)
    if traj.n != model.n:
        raise ConfigError(f"trajectory has {traj.n} joints, robot {model.robot.name!r} has {model.n}")
    if not isinstance(scenario, Scenario):
        raise ConfigError(f"scenario: must be a Scenario, got {type(scenario).__name__}")
    rs = resolved if resolved is not None else scenario.resolve(
        model.robot, getattr(design, "control_period_s", None), getattr(design, "coordinator_period_s", None))
    n = model.n
    plant_model = model if scenario.parameter_scale is None else build_model(rs.plant_robot, model.gravity_form)
    h = scenario.step
    from manipctl.simulation import runcache

    if xd is None and controller_arrays is None:
        xd, controller_arrays = run_inputs(design, traj, rs, n)
    else:
        if xd is None:
            xd = np.ascontiguousarray(sample_grid(traj, rs.ratio * h, rs.n_samples), dtype=np.float64)
        if controller_arrays is None:
            controller_arrays = design.controller_arrays(rs.sample_times, rs.coordinator_times, traj)
        _ca_check(controller_arrays, n, rs.n_samples, rs.n_coord)
    p1 = runcache.rigid_params(rs.plant_robot, scenario.payload)  # frozen; memoised per (robot, payload)
    p2 = runcache.rigid_params(rs.plant_robot, rs.new_mass) if rs.change_tick >= 0 else p1
    mot = drive_table(plant_model.motors, rs.current_limit, rs.current_reference)
    if rs.initial_state is None:
        q0 = xd[0, 0].copy()
        # the plant's static holding currents K_r^{-1} G(q0) (IntegratedModel.equilibrium_current), from p1
        x0a = plant_model.stack_state(q0, np.zeros(n), recursive_gravity(p1, q0) / plant_model.motors.K_r)
    else:
        x0a = rs.initial_state.copy()
    # a drive cannot hold more than its current limit: the initial current too is within it (a no-op,
    # bit for bit, without a limit or within it)
    x0a = project_current(x0a, rs.current_limit)
    plant, E, vlim, quant = _settings_arrays(rs, n)
    mot_nominal = drive_table(model.motors)
    est = run_estimator(design, rs, scenario, n, mot_nominal)
    u0, ez0 = start_offsets(mot_nominal, x0a[None], est.Zu[None], scenario.start == "bumpless", est.Zi[None],
                            quant[None])
    factored = plant_model.gravity_form == "factored"
    kern = dynamics_kernels(p1, dynamics)
    P1 = kern.pack(p1)
    P2 = kern.pack(p2) if rs.change_tick >= 0 else P1.copy()
    # the geometry as a 3-D array for every arm (a D-H table as (N, 1, 4)): one compiled loop for D-H and URDF
    plant_rec = PlantRecord._make(_normalised((
        plant, geometry_array(p1.dh), np.array(p1.mass), np.array(p1.first_moment), np.array(p1.inertia_origin),
        np.array(p1.gravity), np.array(p2.mass), np.array(p2.first_moment), np.array(p2.inertia_origin),
        int(rs.change_tick), mot, E, bool(factored), _GL_NODES, _GL_WEIGHTS, P1, P2,
        np.ascontiguousarray(x0a, float))))
    sensors = SensorRecord._make(_normalised((np.ascontiguousarray(rs.noise), quant, int(scenario.seed),
                                              int(rs.measurement_ticks), bool(est.active), est.F[None], est.G[None],
                                              est.H[None], ez0)))
    limits = LimitRecord._make(_normalised((vlim, float(scenario.divergence_error), float(rs.divergence_velocity),
                                            float(rs.divergence_current))))
    schedule = ScheduleRecord(float(h), int(rs.ratio), int(rs.n_samples), int(rs.cratio), xd)  # xd: shared, not copied
    control = ControlRecord._make(_normalised((controller_arrays.kind, _normalised(controller_arrays.kernel_args()),
                                               scenario.delay, scenario.start == "bumpless", u0[0])))
    return PreparedRun(resolved=rs, plant_model=plant_model, trajectory=traj, ca=controller_arrays, xd=xd,
                       x0a=x0a, plant=plant_rec, sensors=sensors, limits=limits, schedule=schedule, control=control,
                       kernels=kern, estimator=est,
                       start_offset=u0[0].copy() if scenario.start == "bumpless" else None)


def start_offsets(mot_nominal: np.ndarray, x0S: np.ndarray, ZuS: np.ndarray, bumpless, ZiS: np.ndarray | None = None,
                  quantS: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """A bumpless start's voltage offsets ``u0 = R_a i_a(0) + K_b n qd(0)`` (S, N) from the initial states
    ``x0S`` (S, 3N) and the robot file's motor table (the controller's values), and the estimators' initial
    states ``Zu * u0 + Zi * y2(0)`` (S, N, m): the first term zero where ``bumpless`` (bool or (S,)) is false,
    the second the current sensors' first reading (the initial current on the grid of ``quantS[:, N:]``, the
    loops' formula; ``ZiS`` None or zero: no current sensing). Elementwise: a batch row equals the single run's."""
    b = np.broadcast_to(np.asarray(bumpless, dtype=bool), (x0S.shape[0],))
    u0 = mot_nominal[MOT_RA] * x0S[:, 2::3] + mot_nominal[MOT_KB] * x0S[:, 1::3]
    u0 = np.ascontiguousarray(np.where(b[:, None], u0, 0.0))
    ez0 = np.where(b[:, None, None], ZuS * u0[:, :, None], 0.0)
    if ZiS is not None and np.any(ZiS):
        n = x0S.shape[1] // 3
        i0 = x0S[:, 2::3].copy()
        res = quantS[:, n:]
        on = res > 0.0
        i0[on] = res[on] * np.floor(i0[on] / res[on] + 0.5)
        ez0 = ez0 + ZiS * i0[:, :, None]
    return u0, np.ascontiguousarray(ez0)


def run_estimator(design: DesignLike, rs, scenario: Scenario, n: int, motors: np.ndarray) -> EstimatorArrays:
    """The estimator arrays of a scenario with its resolved settings ``rs`` (:class:`ResolvedScenario` or
    :class:`~manipctl.simulation.scenario.ResolvedSettings`): :func:`manipctl.simulation.sensing.estimator_arrays`
    at the run's control period (``none``: empty arrays). ``motors``: the controller's motor table (the robot
    file's, :func:`~manipctl.simulation.plant.drive_table` of the model's motors), read with current sensing."""
    current = None
    if rs.current_resolution is not None:
        from manipctl.simulation.sensing import DEFAULT_CURRENT_BIAS_STD

        bias = DEFAULT_CURRENT_BIAS_STD if scenario.observer_current_bias is None else scenario.observer_current_bias
        current = (rs.current_resolution, motors, bias)
    return estimator_arrays(rs.observer, n, rs.ratio * scenario.step, design, rs.measurement_variance,
                            scenario.observer_cutoff, scenario.observer_jerk, current)


def _settings_arrays(rs, n: int) -> tuple[int, np.ndarray, np.ndarray, np.ndarray]:
    """The kernel's forms of a resolved scenario's (or :class:`ResolvedSettings`') plant and sensor options:
    ``(plant, E (N, N), vlim (N,), quant (2N,))`` (model A: E = 1; no saturation: inf; ``quant``: the
    angle's resolution, then the current sensor's, 0: none)."""
    plant = PLANT_A if rs.perturbation is None else PLANT_B
    E = np.ones((n, n)) if rs.perturbation is None else np.ascontiguousarray(rs.perturbation)
    vlim = np.full(n, np.inf) if rs.voltage_limit is None else np.ascontiguousarray(rs.voltage_limit, float)
    quant = np.zeros(2 * n)
    if rs.quantization is not None:
        quant[:n] = rs.quantization
    if rs.current_resolution is not None:
        quant[n:] = rs.current_resolution
    return plant, E, vlim, quant


def _divergence_text(status: np.ndarray, value: float, h: float, joints: tuple[str, ...], rs) -> tuple[str, float]:
    code, tick, joint = int(status[0]), int(status[1]), int(status[2])
    t = tick * h
    name = joints[joint] if 0 <= joint < len(joints) else "?"
    sc = rs.scenario
    if code == 2:
        cause = f"|e_q[{name}]| = {abs(value):.6g} rad > divergence_error {sc.divergence_error:g} rad"
    elif code == 3:
        cause = f"|qd[{name}]| = {abs(value):.6g} rad/s > {rs.divergence_velocity:g} rad/s (sanity limit)"
    elif code == 4:
        cause = f"|i_a[{name}]| = {abs(value):.6g} A > {rs.divergence_current:g} A (sanity limit)"
    elif code == 1:
        cause = f"non-finite state (joint {name})"
    elif code == 6:
        cause = f"non-finite control voltage (joint {name})"
    else:
        cause = CAUSES.get(code, f"cause {code}")
    return f"diverged at t = {t:.6g} s: {cause}", t


def simulate(model_or_robot: IntegratedModel | Robot | str, design: DesignLike, scenario: Scenario,
             trajectory: Trajectory | None = None, *, dynamics: str = "auto") -> SimResult:
    """Simulate one closed-loop run (sampled-data loop, compiled; see the module docstring).

    Parameters
    ----------
    model_or_robot : IntegratedModel, Robot or str
        The robot (file / catalog name) or its model; the plant is this robot's model A with the
        scenario's true payload (and parameter scalings, perturbation, payload change).
    design : DesignLike
        The controller; it never sees the true payload.
    scenario : Scenario
    trajectory : Trajectory, optional
        Desired motion; default: the one the design was made for (its ``trajectory``), else the robot's
        default move (:func:`manipctl.trajectory.run_trajectory`; the thesis move on three joints).
    dynamics : {'auto', 'expanded', 'unrolled', 'recursive'}
        Compiled plant dynamics of the model-A hot path (:func:`manipctl.dynamics.codegen.dynamics_kernels`;
        ``'auto'``: closed forms generated for the robot's geometry, cached on disk). The choice changes
        the speed, not the plant (the kernels agree to round-off).

    Returns
    -------
    SimResult
        status "ok" or "diverged" (with the time, cause, and the samples logged up to then).

    Raises
    ------
    ConfigError
        If the scenario does not fit the robot or design (field named in the message).
    SimulationError
        If the compiled loop itself fails.
    """
    model = as_model(model_or_robot)
    prep = prepare_run(model, design, scenario, trajectory, dynamics=dynamics)
    rs = prep.resolved
    n = model.n
    log = np.zeros((rs.n_samples, len(LOG_VARS), n))
    clog = np.zeros((max(rs.n_coord, 1), n))
    acc = new_accumulator(n)
    status = np.zeros(4, dtype=np.int64)
    value = np.zeros(1)
    t0 = time.perf_counter()
    try:
        closed_loop(*prep.kernel_args(), OutputRecord(True, log, clog, acc, status, value))
    except Exception as exc:  # pragma: no cover - numba internal failure
        raise SimulationError(f"simulation loop failed: {exc}") from exc
    wall = time.perf_counter() - t0
    n_valid = int(status[3])
    if status[0] == 0:
        stat, message, t_div = "ok", "", None
    else:
        stat = "diverged"
        message, t_div = _divergence_text(status, float(value[0]), scenario.step, model.robot.joint_names, rs)
    n_cvalid = 0 if rs.cratio == 0 else min(rs.n_coord, (n_valid - 1) // rs.cratio + 1) if n_valid else 0
    return build_result(
        status=stat, message=message, diverged_at=t_div, cause_code=int(status[0]),
        times=rs.sample_times[:n_valid], joints=model.robot.joint_names,
        log={name: log[:n_valid, j] for j, name in enumerate(LOG_VARS)}, xd=prep.xd[:n_valid],
        coord_times=rs.coordinator_times[:n_cvalid], coord=clog[:n_cvalid],
        scenario=scenario.to_dict(), design=_design_dict(design), robot=_robot_dict(model.robot),
        seed=scenario.seed, wall_time_s=wall,
        attrs=_run_attrs(rs, prep, design), owned=True,  # log and xd are this run's own: no copies here
        accumulator=acc)  # the loop's metric accumulator: the result's metrics (results.metrics.compute_metrics)


def _design_dict(design) -> dict:
    try:
        d = design.to_dict()
    except Exception as exc:  # noqa: BLE001 - a design's description must not break a run; say so
        d = {"error": f"to_dict failed: {exc}"}
    d = dict(d)
    d.setdefault("name", getattr(design, "name", ""))
    d.setdefault("controller", getattr(design, "controller", ""))
    return d


def _robot_dict(robot: Robot) -> dict:
    from manipctl.description import robot_to_dict

    return {"name": robot.name, "origin": robot.origin, "description": robot_to_dict(robot)}


def _run_attrs(rs: ResolvedScenario, prep: PreparedRun, design) -> dict[str, Any]:
    from manipctl.simulation.metrics import drive_currents_attr
    from manipctl.simulation.plant import MOT_IMAX, MOT_IREF, MOT_KA

    mot = prep.plant.motors
    sensing = {}
    sc = rs.scenario
    if sc.sensing != "ideal" or rs.observer != "none" or rs.measurement_ticks > 0:
        sensing = {"sensing": {
            "sensing": sc.sensing, "encoder_counts": sc.encoder_counts if sc.sensing == "encoder" else None,
            "encoder_side": sc.encoder_side if sc.sensing == "encoder" else None,
            "encoder_resolution": None if rs.encoder_resolution is None else rs.encoder_resolution.tolist(),
            "measurement_delay": rs.measurement_ticks * sc.step, "measurement_delay_ticks": rs.measurement_ticks,
            "current_sensing": rs.current_resolution is not None,
            "current_resolution": None if rs.current_resolution is None else rs.current_resolution.tolist(),
            "estimator": None if prep.estimator is None else prep.estimator.to_dict()}}
    start = {} if prep.start_offset is None else {"start_offset": [float(v) for v in prep.start_offset]}
    return {
        **sensing,
        **start,
        "drive_currents": drive_currents_attr(mot[MOT_IMAX], mot[MOT_IREF], mot[MOT_KA]),
        "control_period": rs.ratio * rs.scenario.step,
        "step": rs.scenario.step,
        "ticks_per_sample": rs.ratio,
        "coordinator_period": (rs.cratio * rs.ratio * rs.scenario.step) if rs.cratio else 0.0,
        "plant": "model A" if rs.perturbation is None else "model B (factorised, perturbed)",
        "dynamics_kernels": ("recursive" if rs.perturbation is not None or prep.kernels is None
                             else prep.kernels.method),
        "payload": rs.scenario.payload,
        "delay": int(rs.scenario.delay),
        "trajectory": prep.trajectory.describe(),
        "timing": ("controller sampled at t_k reads the state at t_k; output held on [t_k, t_k+1)"
                   + ("; one-sample delay: applied on [t_k+1, t_k+2), holding voltage R_a i_a(0) on [t_0, t_1)"
                      if rs.scenario.delay else "")),
    }
