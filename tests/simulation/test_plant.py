"""Compiled plant kernels against the numpy models of manipctl.dynamics.integrated."""

from __future__ import annotations

import numpy as np
import pytest

from manipctl.simulation import plant as P
from manipctl.simulation.engine import _GL_NODES, _GL_WEIGHTS
from manipctl.simulation.reference import factorised_rhs_b

# Both sides evaluate the same exact formulas (RNEA/CRBA/forward-mode AD) in a different order
# (Cholesky vs LU, loop vs matmul): agreement to a few ulps of the largest term.
RTOL_KERNEL = 1e-12


def _flat(model, payload):
    p = model.params(payload)
    return (np.array(p.dh), np.array(p.mass), np.array(p.first_moment), np.array(p.inertia_origin),
            np.array(p.gravity), P.motor_table(model.motors))


def _rhs_b(model, payload, x, u, E, factored=False):
    n = model.n
    flat = _flat(model, payload)
    out = np.zeros(3 * n)
    Psi = np.zeros((5, n, n))
    ok = P.rhs_b_factorised(*flat, np.ascontiguousarray(E, float), factored, _GL_NODES, _GL_WEIGHTS,
                            np.asarray(x, float), np.asarray(u, float), out, np.zeros(n), np.zeros(n), np.zeros(n),
                            Psi, np.zeros((8, n, n)), np.zeros((2, n, n * (n + 1) // 2)), np.zeros((8, n)))
    assert ok
    return out, Psi


def test_model_a_kernel_and_acceleration_sensor_match_numpy(puma3):
    rng = np.random.default_rng(1)
    for _ in range(5):
        payload = rng.uniform(0, 20)
        x = rng.normal(size=9)
        u = rng.normal(scale=10, size=3)
        flat = _flat(puma3, payload)
        out = np.zeros(9)
        bufs = [np.zeros(3) for _ in range(4)] + [np.zeros((3, 3)), np.zeros(3), np.zeros((3, 3))]
        assert P.rhs_a(*flat, x, u, out, *bufs, False)
        ref = puma3.rhs_a(x, u, payload)
        np.testing.assert_allclose(out, ref, rtol=RTOL_KERNEL, atol=RTOL_KERNEL * np.abs(ref).max())
        qdd = np.zeros(3)
        q, qd, ia = x[0::3], x[1::3], x[2::3]
        assert P.accel_a(*flat, q.copy(), qd.copy(), ia.copy(), np.zeros((3, 3)), np.zeros(3), np.zeros((3, 3)), qdd)
        np.testing.assert_allclose(qdd, puma3.acceleration_from_current(q, qd, ia, payload), rtol=RTOL_KERNEL,
                                   atol=RTOL_KERNEL * np.abs(qdd).max())
        ia2 = np.zeros(3)
        P.current_from_accel(*flat, q.copy(), qd.copy(), qdd, np.zeros((3, 3)), np.zeros(3), ia2)
        np.testing.assert_allclose(ia2, ia, rtol=1e-10, atol=1e-12)


def test_factorised_model_b_matches_matrices_b_for_any_E(puma3):
    rng = np.random.default_rng(2)
    for _ in range(4):
        payload = rng.uniform(0, 20)
        x = rng.normal(size=9)
        u = rng.normal(scale=10, size=3)
        E = rng.uniform(0, 1.5, size=(3, 3))
        out, Psi = _rhs_b(puma3, payload, x, u, E)
        mb = puma3.matrices_b(x, payload)
        for got, want in ((Psi[1], mb.Psi1), (Psi[2], mb.Psi2), (Psi[3], mb.B_theta), (Psi[4, 0], mb.gamma)):
            np.testing.assert_allclose(got, want, rtol=RTOL_KERNEL, atol=RTOL_KERNEL * np.abs(want).max())
        ref = factorised_rhs_b(puma3, x, u, payload, E)
        np.testing.assert_allclose(out, ref, rtol=1e-11, atol=1e-11 * np.abs(ref).max())
        # E = 1 is exactly model B (the diagonal of E is ignored)
        out1, _ = _rhs_b(puma3, payload, x, u, np.ones((3, 3)) + 5 * np.eye(3))
        ref_b = puma3.rhs_b(x, u, payload)
        np.testing.assert_allclose(out1, ref_b, rtol=1e-11, atol=1e-11 * np.abs(ref_b).max())


def test_E_zero_decouples_the_jerk_rows(puma3):
    """With E = 0, joint i's jerk is Psi_ii x_i + B_ii u_i + gamma_i: the other joints' inputs do not enter
    (their states still do, through the state-dependent coefficients Psi_ii(q, qd, qdd) and gamma_i(q))."""
    rng = np.random.default_rng(3)
    x = rng.normal(size=9)
    u = rng.normal(scale=10, size=3)
    out, _ = _rhs_b(puma3, 10.0, x, u, np.zeros((3, 3)))
    mb = puma3.matrices_b(x, 10.0)
    qd, qdd = x[1::3], x[2::3]
    want = np.diag(mb.Psi1) * qd + np.diag(mb.Psi2) * qdd + np.diag(mb.B_theta) * u + mb.gamma
    np.testing.assert_allclose(out[2::3], want, rtol=1e-11)
    for j in range(3):
        u2 = u.copy()
        u2[j] += 5.0
        out2, _ = _rhs_b(puma3, 10.0, x, u2, np.zeros((3, 3)))
        others = [i for i in range(3) if i != j]
        np.testing.assert_array_equal(out2[2::3][others], out[2::3][others])
        assert out2[2::3][j] != out[2::3][j]
    # and the interconnections are not small: with E = 1 the same change moves the other rows
    out_full, _ = _rhs_b(puma3, 10.0, x, u, np.ones((3, 3)))
    u2 = u.copy()
    u2[1] += 5.0
    out_full2, _ = _rhs_b(puma3, 10.0, x, u2, np.ones((3, 3)))
    assert abs(out_full2[8] - out_full[8]) > 100.0  # rad/s^3: the 2-3 input coupling of methods §10.3


def test_gauss_is_a_pure_standard_normal_source():
    a = np.array([P.gauss(7, k, 2) for k in range(20000)])
    b = np.array([P.gauss(7, k, 2) for k in range(20000)])
    np.testing.assert_array_equal(a, b)
    c = np.array([P.gauss(8, k, 2) for k in range(20000)])
    d = np.array([P.gauss(7, k, 3) for k in range(20000)])
    assert not np.any(a == c) and not np.any(a == d)
    # moments of N(0, 1) with 20000 draws: std errors 0.007 (mean), 0.005 (std); bounds at ~5 sigma
    assert abs(a.mean()) < 0.035 and abs(a.std() - 1.0) < 0.025
    assert abs(np.corrcoef(a, c)[0, 1]) < 0.035 and abs(np.corrcoef(a, d)[0, 1]) < 0.035
    assert abs(np.corrcoef(a[1:], a[:-1])[0, 1]) < 0.035
    # tails: P(|z| > 3) = 0.0027 -> 54 expected
    assert 25 < np.count_nonzero(np.abs(a) > 3.0) < 95


@pytest.mark.parametrize("v, res, want", [(0.26, 0.1, 0.3), (-0.26, 0.1, -0.3), (0.24, 0.1, 0.2), (0.0, 0.5, 0.0)])
def test_quantize_rounds_to_the_nearest_level(v, res, want):
    assert P.quantize(v, res) == pytest.approx(want, abs=1e-15)


def test_factorised_model_b_in_the_factored_gravity_form():
    from simulation_support import hanging_two_link_robot

    from manipctl.dynamics.integrated import build_model

    model = build_model(hanging_two_link_robot(), gravity_form="factored")
    rng = np.random.default_rng(6)
    for _ in range(3):
        x = rng.normal(size=6)
        u = rng.normal(size=2)
        E = rng.uniform(0, 1.5, size=(2, 2))
        out, Psi = _rhs_b(model, 1.5, x, u, E, factored=True)
        mb = model.matrices_b(x, 1.5)
        assert np.abs(mb.Psi0).max() > 1.0  # gravity really sits in Psi0 here
        np.testing.assert_allclose(Psi[0], mb.Psi0, rtol=1e-12, atol=1e-12 * np.abs(mb.Psi0).max())
        np.testing.assert_array_equal(Psi[4, 0], 0.0)
        ref = factorised_rhs_b(model, x, u, 1.5, E)
        np.testing.assert_allclose(out, ref, rtol=1e-11, atol=1e-11 * np.abs(ref).max())
