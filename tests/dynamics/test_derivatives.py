"""Exact (forward-mode AD) derivatives of the link model against Pinocchio's analytical
derivatives, against the methods §2.4 decomposition of Tdot, and against central differences."""

from __future__ import annotations

import numpy as np
import pytest

from manipctl.dynamics import lagrange, recursive
from manipctl.dynamics.params import rigid_body_params

from dynamics_factories import (FD_STEP, REL_EXACT, REL_FD, arm_from_seed, catalog_robot,
                                random_state, rel_err, torque_floor)


def _floor(p, q, *rates):
    return torque_floor(recursive.mass_matrix(p, q), p.gravity, p.mass, *rates)


def test_rnea_jacobians_match_pinocchio(random_arm):
    _, p, ref, rng = random_arm
    for _ in range(2):
        q, qd, qdd = random_state(rng, p.n)
        Jq, Jqd, Jqdd = recursive.rnea_derivatives(p, q, qd, qdd)
        Pq, Pqd, Pqdd = ref.rnea_derivatives(q, qd, qdd)
        f = _floor(p, q, qd, qd**2, qdd)  # dtau/dq ~ M (qd^2 + qdd) + G, dtau/dqd ~ M qd
        assert rel_err(Jq, Pq, f) <= REL_EXACT
        assert rel_err(Jqd, Pqd, f) <= REL_EXACT
        assert rel_err(Jqdd, Pqdd) <= REL_EXACT
        assert rel_err(Jqdd, recursive.mass_matrix(p, q)) <= REL_EXACT
        # a single directional derivative is the Jacobian-vector product
        dq, dqd, dqdd = rng.normal(size=(3, p.n))
        _, dtau = recursive.rnea_directional(p, q, qd, qdd, dq, dqd, dqdd)
        assert rel_err(dtau, Pq @ dq + Pqd @ dqd + Pqdd @ dqdd, f) <= REL_EXACT


def test_gravity_jacobian_matches_pinocchio(random_arm):
    _, p, ref, rng = random_arm
    q, _, _ = random_state(rng, p.n)
    Gq = recursive.gravity_jacobian(p, q)
    assert rel_err(Gq, ref.gravity_jacobian(q), _floor(p, q)) <= REL_EXACT


def test_mass_matrix_derivatives_match_pinocchio(random_arm):
    """dM/dq_k e_j = d(M e_j)/dq_k = dtau/dq (q, 0, e_j) of the gravity-free RNEA."""
    _, p, ref, rng = random_arm
    q, qd, _ = random_state(rng, p.n)
    n = p.n
    dM = recursive.mass_matrix_derivatives(p, q)
    dM_ref = np.empty((n, n, n))
    for j in range(n):
        Pq, _, _ = ref.rnea_derivatives(q, np.zeros(n), np.eye(n)[j], gravity=False)
        dM_ref[:, :, j] = Pq.T  # dM_ref[k, i, j] = d tau_i / d q_k
    floor = float(np.max(np.abs(recursive.mass_matrix(p, q))))
    assert rel_err(dM, dM_ref, floor) <= REL_EXACT
    assert rel_err(recursive.mass_matrix_dot(p, q, qd), np.einsum("kij,k->ij", dM_ref, qd),
                   floor * float(np.max(np.abs(qd)))) <= REL_EXACT


def test_coriolis_factor_dot_matches_pinocchio(random_arm):
    """Ddot V(v) v = (d coriolis(q, v)/dq) qd for every v; v = e_k and e_k + e_m determine all
    N(N+1)/2 columns of Ddot, which are rebuilt from Pinocchio's dtau/dq."""
    _, p, ref, rng = random_arm
    q, qd, _ = random_state(rng, p.n)
    n = p.n
    z = np.zeros(n)

    def dc(v):
        Pq, _, _ = ref.rnea_derivatives(q, v, z, gravity=False)
        return Pq @ qd

    E = np.eye(n)
    cols = []
    for k, m in lagrange.coriolis_pairs(n):
        cols.append(dc(E[k]) if k == m else dc(E[k] + E[m]) - dc(E[k]) - dc(E[m]))
    Ddot_ref = np.column_stack(cols)
    floor = float(np.max(np.abs(recursive.mass_matrix(p, q)))) * float(np.max(np.abs(qd)))
    Ddot = recursive.coriolis_factor_dot(p, q, qd)
    assert rel_err(Ddot, Ddot_ref, floor) <= REL_EXACT
    v = rng.normal(size=n)
    assert rel_err(Ddot @ lagrange.velocity_factor(v) @ v, dc(v), floor * np.max(v**2)) <= REL_EXACT


def _tdot_decomposition(p, q, qd, qdd, qddd):
    """methods §2.4: Tdot = M qddd + Ctilde qdd + Dtilde qd + G_q qd."""
    M = recursive.mass_matrix(p, q)
    D = recursive.coriolis_factor(p, q)
    Ctilde = recursive.mass_matrix_dot(p, q, qd) + D @ lagrange.velocity_factor(qd)
    Dtilde = (recursive.coriolis_factor_dot(p, q, qd) @ lagrange.velocity_factor(qd)
              + D @ lagrange.velocity_factor(qdd))
    return M @ qddd + Ctilde @ qdd + Dtilde @ qd + recursive.gravity_jacobian(p, q) @ qd


def test_torque_rate_spec_decomposition_and_pinocchio(random_arm):
    _, p, ref, rng = random_arm
    q, qd, qdd = random_state(rng, p.n)
    qddd = rng.normal(0.0, 10.0, p.n)
    tdot = recursive.torque_rate(p, q, qd, qdd, qddd)
    f = _floor(p, q, qd, qd**3, qd * qdd, qddd)
    assert rel_err(_tdot_decomposition(p, q, qd, qdd, qddd), tdot, f) <= REL_EXACT
    Pq, Pqd, Pqdd = ref.rnea_derivatives(q, qd, qdd)
    assert rel_err(tdot, Pq @ qd + Pqd @ qdd + Pqdd @ qddd, f) <= REL_EXACT


@pytest.mark.parametrize("name", ["puma3", "puma560"])
def test_torque_rate_catalog(name):
    robot = catalog_robot(name)
    rng = np.random.default_rng(77)
    from dynamics_factories import PinocchioReference

    for m in (0.0, 20.0):
        p = rigid_body_params(robot, m)
        ref = PinocchioReference(robot, m)
        q, qd, qdd = random_state(rng, p.n)
        qddd = rng.normal(0.0, 10.0, p.n)
        tdot = recursive.torque_rate(p, q, qd, qdd, qddd)
        Pq, Pqd, Pqdd = ref.rnea_derivatives(q, qd, qdd)
        f = _floor(p, q, qd, qd**3, qd * qdd, qddd)
        assert rel_err(tdot, Pq @ qd + Pqd @ qdd + Pqdd @ qddd, f) <= REL_EXACT
        assert rel_err(_tdot_decomposition(p, q, qd, qdd, qddd), tdot, f) <= REL_EXACT


# -- central-difference sanity checks -----------------------------------------------------------
def _cd5(f, h=FD_STEP):
    """5-point central difference of f(e) at e = 0 (error O(h^4))."""
    return (-f(2 * h) + 8 * f(h) - 8 * f(-h) + f(-2 * h)) / (12 * h)


@pytest.mark.parametrize("seed", [1, 2, 5, 6, 10, 13])
def test_derivatives_against_central_differences(seed):
    robot, payload, rng = arm_from_seed(seed)
    p = rigid_body_params(robot, payload)
    n = p.n
    q, qd, qdd = random_state(rng, n)
    dq, dqd, dqdd = rng.normal(size=(3, n))

    def scale_err(exact, approx):
        return float(np.max(np.abs(exact - approx)) / max(np.max(np.abs(exact)),
                                                          np.max(np.abs(approx)), 1e-300))

    # full RNEA directional derivative vs CD of the Lagrange-Euler reference (independent code)
    _, dtau = recursive.rnea_directional(p, q, qd, qdd, dq, dqd, dqdd)
    cd = _cd5(lambda e: lagrange.inverse_dynamics(p, q + e * dq, qd + e * dqd, qdd + e * dqdd))
    assert scale_err(dtau, cd) <= REL_FD
    # Mdot, Ddot, G_q along q + e qd
    assert scale_err(recursive.mass_matrix_dot(p, q, qd),
                     _cd5(lambda e: recursive.mass_matrix(p, q + e * qd))) <= REL_FD
    assert scale_err(recursive.coriolis_factor_dot(p, q, qd),
                     _cd5(lambda e: recursive.coriolis_factor(p, q + e * qd))) <= REL_FD
    Gq = recursive.gravity_jacobian(p, q)
    assert scale_err(Gq @ dq, _cd5(lambda e: recursive.gravity(p, q + e * dq))) <= REL_FD


def test_torque_rate_along_polynomial_trajectory():
    """Tdot equals d/dt tau(q(t), qd(t), qdd(t)) along a quartic q(t) (CD in t)."""
    robot, payload, rng = arm_from_seed(12)
    p = rigid_body_params(robot, payload)
    n = p.n
    c = rng.normal(0.0, 1.0, (5, n))  # q(t) = sum c_k t^k

    def derivs(t):
        q = c[0] + c[1] * t + c[2] * t**2 + c[3] * t**3 + c[4] * t**4
        qd = c[1] + 2 * c[2] * t + 3 * c[3] * t**2 + 4 * c[4] * t**3
        qdd = 2 * c[2] + 6 * c[3] * t + 12 * c[4] * t**2
        qddd = 6 * c[3] + 24 * c[4] * t
        return q, qd, qdd, qddd

    for t0 in (0.0, 0.3, 0.7):
        q, qd, qdd, qddd = derivs(t0)
        exact = recursive.torque_rate(p, q, qd, qdd, qddd)
        cd = _cd5(lambda e: recursive.inverse_dynamics(p, *derivs(t0 + e)[:3]))
        assert np.max(np.abs(exact - cd)) <= REL_FD * max(np.max(np.abs(exact)), 1.0)
