"""Tests of manipctl.design.linear: pole placement, LQR, PD, warnings, error scaling."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg

from manipctl.design.linear import (
    DEFAULT_POLES,
    closed_loop_matrix,
    closed_loop_poles_pd,
    companion_gain,
    companion_matrices,
    companion_poly,
    error_scaling,
    lqr_gain,
    pd_gains,
    place_gain,
    pole_choice_warnings,
    pole_distance,
    scaled_weight,
)
from manipctl.design.lyapunov import lyapunov_residual, solve_lyapunov
from manipctl.errors import DesignError

#: PUMA-like nominal row and input gain (methods §4.1, §10.3).
A_ROW = (0.0, -1.0e4, -335.0)
B_NOM = 900.0

#: Relative pole error allowed after placement. Measured <= 2.5e-14 on these cases (companion
#: coefficients up to ~1e9); 1e-10 leaves four decades for other BLAS/LAPACK builds while a
#: wrong formula (error O(1)) cannot pass.
POLE_RTOL = 1e-10

#: Gains from two independent algorithms (closed form vs scipy place_poles) agree to this
#: relative accuracy (measured <= 4e-13).
GAIN_RTOL = 1e-9

POLE_SETS = [
    (-20.0, -150.0, -250.0),
    (-10.0, -15.0, -20.0),
    (-5.0, -6.0, -7.0),
    (-100.0, -300.0, -1000.0),
    (-20 - 30j, -20 + 30j, -300.0),
    (-1000 - 1000j, -1000 + 1000j, -3000.0),
]
A_ROWS = [A_ROW, (0.0, -2457.0, -335.0), (12.0, -17424.0, -333.3), (0.0, 0.0, 0.0)]


def test_companion_poly_values():
    assert companion_poly((-1.0, -2.0, -3.0)) == pytest.approx((6.0, 11.0, 6.0), rel=1e-14)
    # (s^2 + 2 s + 5)(s + 3) = s^3 + 5 s^2 + 11 s + 15
    assert companion_poly((-1 + 2j, -1 - 2j, -3.0)) == pytest.approx((5.0, 11.0, 15.0), rel=1e-14)
    c = companion_poly(DEFAULT_POLES)
    assert c == pytest.approx((420.0, 45500.0, 750000.0), rel=1e-14)
    assert all(isinstance(v, float) for v in c)


@pytest.mark.parametrize("poles", [(-1 + 2j, -1 + 2j, -3.0), (-1 + 2j, -3.0, -4.0),
                                   (-1 + 2j, -1 - 2.1j, -3.0)])
def test_companion_poly_rejects_unpaired_complex(poles):
    with pytest.raises(DesignError, match="conjugate"):
        companion_poly(poles)


@pytest.mark.parametrize("a_row", A_ROWS)
@pytest.mark.parametrize("poles", POLE_SETS)
def test_companion_gain_places_poles(a_row, poles):
    K = companion_gain(a_row, B_NOM, poles)
    assert K.shape == (3,)
    A_hat = closed_loop_matrix(a_row, B_NOM, K)
    assert pole_distance(np.linalg.eigvals(A_hat), poles) <= POLE_RTOL
    # closed form vs an independent algorithm (distinct poles only: single-input place_poles)
    A, B = companion_matrices(a_row, B_NOM)
    K_ref = place_gain(A, B, poles)
    assert K_ref.shape == (1, 3)
    np.testing.assert_allclose(K, K_ref[0], rtol=GAIN_RTOL)


def test_companion_gain_formula_spec_4_1():
    c1, c2, c3 = companion_poly(DEFAULT_POLES)
    a1, a2, a3 = A_ROW
    K = companion_gain(A_ROW, B_NOM, DEFAULT_POLES)
    np.testing.assert_allclose(K, np.array([c3 + a1, c2 + a2, c1 + a3]) / B_NOM, rtol=1e-15)


@pytest.mark.parametrize("b", [0.0, -900.0, np.nan, np.inf])
def test_companion_gain_bad_b(b):
    with pytest.raises(DesignError, match="b must be finite and > 0"):
        companion_gain(A_ROW, b, DEFAULT_POLES)


def test_companion_gain_bad_poles():
    with pytest.raises(DesignError, match="negative real parts"):
        companion_gain(A_ROW, B_NOM, (-20.0, -150.0, 5.0))
    with pytest.raises(DesignError, match="3 poles"):
        companion_gain(A_ROW, B_NOM, (-20.0, -150.0))
    with pytest.raises(DesignError, match="conjugate"):
        companion_gain(A_ROW, B_NOM, (-20 + 1j, -150.0, -250.0))
    # an unstable target is allowed on request (e.g. to study it)
    K = companion_gain(A_ROW, B_NOM, (-20.0, -150.0, 5.0), require_stable=False)
    A_hat = closed_loop_matrix(A_ROW, B_NOM, K)
    assert pole_distance(np.linalg.eigvals(A_hat), (-20.0, -150.0, 5.0)) <= POLE_RTOL


def test_puma_pole_choice_rule():
    # methods §4.1: (-10, -15, -20) cancels the natural damping -> negative velocity and
    # acceleration gains; (-20, -150, -250) gives all-positive gains.
    K_bad = companion_gain(A_ROW, B_NOM, (-10.0, -15.0, -20.0))
    assert K_bad[0] > 0.0 and K_bad[1] < 0.0 and K_bad[2] < 0.0
    w = pole_choice_warnings(A_ROW, B_NOM, (-10.0, -15.0, -20.0))
    assert len(w) == 2
    assert any("velocity" in s for s in w) and any("acceleration" in s for s in w)
    assert all("natural" in s for s in w)

    K_good = companion_gain(A_ROW, B_NOM, DEFAULT_POLES)
    assert np.all(K_good > 0.0)
    assert pole_choice_warnings(A_ROW, B_NOM, DEFAULT_POLES) == []


def test_pole_choice_warns_on_unstable_target():
    w = pole_choice_warnings(A_ROW, B_NOM, (-20.0, -150.0, 1.0))
    assert any("left half-plane" in s for s in w)


def test_pole_distance_matches_permutations():
    p = np.array([-1.0, -2.0 + 1j, -2.0 - 1j])
    assert pole_distance(p[::-1], p) == 0.0
    # relative to max(|p|, 1): 1e-3 on the pole -1, 1e-3/sqrt(5) on the pair
    assert pole_distance(p + 1e-3, p) == pytest.approx(1e-3, rel=1e-9)
    q = p.copy()
    q[1:] += 1e-3
    assert pole_distance(q, p) == pytest.approx(1e-3 / np.sqrt(5.0), rel=1e-9)


# --- general placement and LQR (centralized design) ---------------------------------------
def _random_mimo(rng, n, m):
    A = rng.standard_normal((n, n))
    B = rng.standard_normal((n, m))
    return A, B


def test_place_gain_mimo():
    rng = np.random.default_rng(11)
    for n, m in [(4, 1), (6, 2), (9, 3)]:
        A, B = _random_mimo(rng, n, m)
        poles = -np.linspace(1.0, 5.0, n)
        K = place_gain(A, B, poles)
        assert K.shape == (m, n)
        assert pole_distance(np.linalg.eigvals(A - B @ K), poles) <= 1e-6


def test_place_gain_uncontrollable_raises():
    A = np.diag([-1.0, 2.0, -3.0])
    B = np.array([[1.0], [0.0], [1.0]])  # mode at +2 not reachable
    with pytest.raises(DesignError):
        place_gain(A, B, (-1.0, -2.0, -3.0))


def test_lqr_scalar_analytic():
    # xdot = a x + b u, cost q x^2 + r u^2: P = r (a + sqrt(a^2 + b^2 q / r)) / b^2.
    a, b, q, r = 2.0, 3.0, 5.0, 0.7
    K, P = lqr_gain([[a]], [[b]], [[q]], r)
    P_ref = r * (a + np.sqrt(a**2 + b**2 * q / r)) / b**2
    assert P[0, 0] == pytest.approx(P_ref, rel=1e-12)
    assert K[0, 0] == pytest.approx(b * P_ref / r, rel=1e-12)
    assert a - b * K[0, 0] < 0.0


def test_lqr_stabilises_and_satisfies_lyapunov_identity():
    rng = np.random.default_rng(5)
    # block-companion plant of 3 coupled third-order subsystems (like the centralized design)
    A = np.zeros((9, 9))
    B = np.zeros((9, 3))
    for i in range(3):
        A[3 * i:3 * i + 3, 3 * i:3 * i + 3] = companion_matrices(A_ROW, B_NOM)[0]
        A[3 * i + 2, :] += rng.normal(0.0, 50.0, 9) * (np.arange(9) // 3 != i)
        B[3 * i + 2, :] = rng.uniform(-200.0, 200.0, 3)
        B[3 * i + 2, i] = B_NOM
    Q = scipy.linalg.block_diag(*[scaled_weight(1.0, 20.0)] * 3)
    R = np.eye(3) * 1e-3
    K, P = lqr_gain(A, B, Q, R)
    Acl = A - B @ K
    assert np.max(np.linalg.eigvals(Acl).real) < 0.0
    assert np.linalg.eigvalsh(P)[0] > 0.0
    care = A.T @ P + P @ A - P @ B @ np.linalg.solve(R, B.T @ P) + Q
    assert np.linalg.norm(care) <= 1e-8 * np.linalg.norm(P @ B @ np.linalg.solve(R, B.T @ P))
    # package convention: (A-BK)^T P + P (A-BK) = -(Q + K^T R K)
    assert lyapunov_residual(Acl, P, Q + K.T @ R @ K) <= 1e-8


def test_lqr_not_stabilisable_raises():
    A = np.diag([1.0, -1.0])
    B = np.array([[0.0], [1.0]])
    with pytest.raises(DesignError, match="not stabilisable"):
        lqr_gain(A, B, np.eye(2), np.eye(1))


def test_lqr_bad_weights_raise():
    A, B = companion_matrices(A_ROW, B_NOM)
    with pytest.raises(DesignError, match="positive definite"):
        lqr_gain(A, B, np.eye(3), np.zeros((1, 1)))
    with pytest.raises(DesignError, match="semi-definite"):
        lqr_gain(A, B, -np.eye(3), np.eye(1))


# --- PD baseline -------------------------------------------------------------------------
@pytest.mark.parametrize("poles", [DEFAULT_POLES, (-10.0, -15.0, -20.0),
                                   (-20 - 30j, -20 + 30j, -300.0)])
def test_pd_matches_c2_c3(poles):
    kp, kd = pd_gains(A_ROW, B_NOM, poles)
    c1, c2, c3 = companion_poly(poles)
    r = closed_loop_poles_pd(A_ROW, B_NOM, kp, kd)
    got = np.real(np.poly(r))
    np.testing.assert_allclose(got[2:], [c2, c3], rtol=1e-9)
    assert got[1] == pytest.approx(-A_ROW[2], rel=1e-9)  # c1 fixed by the plant
    # the PD poles are those of A - B [kp, kd, 0] (independent computation)
    A_hat = closed_loop_matrix(A_ROW, B_NOM, [kp, kd, 0.0])
    assert pole_distance(np.linalg.eigvals(A_hat), r) <= POLE_RTOL
    # and they differ from the target unless c1 = -a3
    assert pole_distance(r, poles) > 1e-3


def test_pd_poles_equal_target_when_c1_is_natural():
    poles = (-35.0, -100.0, -200.0)  # sum = -335 = a3: c1 = -a3
    kp, kd = pd_gains(A_ROW, B_NOM, poles)
    assert pole_distance(closed_loop_poles_pd(A_ROW, B_NOM, kp, kd), poles) <= POLE_RTOL


# --- error scaling (methods §12.9) ------------------------------------------------------------------
def test_error_scaling_and_weight():
    S = error_scaling(20.0)
    np.testing.assert_array_equal(S, np.diag([1.0, 1 / 20.0, 1 / 400.0]))
    np.testing.assert_allclose(scaled_weight(1.1, 20.0),
                               1.1 * np.diag([1.0, 1 / 400.0, 1 / 160000.0]), rtol=1e-15)
    Qx = np.array([[2.0, 0.1, 0.0], [0.1, 1.0, 0.2], [0.0, 0.2, 3.0]])
    S50 = error_scaling(50.0)
    np.testing.assert_allclose(scaled_weight(Qx, 50.0), S50.T @ Qx @ S50, rtol=1e-15)
    for bad in (0.0, -1.0, np.nan):
        with pytest.raises(DesignError):
            error_scaling(bad)
    with pytest.raises(DesignError):
        scaled_weight(0.0, 20.0)


@pytest.mark.parametrize("omega_c", [20.0, 100.0])
def test_scaled_weight_equals_design_in_scaled_coordinates(omega_c):
    # Solving in xi = S x with Q_xi = q I and mapping back must equal solving in original
    # units with Q = q S^T S: P = S^T P_xi S.
    q = 1.1
    K = companion_gain(A_ROW, B_NOM, DEFAULT_POLES)
    A_hat = closed_loop_matrix(A_ROW, B_NOM, K)
    S = error_scaling(omega_c)
    A_xi = S @ A_hat @ np.linalg.inv(S)
    P_xi = solve_lyapunov(A_xi, q * np.eye(3)).P
    P = solve_lyapunov(A_hat, scaled_weight(q, omega_c)).P
    np.testing.assert_allclose(P, S.T @ P_xi @ S, rtol=1e-9, atol=1e-12 * np.abs(P).max())
