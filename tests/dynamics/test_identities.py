"""Structural identities of the link model: Lagrange-Euler == recursive, the Coriolis
factorisation of methods §1.4, M SPD, Mdot - 2C skew, energy conservation, payload affinity."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from manipctl.dynamics import lagrange, recursive
from manipctl.dynamics.kinematics import forward_kinematics
from manipctl.dynamics.params import rigid_body_params

from dynamics_factories import (REL_EXACT, REL_ROUNDOFF, arm_from_seed, catalog_robot,
                                random_state, rel_err, torque_floor)


def test_lagrange_equals_recursive(random_arm):
    _, p, _, rng = random_arm
    for _ in range(3):
        q, qd, qdd = random_state(rng, p.n)
        M = recursive.mass_matrix(p, q)
        fc = torque_floor(M, p.gravity, p.mass, qd**2)
        assert rel_err(lagrange.mass_matrix(p, q), M) <= REL_EXACT
        assert rel_err(lagrange.coriolis(p, q, qd), recursive.coriolis(p, q, qd), fc) <= REL_EXACT
        assert rel_err(lagrange.gravity(p, q), recursive.gravity(p, q),
                       torque_floor(M, p.gravity, p.mass)) <= REL_EXACT
        assert rel_err(lagrange.inverse_dynamics(p, q, qd, qdd),
                       recursive.inverse_dynamics(p, q, qd, qdd),
                       torque_floor(M, p.gravity, p.mass, qd**2, qdd)) <= REL_EXACT
        Dfloor = float(np.max(np.abs(M)))
        assert rel_err(lagrange.coriolis_factor(p, q), recursive.coriolis_factor(p, q),
                       Dfloor) <= REL_EXACT


def test_coriolis_factorisation(random_arm):
    """D(q) V(qd) qd == coriolis == sum_km h_ikm qd_k qd_m, h symmetric in (k, m)."""
    _, p, _, rng = random_arm
    q, qd, _ = random_state(rng, p.n)
    h = lagrange.h_tensor(p, q)
    M = lagrange.mass_matrix(p, q)
    fc = torque_floor(M, p.gravity, p.mass, qd**2)
    np.testing.assert_allclose(h, np.transpose(h, (0, 2, 1)), rtol=0,
                               atol=REL_ROUNDOFF * max(np.max(np.abs(h)), 1e-300))
    c_h = np.einsum("ikm,k,m->i", h, qd, qd)
    V = lagrange.velocity_factor(qd)
    for D in (lagrange.coriolis_factor(p, q), recursive.coriolis_factor(p, q)):
        assert rel_err(D @ V @ qd, c_h, fc) <= REL_EXACT
    assert rel_err(recursive.coriolis(p, q, qd), c_h, fc) <= REL_EXACT
    assert rel_err(recursive.coriolis_matrix(p, q, qd) @ qd, c_h, fc) <= REL_EXACT


def test_velocity_factor_structure():
    """V(qd) of methods §1.4: n_c x N, V(qd) qd = [qd_k qd_m]_{k<=m} in row-major order, linear."""
    rng = np.random.default_rng(5)
    for n in (1, 2, 3, 6):
        qd, w = rng.normal(size=(2, n))
        V = lagrange.velocity_factor(qd)
        assert V.shape == (n * (n + 1) // 2, n)
        expected = [qd[k] * qd[m] for k in range(n) for m in range(k, n)]
        np.testing.assert_allclose(V @ qd, expected, rtol=1e-15)
        np.testing.assert_allclose(lagrange.velocity_factor(2.0 * qd - w),
                                   2.0 * V - lagrange.velocity_factor(w), rtol=1e-15)
        assert lagrange.coriolis_pairs(n)[:n] == [(0, m) for m in range(n)]
    # the block pattern of methods §1.4 for N = 3: [qd1 I3; 0 qd2 I2; 0 0 qd3]
    V3 = lagrange.velocity_factor(np.array([1.0, 2.0, 3.0]))
    np.testing.assert_array_equal(V3, [[1, 0, 0], [0, 1, 0], [0, 0, 1], [0, 2, 0], [0, 0, 2],
                                       [0, 0, 3]])


def test_mass_matrix_symmetric_positive_definite(random_arm):
    _, p, _, rng = random_arm
    for _ in range(5):
        q, _, _ = random_state(rng, p.n)
        M = recursive.mass_matrix(p, q)
        np.testing.assert_array_equal(M, M.T)
        assert np.linalg.eigvalsh(M).min() > 0.0
        ML = lagrange.mass_matrix(p, q)
        assert np.max(np.abs(ML - ML.T)) <= REL_ROUNDOFF * np.max(np.abs(ML))


@pytest.mark.parametrize("name", ["puma3", "puma560", "planar2"])
def test_catalog_mass_matrix_positive_definite(name):
    robot = catalog_robot(name)
    rng = np.random.default_rng(17)
    lo, hi = robot.q_limits().T
    for m in (0.0, 20.0):
        p = rigid_body_params(robot, m)
        for _ in range(20):
            M = recursive.mass_matrix(p, rng.uniform(lo, hi))
            assert np.linalg.eigvalsh(M).min() > 0.0


def test_mdot_minus_2c_skew(random_arm):
    """Mdot - 2C is skew-symmetric for the Christoffel C built from the exact dM/dq."""
    _, p, _, rng = random_arm
    q, qd, _ = random_state(rng, p.n)
    dM = recursive.mass_matrix_derivatives(p, q)
    Mdot = recursive.mass_matrix_dot(p, q, qd)
    scale = float(np.max(np.abs(dM))) * float(np.max(np.abs(qd))) + 1e-300
    assert np.max(np.abs(Mdot - np.einsum("kij,k->ij", dM, qd))) <= REL_ROUNDOFF * scale
    C = recursive.christoffel_matrix(p, q, qd)
    S = Mdot - 2.0 * C
    assert np.max(np.abs(S + S.T)) <= REL_ROUNDOFF * scale
    # and C qd is the Coriolis vector (the skew property is not vacuous: S != 0 in general)
    M = recursive.mass_matrix(p, q)
    assert rel_err(C @ qd, recursive.coriolis(p, q, qd),
                   torque_floor(M, p.gravity, p.mass, qd**2)) <= REL_EXACT
    if p.n >= 2:
        assert np.max(np.abs(S)) > 1e-6 * scale


def _energy(p, q, qd):
    M, _ = recursive.bias(p, q, qd)
    T = forward_kinematics(p.dh, q)
    # COM of link j in the base frame times m_j: R_j (m_j c_j) + m_j p_j
    weighted = (np.einsum("jab,jb->ja", T[1:, :3, :3], p.first_moment)
                + p.mass[:, None] * T[1:, :3, 3])
    return 0.5 * qd @ M @ qd, -float(p.gravity @ weighted.sum(axis=0))


@pytest.mark.parametrize("case", ["puma3", "puma560", "arm2", "arm5"])
def test_energy_conservation_unforced(case):
    """qdd = M^{-1}(-coriolis - gravity): E = T + V is conserved (V from the COM heights)."""
    if case.startswith("arm"):
        robot, payload, rng = arm_from_seed(int(case[3:]))
        q0, qd0, _ = random_state(rng, robot.n)
    else:
        robot, payload = catalog_robot(case), 10.0
        rng = np.random.default_rng(23)
        q0, qd0 = rng.uniform(-1.0, 1.0, robot.n), rng.normal(0.0, 1.0, robot.n)
    p = rigid_body_params(robot, payload)
    n = p.n

    def rhs(_, x):
        M, b = recursive.bias(p, x[:n], x[n:])
        return np.concatenate([x[n:], np.linalg.solve(M, -b)])

    sol = solve_ivp(rhs, (0.0, 2.0), np.concatenate([q0, qd0]), method="DOP853", rtol=1e-10,
                    atol=1e-12, dense_output=False, t_eval=np.linspace(0.0, 2.0, 201))
    assert sol.success
    TV = np.array([_energy(p, x[:n], x[n:]) for x in sol.y.T])
    E = TV.sum(axis=1)
    # energy exchanged between kinetic and potential sets the scale (V's zero is arbitrary)
    scale = max(TV[:, 0].max(), np.ptp(TV[:, 1]), abs(E[0]))
    assert np.ptp(TV[:, 0]) > 0.05 * scale, "the test motion must exchange energy"
    assert np.max(np.abs(E - E[0])) / scale < 1e-7


PAYLOAD_FUNCS = {
    "M": lambda p, q, qd, qdd, qddd: recursive.mass_matrix(p, q),
    "coriolis": lambda p, q, qd, qdd, qddd: recursive.coriolis(p, q, qd),
    "gravity": lambda p, q, qd, qdd, qddd: recursive.gravity(p, q),
    "tau": lambda p, q, qd, qdd, qddd: recursive.inverse_dynamics(p, q, qd, qdd),
    "D": lambda p, q, qd, qdd, qddd: recursive.coriolis_factor(p, q),
    "Mdot": lambda p, q, qd, qdd, qddd: recursive.mass_matrix_dot(p, q, qd),
    "Ddot": lambda p, q, qd, qdd, qddd: recursive.coriolis_factor_dot(p, q, qd),
    "G_q": lambda p, q, qd, qdd, qddd: recursive.gravity_jacobian(p, q),
    "Tdot": lambda p, q, qd, qdd, qddd: recursive.torque_rate(p, q, qd, qdd, qddd),
    "lagrange_tau": lambda p, q, qd, qdd, qddd: lagrange.inverse_dynamics(p, q, qd, qdd),
}


@pytest.mark.parametrize("case", ["puma3", "arm3", "arm6"])
def test_payload_affinity(case):
    """Dynamics at m_L = 0, 10, 20 kg lie on a line (exact payload addition, methods §1.2)."""
    if case.startswith("arm"):
        robot, _, rng = arm_from_seed(int(case[3:]))
    else:
        robot, rng = catalog_robot(case), np.random.default_rng(31)
    q, qd, qdd = random_state(rng, robot.n)
    qddd = rng.normal(0.0, 10.0, robot.n)
    ps = [rigid_body_params(robot, m) for m in (0.0, 10.0, 20.0)]
    for name, f in PAYLOAD_FUNCS.items():
        f0, f10, f20 = (np.asarray(f(p, q, qd, qdd, qddd)) for p in ps)
        scale = max(np.max(np.abs(f0)), np.max(np.abs(f20)))
        assert np.max(np.abs(f10 - 0.5 * (f0 + f20))) <= 10 * REL_ROUNDOFF * scale, name
    # the payload does act (the line is not degenerate)
    M0, M20 = recursive.mass_matrix(ps[0], q), recursive.mass_matrix(ps[2], q)
    assert np.max(np.abs(M20 - M0)) > 1e-3 * np.max(np.abs(M0))
