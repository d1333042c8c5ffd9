"""The integrated link + motor models A and B (methods §2) against analytic cases and each other."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.linalg import expm

from manipctl.description.robot import DH, Joint, Link, Motor, Payload, Robot
from manipctl.dynamics.integrated import build_model
from manipctl.errors import ConfigError

# solve_ivp at rtol 1e-11 / atol 1e-12 reaches ~1e-9 relative on these smooth 1 s runs
ODE_TOL = dict(rtol=1e-11, atol=1e-12, method="DOP853")
TRAJ_RTOL = 1e-7


def _motor(**kw) -> Motor:
    base = dict(rotor_inertia=2e-4, viscous_friction=1.48e-3, torque_constant=0.228, back_emf_constant=0.228,
                resistance=1.6, inductance=4.8e-3, gear_ratio=62.6111)
    base.update(kw)
    return Motor(**base)


def one_joint_robot(I_zz=0.35, payload_r=0.3) -> Robot:
    """A single link turning about the vertical z_0 axis: no gravity torque, constant inertia."""
    link = Link(mass=2.0, com=np.zeros(3), inertia=np.diag([I_zz / 2, I_zz / 2, I_zz]))
    joint = Joint(name="j1", dh=DH(a=0.0, alpha=0.0, d=0.0), q_limits=(-3.0, 3.0), qd_limits=(-3.0, 3.0),
                  link=link, motor=_motor())
    return Robot(name="one", description="one joint", source="test", gravity=np.array([0.0, 0.0, -9.81]),
                 joints=(joint,), payload=Payload(mass_range=(0.0, 5.0), com=np.array([payload_r, 0.0, 0.0])))


def three_joint_robot() -> Robot:
    """A PUMA-like 3-dof arm (methods §10 link data, triangle-valid inertias) built in code."""
    links = [
        Link(0.0, np.zeros(3), np.diag([0.175, 0.35, 0.175])),
        Link(17.4, np.array([-0.3638, 0.006, 0.2275]), np.diag([0.13, 0.524, 0.539])),
        Link(4.8, np.array([-0.0203, -0.0141, 0.070]), np.diag([0.066, 0.086, 0.020])),
    ]
    dhs = [DH(0.0, np.pi / 2, 0.0), DH(0.4318, 0.0, 0.0), DH(0.0203, -np.pi / 2, 0.15005)]
    gears = [62.6111, 107.815, 53.7063]
    bm = [1.48e-3, 0.817e-3, 1.38e-3]
    joints = tuple(
        Joint(name=f"j{i + 1}", dh=dhs[i], q_limits=(-3.0, 3.0), qd_limits=(-3.0, 3.0), link=links[i],
              motor=_motor(gear_ratio=gears[i], viscous_friction=bm[i]))
        for i in range(3)
    )
    return Robot(name="p3", description="", source="test", gravity=np.array([0.0, 0.0, -9.81]), joints=joints,
                 payload=Payload(mass_range=(0.0, 20.0), com=np.array([0.0, 0.0, 0.4318])))


# ---------------------------------------------------------------------------------------------
def test_one_joint_motor_matches_exact_linear_solution():
    robot = one_joint_robot()
    model = build_model(robot)
    m = model.motors
    payload = 3.0
    J = m.J_r[0] + 0.35 + payload * 0.3**2  # reflected rotor + link + payload point mass at r = 0.3
    np.testing.assert_allclose(model.total_inertia([0.4], payload), [[J]], rtol=1e-12)
    # the (qd, i_a) subsystem is linear: x' = F x + g u
    F = np.array([[-m.B_r[0] / J, m.K_r[0] / J],
                  [-m.back_emf_joint[0] / m.inductance[0], -m.R_L[0]]])
    g = np.array([0.0, 1.0 / m.inductance[0]])
    u = 12.0
    T = 0.5
    sol = solve_ivp(lambda t, x: model.rhs_a(x, [u], payload), (0, T), np.zeros(3), **ODE_TOL)
    # exact: augmented expm for constant input
    Aug = np.zeros((3, 3))
    Aug[:2, :2], Aug[:2, 2] = F, g * u
    exact = expm(Aug * T) @ np.array([0.0, 0.0, 1.0])
    np.testing.assert_allclose(sol.y[1:, -1], exact[:2], rtol=TRAJ_RTOL)
    # steady-state speed and current of a PM DC motor under constant voltage
    qd_ss = u * m.K_r[0] / (m.resistance[0] * m.B_r[0] + m.K_r[0] * m.back_emf_joint[0])
    i_ss = m.B_r[0] * qd_ss / m.K_r[0]
    x_ss = np.linalg.solve(F, -g * u)
    np.testing.assert_allclose(x_ss, [qd_ss, i_ss], rtol=1e-12)
    np.testing.assert_allclose(model.rhs_a([0.0, qd_ss, i_ss], [u], payload)[1:], 0.0, atol=1e-9)
    # the eigenvalues of the model-A Jacobian are the roots of
    # s^2 + (B/J + R/L) s + (B R + K_r K_b n)/(J L)
    lam = np.sort(np.linalg.eigvals(F).real)
    poly = [1.0, m.B_r[0] / J + m.R_L[0],
            (m.B_r[0] * m.resistance[0] + m.K_r[0] * m.back_emf_joint[0]) / (J * m.inductance[0])]
    np.testing.assert_allclose(lam, np.sort(np.roots(poly).real), rtol=1e-10)


def test_locked_rotor_current_has_electrical_time_constant():
    """With the mechanical part much slower, the current rises with tau_e = L/R towards u/R."""
    robot = one_joint_robot(I_zz=1e4)  # huge link inertia: the rotor barely moves during 5 tau_e
    model = build_model(robot)
    m = model.motors
    tau_e = m.inductance[0] / m.resistance[0]
    u = 5.0
    sol = solve_ivp(lambda t, x: model.rhs_a(x, [u], 0.0), (0, tau_e), np.zeros(3), **ODE_TOL)
    i_tau = sol.y[2, -1]
    # locked-rotor value u/R (1 - e^-1); the rotor's back-emf perturbs it by < 1e-4 here
    np.testing.assert_allclose(i_tau, u / m.resistance[0] * (1 - np.exp(-1.0)), rtol=1e-4)


def test_motor_shorthand_matches_spec_10_3():
    """methods §10.3 derived quantities for the PUMA-3 drives."""
    model = build_model(three_joint_robot())
    m = model.motors
    np.testing.assert_allclose(m.J_r, [0.784, 2.325, 0.577], rtol=2e-3)
    np.testing.assert_allclose(m.K_u, [2974, 5121, 2551], rtol=1e-3)
    np.testing.assert_allclose(m.R_L, 333.33, rtol=1e-4)


@pytest.mark.parametrize("payload", [0.0, 10.0])
def test_model_a_and_model_b_give_the_same_trajectory(payload):
    model = build_model(three_joint_robot())
    n = model.n

    def u_of_t(t):
        return np.array([6.0 * np.sin(3 * t), 20.0 + 8.0 * np.cos(2 * t), 3.0 * np.sin(5 * t + 0.3)])

    q0 = np.array([0.1, 0.3, -0.4])
    xa0 = model.stack_state(q0, np.array([0.2, -0.1, 0.3]), model.equilibrium_current(q0, payload) + 0.5)
    xb0 = model.state_a_to_b(xa0, payload)
    T = 1.0
    ts = np.linspace(0, T, 11)
    sa = solve_ivp(lambda t, x: model.rhs_a(x, u_of_t(t), payload), (0, T), xa0, t_eval=ts, **ODE_TOL)
    sb = solve_ivp(lambda t, x: model.rhs_b(x, u_of_t(t), payload), (0, T), xb0, t_eval=ts, **ODE_TOL)
    assert sa.success and sb.success
    for k in range(len(ts)):
        xb_from_a = model.state_a_to_b(sa.y[:, k], payload)
        scale = np.maximum(np.abs(xb_from_a), 1.0)
        np.testing.assert_allclose(sb.y[:, k] / scale, xb_from_a / scale, atol=1e-7)
    # the run moved substantially: the comparison is not between two resting states
    assert np.abs(sa.y[0::3, -1] - q0).max() > 0.05
    assert n == 3


def test_matrix_forms_reproduce_the_right_hand_sides():
    model = build_model(three_joint_robot())
    rng = np.random.default_rng(11)
    for _ in range(5):
        payload = rng.uniform(0, 20)
        xa = rng.normal(size=9)
        u = rng.normal(scale=10, size=3)
        ma = model.matrices_a(xa, payload)
        np.testing.assert_allclose(ma.A @ xa + ma.B @ u + ma.c, model.rhs_a(xa, u, payload), rtol=1e-10, atol=1e-9)
        xb = rng.normal(size=9)
        mb = model.matrices_b(xb, payload)
        np.testing.assert_allclose(mb.A @ xb + mb.B @ u + mb.c, model.rhs_b(xb, u, payload), rtol=1e-10, atol=1e-8)
        # the input enters model A only through the current rows, certain and decoupled (methods §2.3)
        assert np.count_nonzero(ma.B) == 3
        # and model B through the jerk rows with the full H^-1 K_u (input coupling, methods §12.1)
        np.testing.assert_allclose(mb.B[2::3], mb.B_theta)


def test_torque_rate_decomposition_matches_spec_grouping():
    """Tdot = M qddd + C~ qdd + D~ qd + G_q qd with C~ = Mdot + D V(qd), D~ = Ddot V(qd) + D V(qdd)."""
    from manipctl.dynamics import recursive

    model = build_model(three_joint_robot())
    rng = np.random.default_rng(5)
    q, qd, qdd, qddd = rng.normal(size=(4, 3))
    t = model.torque_derivative_terms(q, qd, qdd, 7.0)
    lhs = recursive.torque_rate(model.params(7.0), q, qd, qdd, qddd)
    rhs = t["M"] @ qddd + t["Ctilde"] @ qdd + (t["Dtilde"] + t["G_q"]) @ qd
    np.testing.assert_allclose(lhs, rhs, rtol=1e-10, atol=1e-10)


def test_acceleration_measurement_inverts_current():
    model = build_model(three_joint_robot())
    rng = np.random.default_rng(3)
    q, qd, qdd = rng.normal(size=(3, 3))
    ia = model.current_from_acceleration(q, qd, qdd, 12.0)
    np.testing.assert_allclose(model.acceleration_from_current(q, qd, ia, 12.0), qdd, rtol=1e-11, atol=1e-12)


def test_factored_gravity_form():
    robot = three_joint_robot()
    with pytest.raises(ConfigError, match="gravity-free zero pose"):
        build_model(robot, gravity_form="factored")
    # a 2-dof arm whose zero pose is gravity-free: joint 1 about z_0, link 2 along x_0 at q = 0, and
    # gravity along -x_0 (through both joint axes), so G(0) = 0 while G(q) != 0 elsewhere
    hang = Robot(name="hang", description="", source="test", gravity=np.array([-9.81, 0.0, 0.0]),
                 joints=(robot.joints[0], Joint(name="j2", dh=DH(0.4, 0.0, 0.0), q_limits=(-3, 3), qd_limits=(-3, 3),
                                              link=Link(3.0, np.array([-0.2, 0.0, 0.0]), np.diag([0.01, 0.04, 0.04])),
                                              motor=_motor())),
                 payload=Payload((0.0, 2.0), np.zeros(3)))
    model = build_model(hang, gravity_form="factored")
    assert np.abs(model.gravity(np.array([0.5, 0.7]), 1.5)).max() > 1.0
    rng = np.random.default_rng(2)
    for _ in range(5):
        q = rng.uniform(-2, 2, size=2)
        np.testing.assert_allclose(model.gravity_factor(q, 1.5) @ q, model.gravity(q, 1.5), rtol=1e-12, atol=1e-12)
        xb = rng.normal(size=6)
        u = rng.normal(size=2)
        mb = model.matrices_b(xb, 1.5)
        np.testing.assert_allclose(mb.A @ xb + mb.B @ u + mb.c, model.rhs_b(xb, u, 1.5), rtol=1e-10, atol=1e-9)
        assert np.all(mb.c == 0.0)


def test_state_labels_are_subsystem_major():
    model = build_model(three_joint_robot())
    assert model.state_labels("A")[:3] == ["q[j1]", "qd[j1]", "i_a[j1]"]
    assert model.state_labels("B")[3:6] == ["q[j2]", "qd[j2]", "qdd[j2]"]
    with pytest.raises(ConfigError):
        model.state_labels("C")
