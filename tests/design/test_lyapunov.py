"""Tests of manipctl.design.lyapunov: the sign convention A^T P + P A = -Q."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import scipy.integrate
import scipy.linalg

from manipctl.design import linear, lyapunov
from manipctl.design.lyapunov import (
    LYAPUNOV_RTOL,
    block_diag_weighted,
    lyapunov_residual,
    solve_lyapunov,
)
from manipctl.errors import DesignError

#: PUMA-like nominal third row and input gain of a joint (methods §4.1, §10.3).
A_ROW = (0.0, -1.0e4, -335.0)
B_NOM = 900.0

#: Residual actually achieved (measured <= 1e-13 on every case below); far below the
#: acceptance threshold LYAPUNOV_RTOL, so a sign or transpose error (residual O(1)) cannot pass.
RESIDUAL_TOL = 1e-11

#: Agreement with the quadrature reference P = int_0^inf e^{A^T t} Q e^{A t} dt; quad_vec's
#: requested relative tolerance is 1e-12, the test allows 1e3 times more.
QUAD_RTOL = 1e-9

POLE_SETS = [(-20.0, -150.0, -250.0), (-10.0, -15.0, -20.0), (-20 - 30j, -20 + 30j, -300.0),
             (-100.0, -300.0, -1000.0)]


def _closed_loop(poles):
    K = linear.companion_gain(A_ROW, B_NOM, poles)
    return linear.closed_loop_matrix(A_ROW, B_NOM, K)


@pytest.mark.parametrize("poles", POLE_SETS)
@pytest.mark.parametrize("omega_c", [None, 20.0, 100.0])
def test_residual_small_and_P_positive_definite(poles, omega_c):
    A = _closed_loop(poles)
    Q = np.eye(3) if omega_c is None else linear.scaled_weight(1.0, omega_c)
    sol = solve_lyapunov(A, Q)
    assert sol.residual <= RESIDUAL_TOL
    assert lyapunov_residual(A, sol.P, Q) == pytest.approx(sol.residual, rel=1e-6, abs=1e-16)
    assert np.array_equal(sol.P, sol.P.T)
    lam = np.linalg.eigvalsh(sol.P)
    assert lam[0] > 0.0
    assert sol.eig_min == pytest.approx(lam[0], rel=1e-12)
    assert sol.eig_max == pytest.approx(lam[-1], rel=1e-12)


def test_refinement_rescues_badly_scaled_companion():
    # Plain Bartels-Stewart gives a relative residual ~1e-7 here (> LYAPUNOV_RTOL); the
    # solver's iterative refinement must bring it below the acceptance threshold.
    A = _closed_loop((-100.0, -300.0, -1000.0))
    P0 = scipy.linalg.solve_continuous_lyapunov(A.T, -np.eye(3))
    P0 = 0.5 * (P0 + P0.T)
    assert lyapunov_residual(A, P0, np.eye(3)) > LYAPUNOV_RTOL  # the case is a real one
    assert solve_lyapunov(A, np.eye(3)).residual <= RESIDUAL_TOL


def test_random_hurwitz_matrices():
    rng = np.random.default_rng(20240611)
    for _ in range(50):
        n = int(rng.integers(2, 8))
        M = rng.standard_normal((n, n))
        A = M - (np.max(np.linalg.eigvals(M).real) + rng.uniform(0.1, 2.0)) * np.eye(n)
        G = rng.standard_normal((n, n))
        Q = G @ G.T + 0.1 * np.eye(n)
        sol = solve_lyapunov(A, Q)
        assert sol.residual <= RESIDUAL_TOL
        assert sol.eig_min > 0.0


def test_sign_convention_against_quadrature():
    # Independent reference: for Hurwitz A, P = int_0^inf exp(A^T t) Q exp(A t) dt solves
    # A^T P + P A = -Q; V = x^T P x then decreases with Vdot = -x^T Q x.
    A = np.array([[-1.0, 2.0, 0.0], [0.0, -3.0, 1.0], [0.5, 0.0, -2.0]])
    Q = np.array([[2.0, 0.3, 0.0], [0.3, 1.0, 0.1], [0.0, 0.1, 0.5]])

    def integrand(t):
        E = scipy.linalg.expm(A * t)
        return E.T @ Q @ E

    P_ref, _ = scipy.integrate.quad_vec(integrand, 0.0, np.inf, epsrel=1e-12, epsabs=1e-14)
    sol = solve_lyapunov(A, Q)
    assert np.allclose(sol.P, P_ref, rtol=QUAD_RTOL, atol=QUAD_RTOL * np.abs(P_ref).max())
    # SciPy's own convention (a X + X a^H = q) used naively is a different matrix: guard
    # against the transpose slip.
    P_wrong = scipy.linalg.solve_continuous_lyapunov(A, -Q)
    assert lyapunov_residual(A, P_wrong, Q) > 1e-2


def test_vdot_is_minus_xQx_along_trajectory():
    A = _closed_loop((-20.0, -150.0, -250.0))
    Q = linear.scaled_weight(1.0, 20.0)
    P = solve_lyapunov(A, Q).P
    rng = np.random.default_rng(7)
    x0 = rng.standard_normal(3) * np.array([1e-2, 1e-1, 1.0])
    h = 1e-7  # central difference of V along x(t) = expm(A t) x0; truncation O(h^2 |A|^3)
    V = lambda t: (lambda x: x @ P @ x)(scipy.linalg.expm(A * t) @ x0)  # noqa: E731
    vdot_fd = (V(h) - V(-h)) / (2 * h)
    assert vdot_fd == pytest.approx(-(x0 @ Q @ x0), rel=1e-5)


@pytest.mark.parametrize(
    "A",
    [
        np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1e4, -335.0]]),  # open loop: pole at 0
        np.array([[1.0, 0.0], [0.0, -1.0]]),
        np.array([[0.0, 1.0], [-1.0, 0.0]]),  # marginal (+-j)
    ],
)
def test_non_hurwitz_raises(A):
    with pytest.raises(DesignError, match="not Hurwitz"):
        solve_lyapunov(A, np.eye(A.shape[0]))


def test_bad_Q_raises():
    A = -np.eye(3)
    with pytest.raises(DesignError, match="not symmetric"):
        solve_lyapunov(A, np.array([[1.0, 0.5, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]))
    with pytest.raises(DesignError, match="not positive definite"):
        solve_lyapunov(A, np.diag([1.0, -1.0, 1.0]))
    with pytest.raises(DesignError, match="not positive definite"):
        solve_lyapunov(A, np.diag([1.0, 0.0, 1.0]))
    with pytest.raises(DesignError, match="shape"):
        solve_lyapunov(A, np.eye(2))
    with pytest.raises(DesignError, match="non-finite"):
        solve_lyapunov(A, np.diag([1.0, np.nan, 1.0]))


def test_solution_is_frozen_and_read_only():
    sol = solve_lyapunov(-np.eye(2), np.eye(2))
    assert np.allclose(sol.P, 0.5 * np.eye(2))
    with pytest.raises(dataclasses.FrozenInstanceError):
        sol.P = np.eye(2)  # type: ignore[misc]
    with pytest.raises(ValueError):
        sol.P[0, 0] = 1.0
    assert sol.condition == pytest.approx(1.0)


def test_block_diag_weighted():
    rng = np.random.default_rng(3)
    Ps = []
    for n in (3, 3, 2):
        G = rng.standard_normal((n, n))
        Ps.append(G @ G.T + np.eye(n))
    beta = np.array([1.0, 2.5, 0.3])
    Pb = block_diag_weighted(Ps, beta)
    assert Pb.shape == (8, 8)
    idx = [slice(0, 3), slice(3, 6), slice(6, 8)]
    for i in range(3):
        for j in range(3):
            blk = Pb[idx[i], idx[j]]
            if i == j:
                assert np.array_equal(blk, beta[i] * Ps[i])
            else:
                assert not blk.any()
    with pytest.raises(DesignError, match="positive"):
        block_diag_weighted(Ps, [1.0, 0.0, 1.0])
    with pytest.raises(DesignError, match="entries"):
        block_diag_weighted(Ps, [1.0, 1.0])


def test_check_helpers_exposed():
    lam = lyapunov.check_hurwitz(np.diag([-1.0, -2.0]))
    assert np.allclose(np.sort(lam.real), [-2.0, -1.0])
    Qs = lyapunov.check_spd(np.array([[2.0, 1.0], [1.0 + 1e-14, 2.0]]))
    assert np.array_equal(Qs, Qs.T)
