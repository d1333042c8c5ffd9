"""Preparation of a batch (:func:`manipctl.simulation.simulate_batch`): the stacked kernel inputs of S
scenarios of one design, built in array form, and the batch's result rows.

What a single run's :func:`~manipctl.simulation.engine.prepare_run` builds for one scenario --
:meth:`Scenario.resolve <manipctl.simulation.scenario.Scenario.resolve>`, the parameter-scaled plant,
its rigid-body parameters, motor table, holding currents and packed dynamics parameters -- is built
here for all scenarios at once from the same functions applied to stacked arrays:

* the scenario's settings (periods, sensor vectors, divergence limits:
  :meth:`~manipctl.simulation.scenario.Scenario.resolve_settings`) once per distinct
  :meth:`~manipctl.simulation.scenario.Scenario.settings_key` (scenarios usually differ in payload,
  parameter scale and seed only);
* the scaled plant arrays (S, N) (:func:`~manipctl.simulation.scenario.scale_plant_arrays` of the stacked
  scale factors), the rigid-body arrays with the payload
  (:func:`~manipctl.dynamics.params.rigid_body_arrays`), the motor tables
  (:func:`~manipctl.simulation.plant.drive_table` of a stacked
  :class:`~manipctl.dynamics.integrated.MotorArrays`), the default current limits
  (:func:`~manipctl.simulation.scenario.default_divergence_current`);
* per scenario only what reduces: G(q0) through the compiled RNEA (:func:`manipctl.dynamics.recursive.gravity`)
  and the generated kernels' parameter vector ``P = p_matrix @ pi`` (one matrix-vector product per row,
  as :meth:`~manipctl.dynamics.codegen.DynamicsKernels.pack`).

Bits: every stacked operation is elementwise (or a max), so each row of every array equals, bit for bit,
the array ``prepare_run`` builds for that scenario alone (tests/simulation/test_batchprep.py). Errors
are today's: a scenario the array path cannot check (a per-joint vector of the wrong length, ...) is
resolved on its own, in order, so the first bad scenario raises the ConfigError of
:meth:`Scenario.resolve`. Models with the factored gravity form (whose scaled plants
:func:`~manipctl.dynamics.integrated.build_model` validates one by one) are prepared scenario by
scenario through ``prepare_run``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from types import SimpleNamespace
from typing import Any

import numpy as np

from manipctl.dynamics.codegen import DynamicsKernels, inertial_vector
from manipctl.dynamics.integrated import IntegratedModel, MotorArrays
from manipctl.dynamics.params import RigidBodyParams, rigid_body_arrays
from manipctl.dynamics.recursive import gravity as recursive_gravity
from manipctl.errors import ConfigError
from manipctl.simulation.controllers import ControllerArrays
from manipctl.simulation.engine import (DesignLike, _divergence_text, _settings_arrays, prepare_run, run_estimator,
                                       run_inputs, start_offsets)
from manipctl.simulation.gcpause import paused
from manipctl.simulation.metrics import finalize, metrics_to_dicts
from manipctl.simulation.plant import drive_table, project_current
from manipctl.simulation.records import (ControlRecord, LimitRecord, PlantRecord, ScheduleRecord, SensorRecord,
                                         scenario_row, stack_rows)
from manipctl.simulation.scenario import (
    ResolvedSettings,
    Scenario,
    default_divergence_current,
    plant_base_arrays,
    scale_plant_arrays,
    stack_parameter_scales,
)
from manipctl.trajectory import Trajectory

__all__ = ["BatchArrays", "batch_rows", "prepare_batch"]


@dataclass(frozen=True, eq=False)
class BatchArrays:
    """The kernel inputs of a batch of S scenarios (N joints): the single run's records
    (:mod:`manipctl.simulation.records`) with the fields that differ between scenarios
    (:data:`~manipctl.simulation.records.PER_SCENARIO`) stacked along axis 0 (C-contiguous).

    Row s of every stacked field is, bit for bit, the field :func:`~manipctl.simulation.engine.prepare_run`
    builds for scenario s alone (:meth:`row`); the other fields (the geometry, gravity, model B's gravity
    form, the measurement delay, the time grid, the desired motion and the controller) are the batch's.
    The estimator arrays (S, N, m, m), (S, N, m, p), (S, N, m) are zero-padded to the batch's largest m and
    p (a zero gain column reads nothing).

    Attributes
    ----------
    scenarios : tuple of Scenario
    plant, sensors, limits, schedule, control
        :class:`~manipctl.simulation.records.PlantRecord`, ... of the batch.
    kernels : DynamicsKernels or None
        The plants' compiled dynamics (None if the scenarios' differ); ``dyn_accel`` its ``accel`` (of the
        first scenario's).
    ca : ControllerArrays
        The design's controller arrays (shared; ``control.args`` is their kernel tuple).
    """

    scenarios: tuple
    plant: PlantRecord
    sensors: SensorRecord
    limits: LimitRecord
    schedule: ScheduleRecord
    control: ControlRecord
    kernels: DynamicsKernels | None
    dyn_accel: Any
    ca: ControllerArrays

    def row(self, s: int) -> tuple:
        """Scenario ``s``'s single-run records ``(plant, sensors, limits, schedule, control)`` (views)."""
        return tuple(scenario_row(r, s) for r in (self.plant, self.sensors, self.limits, self.schedule, self.control))


def _stack_estimators(ests: Sequence, idx: np.ndarray, n: int) -> tuple[np.ndarray, ...]:
    """(estS, EFS, EGS, EHS, ZuS, ZiS) of the estimators ``ests`` gathered by ``idx``, zero-padded to the largest m
    and the largest number of measurements p (a zero gain column reads nothing)."""
    m = max(e.m for e in ests)
    p = max(e.p for e in ests)
    F = np.zeros((len(ests), n, m, m))
    G = np.zeros((len(ests), n, m, p))
    H = np.zeros((len(ests), n, m))
    Zu = np.zeros((len(ests), n, m))
    Zi = np.zeros((len(ests), n, m))
    for u, e in enumerate(ests):
        F[u, :, :e.m, :e.m] = e.F
        G[u, :, :e.m, :e.p] = e.G
        H[u, :, :e.m] = e.H
        Zu[u, :, :e.m] = e.Zu
        Zi[u, :, :e.m] = e.Zi
    act = np.array([e.active for e in ests], dtype=np.bool_)
    return (act[idx], np.ascontiguousarray(F[idx]), np.ascontiguousarray(G[idx]), np.ascontiguousarray(H[idx]),
            np.ascontiguousarray(Zu[idx]), np.ascontiguousarray(Zi[idx]))


def prepare_batch(model: IntegratedModel, design: DesignLike, scenarios: Sequence[Scenario],
                  trajectory: Trajectory, dynamics: str = "auto") -> BatchArrays:
    """The stacked kernel inputs of a batch (see the module docstring).

    Parameters
    ----------
    model : IntegratedModel
    design : DesignLike
    scenarios : sequence of Scenario
        At least one.
    trajectory : Trajectory
    dynamics : {'auto', 'expanded', 'unrolled', 'recursive'}
        As :func:`~manipctl.simulation.engine.prepare_run`.

    Raises
    ------
    ConfigError
        As :meth:`Scenario.resolve` and ``prepare_run`` for the first scenario that does not fit, or if
        the scenarios do not share step, control period, coordinator period and duration
        (``scenarios[j].<field>: a batch shares one time grid``).
    """
    scs = tuple(scenarios)
    if len(scs) == 0:
        raise ConfigError("scenarios: the batch is empty")
    robot = model.robot
    n = model.n
    S = len(scs)
    dcp, dco = getattr(design, "control_period_s", None), getattr(design, "coordinator_period_s", None)
    if model.gravity_form != "additive":
        return _prepare_per_scenario(model, design, scs, trajectory, dynamics)
    # -- settings (once per distinct key) and the stacked parameter scales; any problem: resolve one by one
    try:
        memo: dict = {}
        settings: list[ResolvedSettings] = []
        for sc in scs:
            key = sc.settings_key()
            st = None if key is None else memo.get(key)
            if st is None:
                st = sc.resolve_settings(robot, dcp, dco)
                if key is not None:
                    memo[key] = st
            settings.append(st)
        factors, bad = stack_parameter_scales([sc.parameter_scale for sc in scs], n)
    except ConfigError:
        bad = [-1]
    if bad:  # today's checks, scenario by scenario: the first bad scenario raises its own message
        for sc in scs:
            sc.resolve(robot, dcp, dco)
        return _prepare_per_scenario(model, design, scs, trajectory, dynamics)  # pragma: no cover - defensive
    _check_one_grid(scs, settings)
    # -- shared: the first scenario through prepare_run (trajectory, controller arrays, kernels: its checks)
    r0 = scs[0].resolve(robot, dcp, dco)
    xd, ca = run_inputs(design, trajectory, r0, n)
    prep0 = prepare_run(model, design, scs[0], trajectory, controller_arrays=ca, resolved=r0, dynamics=dynamics,
                        xd=xd)
    kern = prep0.kernels
    shared = prep0.plant  # the geometry, gravity and model B's gravity form
    dh, grav = shared.geometry, shared.gravity
    # -- distinct settings: their arrays once, then gathered by scenario
    uniq: dict[int, int] = {}
    ulist: list[ResolvedSettings] = []
    groups: list[list[int]] = []
    idx = np.empty(S, dtype=np.int64)
    for j, st in enumerate(settings):
        u = uniq.get(id(st))
        if u is None:
            u = uniq[id(st)] = len(ulist)
            ulist.append(st)
            groups.append([])
        groups[u].append(j)
        idx[j] = u
    per = [_settings_arrays(st, n) for st in ulist]
    mot_nominal = drive_table(model.motors)  # the controller's motors (the robot file's)
    estS, EFS, EGS, EHS, ZuS, ZiS = _stack_estimators(
        [run_estimator(design, st, scs[rows[0]], n, mot_nominal) for st, rows in zip(ulist, groups)], idx, n)
    plantS = np.array([p[0] for p in per], dtype=np.int64)[idx]
    ES = np.ascontiguousarray(np.stack([p[1] for p in per]).astype(np.float64)[idx])
    vlimS = np.ascontiguousarray(np.stack([p[2] for p in per]).astype(np.float64)[idx])
    quantS = np.ascontiguousarray(np.stack([p[3] for p in per]).astype(np.float64)[idx])
    noiseS = np.ascontiguousarray(np.stack([st.noise for st in ulist]).astype(np.float64)[idx])
    ctickS = np.array([st.change_tick for st in ulist], dtype=np.int64)[idx]
    dvelS = np.array([st.divergence_velocity for st in ulist], dtype=float)[idx]
    # -- the plants: scaled arrays (S, N), rigid bodies with the payload, motor tables
    v = scale_plant_arrays(plant_base_arrays(robot), factors)
    com = np.array([j.link.com for j in robot.joints], dtype=float)
    payload = np.array([sc.payload for sc in scs], dtype=float)
    massS, fmS, IoS = rigid_body_arrays(v["link_mass"], com, v["link_inertia"], payload, robot.payload.com)
    mass2S, fm2S, Io2S = massS.copy(), fmS.copy(), IoS.copy()
    chg = np.flatnonzero(ctickS >= 0)
    if chg.size:
        new_mass = np.array([scs[j].payload if settings[j].new_mass is None else settings[j].new_mass for j in chg],
                            dtype=float)
        mass2S[chg], fm2S[chg], Io2S[chg] = rigid_body_arrays(v["link_mass"][chg], com, v["link_inertia"][chg],
                                                              new_mass, robot.payload.com)
    m = model.motors
    motors = MotorArrays(rotor_inertia=v["rotor_inertia"], viscous_friction=v["viscous_friction"],
                         torque_constant=v["torque_constant"], back_emf_constant=v["back_emf_constant"],
                         resistance=v["resistance"], inductance=v["inductance"], gear_ratio=m.gear_ratio,
                         voltage_limit=m.voltage_limit)
    ilimS = np.stack([st.current_limit for st in ulist]).astype(np.float64)[idx]
    irefS = np.stack([st.current_reference for st in ulist]).astype(np.float64)[idx]
    motS = np.ascontiguousarray(np.moveaxis(drive_table(motors, ilimS, irefS), 0, 1))
    dcurS = np.empty(S)
    for st, rows in zip(ulist, groups):
        if st.divergence_current is None:
            dcurS[rows] = default_divergence_current(st.supply_limit, v["resistance"][rows])
        else:
            dcurS[rows] = float(st.divergence_current)
    # -- initial states: the plants' static holding currents K_r^{-1} G(q0) unless the scenario gives one
    x0S = np.empty((S, 3 * n))
    given = [j for j, st in enumerate(settings) if st.initial_state is not None]
    for j in given:
        x0S[j] = settings[j].initial_state
    hold = np.setdiff1d(np.arange(S), given) if given else np.arange(S)
    if hold.size:
        q0 = xd[0, 0].copy()
        ro = _read_only(dh, massS, fmS, IoS, grav)  # the numba types of the frozen RigidBodyParams
        G = np.empty((hold.size, n))
        for r, j in enumerate(hold.tolist()):
            G[r] = recursive_gravity(_rigid_view(ro[0], ro[1][j], ro[2][j], ro[3][j], ro[4]), q0)
        x3 = x0S.reshape(S, n, 3)
        x3[hold, :, 0] = q0
        x3[hold, :, 1] = 0.0
        x3[hold, :, 2] = G / motors.K_r[hold]
    x0S = project_current(x0S, ilimS)  # within the drives' current limits, as prepare_run
    bumpS = np.array([sc.start == "bumpless" for sc in scs], dtype=np.bool_)
    U0S, EZ0S = start_offsets(mot_nominal, x0S, ZuS, bumpS, ZiS, quantS)
    # -- the dynamics kernels' parameter vectors
    P1S = _pack_rows(kern, dh, grav, massS, fmS, IoS)
    P2S = P1S.copy()
    if chg.size:
        P2S[chg] = _pack_rows(kern, dh, grav, mass2S[chg], fm2S[chg], Io2S[chg])
    return BatchArrays(
        scenarios=scs,
        plant=PlantRecord(plantS, dh, massS, fmS, IoS, grav, mass2S, fm2S, Io2S, ctickS, motS, ES, shared.factored,
                          shared.gl_nodes, shared.gl_weights, P1S, P2S, x0S),
        sensors=SensorRecord(noiseS, quantS, np.array([sc.seed for sc in scs], dtype=np.int64),
                             int(r0.measurement_ticks), estS, EFS, EGS, EHS, EZ0S),
        limits=LimitRecord(vlimS, np.array([sc.divergence_error for sc in scs], dtype=float), dvelS, dcurS),
        schedule=prep0.schedule,
        control=prep0.control._replace(delay=np.array([sc.delay for sc in scs], dtype=np.bool_), bumpless=bumpS,
                                       offset=U0S),
        kernels=kern, dyn_accel=kern.accel, ca=ca)


def _check_one_grid(scs: Sequence[Scenario], grids: Sequence) -> None:
    """ConfigError unless every scenario has the first one's step, control period, duration and coordinator
    period (``grids[j]``: its resolved scenario or settings)."""
    g0, step0 = grids[0], scs[0].step
    for j in range(1, len(scs)):
        g = grids[j]
        if g is g0:  # the same settings: the same step (part of their key) and grid
            continue
        for fld, a, b in (("step", scs[j].step, step0), ("control_period", g.ratio, g0.ratio),
                          ("duration", g.n_samples, g0.n_samples), ("coordinator_period", g.cratio, g0.cratio),
                          ("measurement_delay", g.measurement_ticks, g0.measurement_ticks)):
            if a != b:
                raise ConfigError(f"scenarios[{j}].{fld}: a batch shares one time grid; differs from scenarios[0]")


def _read_only(*arrays: np.ndarray) -> list[np.ndarray]:
    out = []
    for a in arrays:
        a = a.view()
        a.setflags(write=False)
        out.append(a)
    return out


def _rigid_view(dh, mass, fm, Io, grav) -> RigidBodyParams:
    """A :class:`RigidBodyParams` around existing (validated, read-only) arrays, without copies."""
    p = object.__new__(RigidBodyParams)
    for name, a in (("dh", dh), ("mass", mass), ("first_moment", fm), ("inertia_origin", Io), ("gravity", grav)):
        object.__setattr__(p, name, a)
    return p


def _pack_rows(kern: DynamicsKernels, dh, grav, massS, fmS, IoS) -> np.ndarray:
    """:meth:`DynamicsKernels.pack` of every row: (S, n_params).

    The generated kernels' ``P = p_matrix @ pi`` stays one matrix-vector product per row (a stacked
    matrix product rounds differently); pi is :func:`~manipctl.dynamics.codegen.inertial_vector` of all
    links of all rows at once (elementwise). The recursive kernels pack each row themselves.
    """
    S, n = massS.shape
    if kern.method == "recursive":
        ro = _read_only(dh, massS, fmS, IoS, grav)
        return np.ascontiguousarray(np.stack([kern.pack(_rigid_view(ro[0], ro[1][s], ro[2][s], ro[3][s], ro[4]))
                                              for s in range(S)]))
    # inertial_vector reads n, mass, first_moment and inertia_origin only: all S x N links as one arm
    links = SimpleNamespace(n=S * n, mass=massS.reshape(S * n), first_moment=fmS.reshape(S * n, 3),
                            inertia_origin=IoS.reshape(S * n, 3, 3))
    PI = inertial_vector(links).reshape(S, -1)
    if kern.p_matrix is None:
        return np.ascontiguousarray(PI, dtype=np.float64)
    pm = kern.p_matrix
    out = np.empty((S, pm.shape[0]))
    for s in range(S):
        out[s] = pm @ PI[s]
    return out


def _prepare_per_scenario(model: IntegratedModel, design: DesignLike, scs: tuple, trajectory: Trajectory,
                          dynamics: str) -> BatchArrays:
    """:class:`BatchArrays` stacked from one :func:`prepare_run` per scenario (the factored gravity form)."""
    robot = model.robot
    dcp, dco = getattr(design, "control_period_s", None), getattr(design, "coordinator_period_s", None)
    resolved = [sc.resolve(robot, dcp, dco) for sc in scs]
    _check_one_grid(scs, resolved)
    r0 = resolved[0]
    xd, ca = run_inputs(design, trajectory, r0, model.n)
    rows, kerns, accel = [], {}, None
    for sc, rs in zip(scs, resolved):  # keep only the small per-scenario arrays (xd and ca are shared)
        prep = prepare_run(model, design, sc, trajectory, controller_arrays=ca, resolved=rs, dynamics=dynamics,
                           xd=xd)
        rows.append((prep.plant, prep.sensors, prep.limits, prep.schedule, prep.control))
        kerns[id(prep.kernels)] = prep.kernels
        accel = prep.kernels.accel if accel is None else accel  # the first scenario's
        del prep
    plant, sensors, limits, schedule, control = (stack_rows([r[i] for r in rows]) for i in range(5))
    kern = next(iter(kerns.values())) if len(kerns) == 1 else None
    return BatchArrays(scenarios=scs, plant=plant, sensors=sensors, limits=limits, schedule=schedule,
                       control=control, kernels=kern, dyn_accel=accel, ca=ca)


def batch_rows(b: BatchArrays, joints: Sequence[str], accS: np.ndarray, statusS: np.ndarray,
               valueS: np.ndarray) -> list[dict]:
    """The result rows of a batch from its kernel outputs (see :func:`manipctl.simulation.simulate_batch`).

    Parameters
    ----------
    b : BatchArrays
    joints : sequence of str
        Joint names.
    accS : (S, N_ACC, N)
        Metric accumulators. ``statusS`` (S, 4) int64 and ``valueS`` (S, 1) as filled by the kernels.

    Returns
    -------
    list of dict
        One per scenario: ``index``, ``name``, ``payload``, ``seed``, ``message``, ``diverged_at`` and the
        dict of :func:`manipctl.simulation.metrics.metrics_to_dict` (the metrics of
        :func:`~manipctl.simulation.metrics.finalize`, None where not finite).
    """
    joints = tuple(joints)
    codes = statusS[:, 0].tolist()
    statuses = ["ok" if c == 0 else "diverged" for c in codes]
    tc = b.schedule.ratio * b.schedule.h
    values = finalize(accS, tc)
    with paused():  # some thousand lists and dicts per hundred scenarios: no heap walks in between
        metrics = metrics_to_dicts(values, list(joints), statuses, statusS[:, 3].tolist())
        rows = []
        for s, (sc, md) in enumerate(zip(b.scenarios, metrics)):
            message, t_div = "", None
            if codes[s] != 0:
                limits = SimpleNamespace(scenario=sc, divergence_velocity=float(b.limits.velocity[s]),
                                         divergence_current=float(b.limits.current[s]))
                message, t_div = _divergence_text(statusS[s], float(valueS[s, 0]), b.schedule.h, joints, limits)
            row = {"index": s, "name": sc.name, "payload": sc.payload, "seed": sc.seed, "message": message,
                   "diverged_at": t_div}
            row.update(md)
            rows.append(row)
    return rows
