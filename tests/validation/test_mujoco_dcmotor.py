"""manipctl's integrated model A against MuJoCo's ``dcmotor`` actuator, for puma3 (D-H) and ur5 (URDF).

The same arm is built in MuJoCo by :mod:`manipctl.validation.mujoco_model` (links, joint placements,
gravity, and per joint one ``dcmotor`` with manipctl's resistance, inductance, motor constant, gear,
rotor inertia and viscous friction) and driven by the same open-loop voltages as manipctl's model A
(``IntegratedModel.rhs_a``, integrated by scipy's DOP853 at rtol = atol = 1e-10: 1e-13 rad and 2e-9 A from
the rtol 1e-12 solution). The parameter mapping is exact (see the module docstring there); what is left is
MuJoCo's discretisation, and that is first order in the timestep h even with RK4, by construction of
``dcmotor`` (MuJoCo sources: src/user/user_objects.cc forces ``actearly`` on, so every evaluation's torque
uses the current predicted one step ahead; src/engine/engine_support.c ``mj_nextActivation`` advances the
current with ``t_e (1 - exp(-h/t_e))`` times RK4's averaged slope instead of ``h`` times it). So:

* the instantaneous right-hand sides agree to round-off, once MuJoCo's one-step current prediction is
  applied to manipctl's current (``test_right_hand_sides_agree``; with K_a != K_b through the exact
  voltage and current scaling, ``test_unequal_motor_constants_map_exactly``);
* at rest, with the holding voltage ``R_a i_eq``, MuJoCo's current stays at manipctl's equilibrium current
  ``K_r^{-1} G(q)`` and the arm does not move (``test_equilibrium_current``);
* along open-loop runs (``test_open_loop_runs_agree``) MuJoCo RK4 at h = 1e-4 s and h = 5e-5 s: the
  difference from manipctl halves with h (observed order 1 +- 0.2, the order the source predicts), it is
  within the size of the two first-order mechanisms (angles: one step of the fastest joint motion,
  ``h max|qd|``; currents: the current-update defect ``h / (2 t_e)`` of each joint's current swing), and
  the Richardson extrapolation ``2 x(h/2) - x(h)`` is at least 5 times closer than x(h/2) is. A model
  difference does not vanish with h: a 1 % rotor inertia, 1 % inductance, 5 % friction or 0.1 %
  resistance change each fails the order or extrapolation check (checked by hand, docs/validation.md).

The measured agreement is printed (``pytest -s``) and recorded in docs/validation.md. ur5 needs
example-robot-data (test extra) and mujoco >= 3.7 (test extra): without them these tests fail, not skip.
"""

from __future__ import annotations

import math
from dataclasses import replace

import mujoco  # a test dependency (pyproject.toml test extra): missing, the module fails to import
import numpy as np
import pytest
from scipy.integrate import solve_ivp

from manipctl.description import load_robot
from manipctl.dynamics.integrated import build_model
from manipctl.validation.mujoco_model import mujoco_arm

#: Seconds of each open-loop run.
DURATION = 0.5
#: The two MuJoCo RK4 timesteps, s (h and h/2).
TIMESTEPS = (1e-4, 5e-5)
#: Comparison instants: every 10 ms.
SAMPLE = 0.01
#: Relative tolerance of the instantaneous right-hand-side comparison (round-off: 1e-16..1e-14).
RHS_TOL = 1e-12

#: Starting poses (rad), away from singular and gravity-free configurations.
POSES = {
    "puma3": np.array([0.3, 0.6, -1.2]),
    "ur5": np.array([0.2, -1.2, 1.3, -1.0, 0.8, 0.4]),
}

#: (robot, profile seed, payload as a fraction of the robot's largest payload)
CASES = [("puma3", 1, 0.0), ("puma3", 2, 0.5), ("ur5", 1, 0.0), ("ur5", 2, 0.5)]


@pytest.fixture(scope="module")
def arms():
    """name -> (robot, IntegratedModel); loading a robot that cannot be loaded fails the tests."""
    out = {}
    for name in POSES:
        robot = load_robot(name)
        out[name] = (robot, build_model(robot))
    return out


def voltage_profile(model, q0, payload, seed):
    """Holding current at q0 and a seeded voltage u(t) = R_a i_eq + step + sinusoid, per joint (V).

    The step (-3..3 V, at t = 0) and the sinusoid (4..10 V, 1..4 Hz, random phase) keep every joint moving
    by 0.05-0.5 rad over the run, well inside the drives' 40-48 V supplies.
    """
    rng = np.random.default_rng(seed)
    n = len(q0)
    i0 = model.equilibrium_current(q0, payload)
    hold = model.motors.resistance * i0
    step = rng.uniform(-3.0, 3.0, n)
    amp = rng.uniform(4.0, 10.0, n)
    freq = rng.uniform(1.0, 4.0, n)
    phase = rng.uniform(0.0, 2.0 * np.pi, n)
    return i0, lambda t: hold + step + amp * np.sin(2.0 * np.pi * freq * t + phase)


def manipctl_run(model, q0, i0, voltage, payload, times):
    """Model A from rest at (q0, i0): q, qd, i_a at ``times``, each (T, N)."""
    x0 = model.stack_state(q0, np.zeros(len(q0)), i0)
    sol = solve_ivp(lambda t, x: model.rhs_a(x, voltage(t), payload), (0.0, times[-1]), x0,
                    method="DOP853", rtol=1e-10, atol=1e-10, t_eval=times)
    assert sol.success, sol.message
    return sol.y[0::3].T, sol.y[1::3].T, sol.y[2::3].T


def mujoco_run(arm, q0, i0, voltage, h, times):
    """MuJoCo RK4 from rest at (q0, i0), voltage held over each step at its midpoint value (so the
    input's own quadrature error is O(h^2)): q and i_a at ``times``, each (T, N)."""
    m = arm.model(timestep=h, integrator="RK4")
    d = mujoco.MjData(m)
    d.qpos[:] = q0
    d.act[:] = arm.act(i0)
    per_sample = round(SAMPLE / h)
    steps = round(times[-1] / h)
    q, i = [d.qpos.copy()], [arm.current(d.act)]
    for k in range(steps):
        d.ctrl[:] = arm.ctrl(voltage((k + 0.5) * h))
        mujoco.mj_step(m, d)
        if (k + 1) % per_sample == 0:
            q.append(d.qpos.copy())
            i.append(arm.current(d.act))
    return np.array(q), np.array(i)


def _predicted_current(m, d, i):
    """MuJoCo's actearly current of one evaluation: i + (di/dt) t_e (1 - exp(-h / t_e))."""
    te = m.actuator_dynprm[:, 0]
    return i + d.act_dot * te * (1.0 - np.exp(-m.opt.timestep / te))


# ------------------------------------------------------------------------------------------------
def _check_right_hand_sides(robot, model, rng):
    mo = model.motors
    for payload in (0.0, robot.payload.mass_range[1]):
        arm = mujoco_arm(robot, payload)
        m = arm.model(timestep=1e-4)
        d = mujoco.MjData(m)
        gain = m.actuator_gainprm[:, 1].copy()  # MuJoCo's motor constant K
        for _ in range(4):
            q = rng.uniform(-1.5, 1.5, robot.n)
            qd = rng.uniform(-1.0, 1.0, robot.n)
            i = rng.uniform(-5.0, 5.0, robot.n)
            u = rng.uniform(-20.0, 20.0, robot.n)
            d.qpos[:], d.qvel[:], d.act[:], d.ctrl[:] = q, qd, arm.act(i), arm.ctrl(u)
            mujoco.mj_forward(m, d)
            di = (u - mo.resistance * i - mo.back_emf_joint * qd) / mo.inductance
            np.testing.assert_allclose(arm.current(d.act_dot), di, rtol=0, atol=RHS_TOL * np.abs(di).max())
            i_pred = arm.current(_predicted_current(m, d, d.act.copy()))
            np.testing.assert_allclose(d.actuator_force, gain * arm.act(i_pred), rtol=RHS_TOL)
            qdd = model.acceleration_from_current(q, qd, i_pred, payload)
            np.testing.assert_allclose(d.qacc, qdd, rtol=0, atol=RHS_TOL * np.abs(qdd).max())


@pytest.mark.parametrize("name", list(POSES))
def test_right_hand_sides_agree(arms, name):
    """At seeded states and voltages, with and without the payload: MuJoCo's di/dt equals model A's, and
    its qacc equals model A's H^{-1}(K_r i - B_r qd - coriolis - G) at MuJoCo's one-step-ahead current,
    to relative 1e-12 (measured: 3e-16 and 3e-15). This checks the links, joint frames, payload,
    reflected rotor inertia and friction, gear, motor constant, resistance and inductance, with no
    integrator involved."""
    robot, model = arms[name]
    _check_right_hand_sides(robot, model, np.random.default_rng(7))


def test_unequal_motor_constants_map_exactly(arms):
    """K_a != K_b (MuJoCo has one K): with K = sqrt(K_a K_b) and MuJoCo's voltage and current scaled by
    K_a / K the right-hand sides still agree to round-off (puma3 with K_b raised 20 % on every joint)."""
    robot, _ = arms["puma3"]
    for k, jt in enumerate(robot.joints):
        robot = robot.with_joint_changes(k, motor=replace(jt.motor, back_emf_constant=1.2 * jt.motor.back_emf_constant))
    arm = mujoco_arm(robot)
    assert np.all(arm.current_scale != 1.0)
    _check_right_hand_sides(robot, build_model(robot), np.random.default_rng(8))


@pytest.mark.parametrize("name", list(POSES))
def test_equilibrium_current(arms, name):
    """At rest at a seeded pose, with the payload, and the constant holding voltage R_a i_eq: MuJoCo's
    current stays at manipctl's equilibrium current K_r^{-1} G(q) over 0.1 s of RK4 at h = 1e-4 s, to
    relative 1e-12 (measured: 4e-16), and the arm stays put (1e-12 rad, 1e-12 rad/s; measured: 0 and 1e-15)."""
    robot, model = arms[name]
    rng = np.random.default_rng(11)
    payload = robot.payload.mass_range[1]
    q0 = POSES[name] + rng.uniform(-0.2, 0.2, robot.n)
    i_eq = model.equilibrium_current(q0, payload)
    arm = mujoco_arm(robot, payload)
    m = arm.model(timestep=1e-4)
    d = mujoco.MjData(m)
    d.qpos[:], d.act[:] = q0, arm.act(i_eq)
    d.ctrl[:] = arm.ctrl(model.motors.resistance * i_eq)
    for _ in range(1000):
        mujoco.mj_step(m, d)
    scale = np.abs(i_eq).max()
    assert scale > 0.1  # gravity is really being held
    np.testing.assert_allclose(arm.current(d.act), i_eq, rtol=0, atol=1e-12 * scale)
    np.testing.assert_allclose(d.qpos, q0, rtol=0, atol=1e-12)
    np.testing.assert_allclose(d.qvel, 0.0, rtol=0, atol=1e-12)


def _max_err(a, b):
    return float(np.abs(np.asarray(a) - np.asarray(b)).max())


@pytest.mark.parametrize("name,seed,payload_fraction", CASES)
def test_open_loop_runs_agree(arms, name, seed, payload_fraction):
    """Same voltages, both simulators: MuJoCo converges to manipctl at first order in h (module docstring)."""
    robot, model = arms[name]
    payload = payload_fraction * robot.payload.mass_range[1]
    q0 = POSES[name]
    times = np.linspace(0.0, DURATION, round(DURATION / SAMPLE) + 1)
    i0, voltage = voltage_profile(model, q0, payload, seed)
    q_ref, qd_ref, i_ref = manipctl_run(model, q0, i0, voltage, payload, times)
    # the run is a real test: every joint moves and every current swings
    assert np.ptp(q_ref, axis=0).min() > 0.03
    assert np.ptp(i_ref, axis=0).min() > 0.3

    arm = mujoco_arm(robot, payload)
    runs = {h: mujoco_run(arm, q0, i0, voltage, h, times) for h in TIMESTEPS}
    te = model.motors.inductance / model.motors.resistance
    swing = np.ptp(i_ref, axis=0)
    err_q = {h: _max_err(q, q_ref) for h, (q, _) in runs.items()}
    err_i = {h: _max_err(i, i_ref) for h, (_, i) in runs.items()}
    # per joint, the current error in units of its first-order bound h / (2 t_e) * swing
    err_i_rel = {h: float((np.abs(i - i_ref).max(axis=0) / (h / (2.0 * te) * swing)).max())
                 for h, (_, i) in runs.items()}
    h1, h2 = TIMESTEPS
    (q1, i1), (q2, i2) = runs[h1], runs[h2]
    rich_q = _max_err(2.0 * q2 - q1, q_ref)
    rich_i = _max_err(2.0 * i2 - i1, i_ref)
    order_q = math.log(err_q[h1] / err_q[h2]) / math.log(h1 / h2)
    order_i = math.log(err_i[h1] / err_i[h2]) / math.log(h1 / h2)
    print(f"\n{name} seed {seed} payload {payload:g} kg: max|qd| {np.abs(qd_ref).max():.3f} rad/s, "
          f"current swing {swing.min():.2f}..{swing.max():.2f} A")
    for h in TIMESTEPS:
        print(f"  h={h:g}: |dq| {err_q[h]:.3e} rad ({err_q[h] / (h * np.abs(qd_ref).max()):.2f} of h max|qd|), "
              f"|di| {err_i[h]:.3e} A ({err_i_rel[h]:.2f} of h/(2 t_e) swing)")
    print(f"  order q {order_q:.3f}, i {order_i:.3f}; Richardson |dq| {rich_q:.3e} rad, |di| {rich_i:.3e} A")

    for h in TIMESTEPS:
        assert err_q[h] <= h * np.abs(qd_ref).max(), (h, err_q[h])
        assert err_i_rel[h] <= 1.0, (h, err_i_rel[h])
    assert 0.8 <= order_q <= 1.2, order_q
    assert 0.8 <= order_i <= 1.2, order_i
    assert rich_q <= err_q[h2] / 5.0, (rich_q, err_q[h2])
    assert rich_i <= err_i[h2] / 5.0, (rich_i, err_i[h2])
