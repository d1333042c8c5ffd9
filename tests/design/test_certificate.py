"""Tests of manipctl.design.certificate: test matrices, M-matrices, implicit bounds, radii."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.optimize

from manipctl.design.certificate import (
    Radius,
    comparison_matrix_local,
    coupling_matrix,
    d_vector_h2,
    is_m_matrix,
    lam_min_sym,
    m_matrix_weights,
    max_norm_on_ellipsoid,
    radius_centralized,
    radius_decoupled,
    radius_h1,
    radius_h2,
    radius_quadratic,
    solve_rho0,
    spectral_radius,
    test_matrix_global,
    test_matrix_h2,
    test_matrix_local,
)
from manipctl.design.linear import (
    DEFAULT_POLES,
    closed_loop_matrix,
    companion_gain,
    scaled_weight,
)
from manipctl.design.lyapunov import block_diag_weighted, solve_lyapunov
from manipctl.design.robust import cl_control
from manipctl.errors import DesignError

#: PUMA-like nominal rows and input gains of three joints (methods §3.3 warning, §10.3).
A_ROWS = [(0.0, -1.0e4, -335.0), (0.0, -8.0e3, -333.3), (0.0, -1.2e4, -336.0)]
B_NOMS = [900.0, 990.0, 2270.0]

#: Closed-form eta vs the direct numerical maximisation: measured agreement <= 2e-14
#: (Cholesky-whitened SLSQP); 1e-8 still rejects any wrong factor (e.g. kappa vs R).
ETA_RTOL = 1e-8

#: Exact scaling laws checked through real Lyapunov solutions, whose residual is ~1e-13;
#: the propagated relative error on eta is of that order, so 1e-9 has four decades of slack.
SCALING_RTOL = 1e-9


def _subsystems(q=1.0, omega_c=20.0, poles=DEFAULT_POLES):
    """(P_i, lam_min_Q_i, PB_norm_i, b_vec_i, A_hat_i, Q_i) of the three nominal joints."""
    out = []
    for a_row, b in zip(A_ROWS, B_NOMS):
        K = companion_gain(a_row, b, poles)
        A_hat = closed_loop_matrix(a_row, b, K)
        Q = np.eye(3) * q if omega_c is None else scaled_weight(q, omega_c)
        P = solve_lyapunov(A_hat, Q).P
        bv = np.array([0.0, 0.0, b])
        out.append((P, float(np.linalg.eigvalsh(Q)[0]), float(np.linalg.norm(P @ bv)), bv,
                    A_hat, Q))
    return out


def _W_L_loops(beta, lam, pb, zeta):
    N = len(beta)
    W = np.zeros((N, N))
    for i in range(N):
        for j in range(N):
            W[i, j] = beta[i] * lam[i] if i == j else -(beta[i] * pb[i] * zeta[i, j]
                                                       + beta[j] * pb[j] * zeta[j, i])
    return W


def _rand_zeta(rng, N, scale=1.0):
    z = rng.uniform(0.0, scale, (N, N))
    np.fill_diagonal(z, 0.0)
    return z


# --- test matrices -------------------------------------------------------------------------
def test_W_L_entries_symmetry_and_DC_identity():
    rng = np.random.default_rng(2024)
    for _ in range(100):
        N = int(rng.integers(2, 6))
        beta = rng.uniform(0.1, 3.0, N)
        lam = rng.uniform(0.1, 2.0, N)
        pb = rng.uniform(0.0, 5.0, N)
        zeta = _rand_zeta(rng, N)
        W = test_matrix_local(beta, lam, pb, zeta)
        C = comparison_matrix_local(lam, pb, zeta)
        D = np.diag(beta)
        assert np.array_equal(W, W.T)
        np.testing.assert_allclose(W, _W_L_loops(beta, lam, pb, zeta), rtol=1e-14, atol=1e-15)
        np.testing.assert_allclose(W, 0.5 * (D @ C + C.T @ D), rtol=1e-14, atol=1e-14)
        assert np.all(np.diag(C) == lam)
        off = ~np.eye(N, dtype=bool)
        np.testing.assert_allclose(C[off], (-2.0 * pb[:, None] * zeta)[off], rtol=1e-15)


def test_W_L_hand_example():
    # beta = (1, 2), lam = (3, 4), |PB| = (0.5, 0.25), zeta_12 = 2, zeta_21 = 4:
    # off-diagonal = -(1*0.5*2 + 2*0.25*4) = -3
    W = test_matrix_local([1.0, 2.0], [3.0, 4.0], [0.5, 0.25], [[0.0, 2.0], [4.0, 0.0]])
    np.testing.assert_array_equal(W, [[3.0, -3.0], [-3.0, 8.0]])


def test_zeta_validation():
    with pytest.raises(DesignError, match="zero diagonal"):
        test_matrix_local([1, 1], [1, 1], [1, 1], [[0.1, 0.0], [0.0, 0.0]])
    with pytest.raises(DesignError, match=">= 0"):
        test_matrix_local([1, 1], [1, 1], [1, 1], [[0.0, -0.1], [0.0, 0.0]])
    with pytest.raises(DesignError, match="beta"):
        test_matrix_local([1, 0], [1, 1], [1, 1], np.zeros((2, 2)))


def test_W_G():
    beta, lam = np.array([1.0, 2.0, 0.5]), np.array([0.3, 0.2, 0.1])
    np.testing.assert_array_equal(test_matrix_global(beta, lam), np.diag(beta * lam))
    rng = np.random.default_rng(1)
    pb = rng.uniform(0.1, 1.0, 3)
    zG = _rand_zeta(rng, 3, 0.01)
    S_G = coupling_matrix(beta, pb, zG)
    np.testing.assert_allclose(test_matrix_global(beta, lam, S_G),
                               test_matrix_local(beta, lam, pb, zG), rtol=1e-15)
    with pytest.raises(DesignError, match="symmetric"):
        test_matrix_global(beta, lam, np.triu(np.ones((3, 3))))


def test_W_H2_and_d():
    rng = np.random.default_rng(77)
    N = 3
    beta, lam = rng.uniform(0.5, 2.0, N), rng.uniform(0.1, 1.0, N)
    pb, db = rng.uniform(0.1, 2.0, N), rng.uniform(0.0, 0.9, N)
    g = _rand_zeta(rng, N, 0.5)
    xd = rng.uniform(0.5, 3.0, N)
    W = test_matrix_h2(beta, lam, pb, db, g)
    d = d_vector_h2(beta, pb, db, g, xd)
    for i in range(N):
        assert W[i, i] == pytest.approx(beta[i] * lam[i], rel=1e-15)
        assert d[i] == pytest.approx(
            2 * beta[i] * pb[i] * db[i] * sum(g[i, j] * xd[j] for j in range(N) if j != i),
            rel=1e-14)
        for j in range(N):
            if i != j:
                assert W[i, j] == pytest.approx(
                    -(beta[i] * pb[i] * db[i] * g[i, j] + beta[j] * pb[j] * db[j] * g[j, i]),
                    rel=1e-14)
    # scaled coordinator (methods §12.7 flag): off-diagonals vanish, d = 0
    np.testing.assert_array_equal(test_matrix_h2(beta, lam, pb, db, g, scaled=True),
                                  np.diag(beta * lam))
    np.testing.assert_array_equal(d_vector_h2(beta, pb, db, g, xd, scaled=True), np.zeros(N))
    with pytest.raises(DesignError, match="delta_bar"):
        test_matrix_h2(beta, lam, pb, [0.1, 1.0, 0.2], g)


def test_vdot_bound_of_W_L_is_exact_at_worst_case():
    """Vdot <= -z^T W_L z + 1/2 sum beta eps, with equality at a constructed worst case.

    Two nominal joints with matched interconnections e_i = e_loc_i + g_ij x_j,
    |e_loc_i| <= rho_i, zeta_ij = ||g_ij||. With Q_i = q_i I, g_12 || P_2 b_2, g_21 || P_1 b_1,
    x_i || P_i b_i at |mu_i| = eps_i/2 and e_loc_i = rho_i, every inequality in the chain
    (Rayleigh, Cauchy-Schwarz, CL lemma) is tight: a wrong factor in W_L shows.
    """
    q = np.array([1.0, 2.0])
    subs = _subsystems(omega_c=None)[:2]
    beta = np.array([1.0, 1.7])
    rho = np.array([3.0, 8.0])
    eps = np.array([0.25, 0.2])
    gam = np.array([[0.0, 0.7], [1.3, 0.0]])  # zeta_ij
    Ps, bvs, Ahs = [], [], []
    for (P, _, _, bv, A_hat, _), qi in zip(subs, q):
        P = solve_lyapunov(A_hat, qi * np.eye(3)).P
        Ps.append(P)
        bvs.append(bv)
        Ahs.append(A_hat)
    v = [P @ bv for P, bv in zip(Ps, bvs)]
    u = [vi / np.linalg.norm(vi) for vi in v]
    g = {(0, 1): gam[0, 1] * u[1], (1, 0): gam[1, 0] * u[0]}
    r = eps / (2 * rho * np.array([np.linalg.norm(vi) for vi in v]))  # |mu_i| = eps_i / 2
    x = [r[i] * u[i] for i in range(2)]
    vdot = 0.0
    for i in range(2):
        j = 1 - i
        phi, mu = cl_control(x[i], Ps[i], bvs[i], rho[i], eps[i])
        assert mu == pytest.approx(eps[i] / 2, rel=1e-12)
        e = rho[i] + g[(i, j)] @ x[j]
        xdot = Ahs[i] @ x[i] + bvs[i] * (phi + e)
        vdot += beta[i] * 2.0 * x[i] @ Ps[i] @ xdot
    W = test_matrix_local(beta, q, [np.linalg.norm(vi) for vi in v], gam)
    bound = -r @ W @ r + 0.5 * np.sum(beta * eps)
    assert vdot == pytest.approx(bound, rel=1e-9)
    # halving the coupling (a plausible slip) would under-bound Vdot at this point
    W_half = test_matrix_local(beta, q, [np.linalg.norm(vi) for vi in v], gam / 2)
    assert vdot > -r @ W_half @ r + 0.5 * np.sum(beta * eps)


def test_vdot_bound_of_W_L_random_states():
    rng = np.random.default_rng(31)
    subs = _subsystems(omega_c=20.0)
    N = 3
    beta = np.array([1.0, 0.5, 2.0])
    rho = np.array([5.0, 10.0, 10.0])
    eps = np.array([0.25, 0.2, 0.54])
    g = {(i, j): rng.standard_normal(3) * rng.uniform(0.1, 10.0)
         for i in range(N) for j in range(N) if i != j}
    zeta = np.zeros((N, N))
    for (i, j), gij in g.items():
        zeta[i, j] = np.linalg.norm(gij)
    W = test_matrix_local(beta, [s[1] for s in subs], [s[2] for s in subs], zeta)
    worst = -np.inf
    for _ in range(3000):
        scale = 10.0 ** rng.uniform(-9, -1)
        x = [rng.standard_normal(3) * scale * np.array([1.0, 20.0, 400.0]) for _ in range(N)]
        z = np.array([np.linalg.norm(xi) for xi in x])
        vdot = 0.0
        for i, (P, _, _, bv, A_hat, _) in enumerate(subs):
            phi, _ = cl_control(x[i], P, bv, rho[i], eps[i])
            e = rng.uniform(-rho[i], rho[i]) + sum(g[(i, j)] @ x[j] for j in range(N) if j != i)
            vdot += beta[i] * 2.0 * x[i] @ P @ (A_hat @ x[i] + bv * (phi + e))
        bound = -z @ W @ z + 0.5 * np.sum(beta * eps)
        worst = max(worst, (vdot - bound) / max(abs(bound), 1.0))
    assert worst <= 1e-9


# --- M-matrices ----------------------------------------------------------------------------
@pytest.mark.parametrize(
    "C,expected",
    [
        (np.array([[2.0, -1.0], [-1.0, 2.0]]), True),
        (np.array([[1.0, -2.0], [-2.0, 1.0]]), False),  # eigenvalues -1, 3
        (np.array([[1.0, 1.0], [1.0, 2.0]]), False),  # positive definite but not a Z-matrix
        (np.array([[1.0, -1.0], [-1.0, 1.0]]), False),  # singular M-matrix
        (np.array([[2.0, -1.0, 0.0], [0.0, 2.0, -1.0], [-1.0, 0.0, 2.0]]), True),  # complex eigs
        (np.array([[1.0, -1.0, 0.0], [0.0, 1.0, -1.0], [-1.0, 0.0, 1.0]]), False),  # singular
        (np.array([[1.0, -0.1], [-5.0, 1.0]]), True),  # det 0.5 > 0, strongly asymmetric
        (np.array([[-1.0, 0.0], [0.0, 2.0]]), False),
        (np.eye(3), True),
    ],
)
def test_is_m_matrix_known(C, expected):
    assert is_m_matrix(C) is expected


def test_is_m_matrix_equals_inverse_nonnegative():
    rng = np.random.default_rng(5)
    n_checked = n_m = 0
    for _ in range(2000):
        n = int(rng.integers(2, 6))
        C = -rng.uniform(0.0, 1.0, (n, n)) * (rng.uniform(size=(n, n)) < 0.7)
        np.fill_diagonal(C, rng.uniform(0.05, 3.0, n))
        lam = np.linalg.eigvals(C)
        if np.min(np.abs(lam)) < 1e-6:  # too close to singular to decide numerically
            continue
        Ci = np.linalg.inv(C)
        ref = bool(np.all(Ci >= -1e-12 * np.abs(Ci).max()))
        assert is_m_matrix(C) is ref
        n_checked += 1
        n_m += ref
    assert n_checked > 1500 and 0.1 * n_checked < n_m < 0.9 * n_checked  # both classes seen


def test_spectral_radius():
    assert spectral_radius(np.array([[0.0, 2.0], [0.5, 0.0]])) == pytest.approx(1.0, rel=1e-14)
    assert spectral_radius(np.array([[0.0, -1.0], [1.0, 0.0]])) == pytest.approx(1.0, rel=1e-14)
    assert spectral_radius(np.diag([-3.0, 2.0])) == pytest.approx(3.0, rel=1e-15)


def _lam_W_2x2(t, c, a, b):
    """lambda_min of W_L for beta = (t, 1) in the 2x2 case C = [[c1, -2a], [-2b, c2]]."""
    W = np.array([[t * c[0], -(t * a + b)], [-(t * a + b), c[1]]])
    return np.linalg.eigvalsh(W)[0]


@pytest.mark.parametrize("k", [0.5, 0.9, 0.99, 1.01, 1.1, 2.0])
def test_weights_exist_iff_m_matrix_2x2(k):
    # C = [[c1, -2a], [-2b, c2]] with 4ab = k c1 c2: an M-matrix iff k < 1. W_L(beta) > 0 for
    # beta = (t, 1) iff t c1 c2 > (t a + b)^2, best at t = b/a, i.e. iff c1 c2 > 4ab.
    c = (2.0, 0.5)
    a = 0.3
    b = k * c[0] * c[1] / (4 * a)
    lam, pb = np.array(c), np.array([1.0, 1.0])
    zeta = np.array([[0.0, a], [b, 0.0]])
    C = comparison_matrix_local(lam, pb, zeta)
    assert is_m_matrix(C) is (k < 1)
    beta = m_matrix_weights(C)
    ts = np.concatenate([np.logspace(-6, 6, 4001), [b / a]])
    best = max(_lam_W_2x2(t, c, a, b) for t in ts)
    if k < 1:
        assert beta is not None and np.all(beta > 0)
        assert lam_min_sym(test_matrix_local(beta, lam, pb, zeta)) > 0.0
        assert best > 0.0
    else:
        assert beta is None
        assert best <= 0.0


def test_weights_rescue_asymmetric_coupling_3x3():
    # An M-matrix C for which beta = 1 fails but the constructed beta certifies.
    lam = np.array([1.0, 1.0, 1.0])
    pb = np.array([1.0, 1.0, 1.0])
    zeta = np.array([[0.0, 0.02, 0.01], [1.2, 0.0, 0.03], [0.9, 1.1, 0.0]])
    C = comparison_matrix_local(lam, pb, zeta)
    assert is_m_matrix(C)
    assert lam_min_sym(test_matrix_local(np.ones(3), lam, pb, zeta)) < 0.0
    beta = m_matrix_weights(C)
    assert beta is not None and beta.sum() == pytest.approx(3.0)
    assert lam_min_sym(test_matrix_local(beta, lam, pb, zeta)) > 0.0


def test_no_weights_when_not_m_matrix_3x3():
    lam = np.array([1.0, 1.0, 1.0])
    pb = np.array([1.0, 1.0, 1.0])
    zeta = np.array([[0.0, 0.3, 0.3], [0.3, 0.0, 0.3], [0.3, 0.3, 0.0]])  # C = I - 0.6(J - I)
    C = comparison_matrix_local(lam, pb, zeta)
    assert not is_m_matrix(C)  # eigenvalue 1 - 1.2 < 0
    assert m_matrix_weights(C) is None

    def neg_lam(logb):
        beta = np.exp(logb)
        return -lam_min_sym(test_matrix_local(beta / beta.sum(), lam, pb, zeta))

    rng = np.random.default_rng(0)
    best = max(-scipy.optimize.minimize(neg_lam, rng.uniform(-3, 3, 3), method="Nelder-Mead").fun
               for _ in range(10))
    assert best <= 0.0


# --- implicit bounds ---------------------------------------------------------------------
def test_solve_rho0_equation_and_neumann_series():
    db = np.array([0.75, 0.37, 0.67])
    Bh = np.array([[0.0, 0.05, 0.1], [0.08, 0.0, 0.2], [0.02, 0.15, 0.0]])
    c0 = np.array([10.0, 20.0, 15.0])
    rho = solve_rho0(db, Bh, c0)
    assert rho is not None and np.all(rho > 0)
    D = np.diag(1 - db)
    np.testing.assert_allclose((np.eye(3) - np.linalg.solve(D, Bh)) @ rho, np.linalg.solve(D, c0),
                               rtol=1e-13)
    M = np.linalg.solve(D, Bh)
    assert spectral_radius(M) < 1
    term, acc = np.linalg.solve(D, c0), np.zeros(3)
    for _ in range(400):
        acc += term
        term = M @ term
    np.testing.assert_allclose(rho, acc, rtol=1e-12)


def test_solve_rho0_no_coupling_and_batch():
    db = np.array([0.1, 0.5])
    c = np.array([[1.0, 2.0], [3.0, 0.0], [0.0, 0.0]])  # (n_t, N)
    np.testing.assert_allclose(solve_rho0(db, np.zeros((2, 2)), c[0]), c[0] / (1 - db),
                               rtol=1e-15)
    Bh = np.array([[0.0, 0.3], [0.2, 0.0]])
    rb = solve_rho0(db, Bh, c)
    assert rb.shape == (3, 2)
    for k in range(3):
        np.testing.assert_allclose(rb[k], solve_rho0(db, Bh, c[k]), rtol=1e-14)
        np.testing.assert_allclose((np.diag(1 - db) - Bh) @ rb[k], c[k], rtol=1e-14, atol=1e-15)


def test_solve_rho0_fails_when_spectral_radius_ge_1():
    db = np.array([0.5, 0.5])
    assert solve_rho0(db, np.array([[0.0, 0.6], [0.6, 0.0]]), [1.0, 1.0]) is None  # radius 1.2
    assert solve_rho0(db, np.array([[0.0, 0.5], [0.5, 0.0]]), [1.0, 1.0]) is None  # radius 1
    assert solve_rho0(db, np.array([[0.0, 0.49], [0.49, 0.0]]), [1.0, 1.0]) is not None
    with pytest.raises(DesignError, match="delta_bar"):
        solve_rho0([1.0, 0.2], np.zeros((2, 2)), [1.0, 1.0])
    with pytest.raises(DesignError, match="zero diagonal"):
        solve_rho0([0.1, 0.2], np.eye(2) * 0.1, [1.0, 1.0])


# --- radii -------------------------------------------------------------------------------
def test_radius_quadratic_hand_example():
    W = np.diag([2.0, 3.0])
    beta, eps = np.array([1.0, 1.0]), np.array([0.2, 0.6])
    P_beta = np.diag([1.0, 4.0, 9.0])
    r = radius_quadratic(W, beta, eps, P_beta)
    assert isinstance(r, Radius) and r.holds
    assert r.R == pytest.approx(np.sqrt(0.8 / 4.0), rel=1e-15)
    assert r.kappa == pytest.approx(9.0 * 0.2, rel=1e-15)
    assert r.eta == pytest.approx(np.sqrt(0.2) * 3.0, rel=1e-15)
    assert r.lam_min_W == 2.0


def test_radius_not_holding_is_infinite():
    r = radius_quadratic(np.array([[1.0, -2.0], [-2.0, 1.0]]), [1, 1], [0.1, 0.1], np.eye(6))
    assert not r.holds and r.lam_min_W == pytest.approx(-1.0)
    assert r.R == r.kappa == r.eta == np.inf
    r2 = radius_h2(np.array([[1.0, -2.0], [-2.0, 1.0]]), [0.0, 0.0], [1, 1], [0.1, 0.1],
                   [0.1, 0.1], np.eye(6))
    assert not r2.holds and r2.eta == np.inf


@pytest.mark.parametrize("omega_c", [None, 20.0, 100.0])
def test_eta_equals_direct_maximisation(omega_c):
    subs = _subsystems(omega_c=omega_c)
    beta = np.array([1.0, 0.7, 1.6])
    P_beta = block_diag_weighted([s[0] for s in subs], beta)
    lam = np.array([s[1] for s in subs])
    W = np.diag(beta * lam)  # a valid certificate (H1-like)
    r = radius_quadratic(W, beta, [0.25, 0.2, 0.54], P_beta)
    direct = max_norm_on_ellipsoid(P_beta, r.kappa, n_starts=6, seed=1)
    assert direct == pytest.approx(r.eta, rel=ETA_RTOL)
    # kappa: every point of the sphere of radius R lies in the ellipsoid E(kappa)
    rng = np.random.default_rng(3)
    u = rng.standard_normal((2000, 9))
    u *= r.R / np.linalg.norm(u, axis=1, keepdims=True)
    assert np.max(np.einsum("ki,ij,kj->k", u, P_beta, u)) <= r.kappa * (1 + 1e-12)


def test_max_norm_on_ellipsoid_known():
    P = np.diag([4.0, 1.0, 0.25])
    assert max_norm_on_ellipsoid(P, 2.0) == pytest.approx(np.sqrt(2.0 / 0.25), rel=1e-10)
    with pytest.raises(DesignError):
        max_norm_on_ellipsoid(np.diag([1.0, -1.0]), 1.0)


def _local_certificate(q, eps, zeta, omega_c=20.0, beta=(1.0, 1.0, 1.0)):
    subs = _subsystems(q=q, omega_c=omega_c)
    beta = np.asarray(beta)
    P_beta = block_diag_weighted([s[0] for s in subs], beta)
    W = test_matrix_local(beta, [s[1] for s in subs], [s[2] for s in subs], zeta)
    return W, radius_quadratic(W, beta, eps, P_beta)


def _small_zeta(frac):
    """Coupling zeta as a fraction of lam_min(Q_i)/||P_iB_i|| at q = 1 (q-independent)."""
    subs = _subsystems(q=1.0)
    s = min(sub[1] / sub[2] for sub in subs)
    z = np.full((3, 3), frac * s)
    np.fill_diagonal(z, 0.0)
    return z


def test_eta_grows_as_sqrt_eps():
    zeta = _small_zeta(0.1)
    eps = np.array([0.25, 0.2, 0.54])
    _, r1 = _local_certificate(1.0, eps, zeta)
    assert r1.holds
    for k in (0.01, 0.5, 4.0, 100.0):
        _, rk = _local_certificate(1.0, k * eps, zeta)
        assert rk.eta / r1.eta == pytest.approx(np.sqrt(k), rel=1e-12)


@pytest.mark.parametrize("frac,holds", [(0.1, True), (2.0, False)])
def test_uniform_Q_scaling(frac, holds):
    # Q_i = q Q_i^0 -> P_i = q P_i^0 (re-solved, not scaled by hand), W_L = q W_L^0,
    # eta = eta^0 / sqrt(q); whether W_L > 0 does not depend on q (methods §4.3).
    zeta = _small_zeta(frac)
    eps = np.array([0.25, 0.2, 0.54])
    W1, r1 = _local_certificate(1.0, eps, zeta)
    assert r1.holds is holds
    for q in (0.5, 1.1, 2.0, 5.0):
        Wq, rq = _local_certificate(q, eps, zeta)
        np.testing.assert_allclose(Wq, q * W1, rtol=SCALING_RTOL, atol=0.0)
        assert rq.holds is holds
        if holds:
            assert rq.eta * np.sqrt(q) == pytest.approx(r1.eta, rel=SCALING_RTOL)
            assert rq.kappa == pytest.approx(r1.kappa, rel=SCALING_RTOL)  # kappa invariant


def test_radius_h2():
    rng = np.random.default_rng(4)
    subs = _subsystems()
    beta = np.array([1.0, 2.0, 0.5])
    P_beta = block_diag_weighted([s[0] for s in subs], beta)
    lam = np.array([s[1] for s in subs])
    pb = np.array([s[2] for s in subs])
    db = np.array([0.079, 0.020, 0.020])
    g = _rand_zeta(rng, 3, 1e-3)
    W = test_matrix_h2(beta, lam, pb, db, g)
    eps, eps_U = np.array([0.25, 0.2, 0.54]), np.array([0.1, 0.1, 0.1])
    # d = 0: same as the quadratic radius with eps + eps_U
    r0 = radius_h2(W, np.zeros(3), beta, eps, eps_U, P_beta)
    rq = radius_quadratic(W, beta, eps + eps_U, P_beta)
    assert r0.holds
    assert r0.R == pytest.approx(rq.R, rel=1e-14) and r0.eta == pytest.approx(rq.eta, rel=1e-14)
    # d > 0: R is the positive root of lam r^2 - ||d|| r - 1/2 sum beta (eps + eps_U)
    d = d_vector_h2(beta, pb, db, g, [1.5, 2.0, 1.0])
    assert np.all(d > 0)
    r = radius_h2(W, d, beta, eps, eps_U, P_beta)
    lam_w = lam_min_sym(W)
    resid = lam_w * r.R**2 - np.linalg.norm(d) * r.R - 0.5 * np.sum(beta * (eps + eps_U))
    assert abs(resid) <= 1e-10 * lam_w * r.R**2
    assert r.R > r0.R
    assert r.kappa == pytest.approx(np.linalg.eigvalsh(P_beta)[-1] * r.R**2, rel=1e-14)


def test_radius_h1_decoupled_centralized_formulas():
    subs = _subsystems()
    beta = np.array([1.0, 2.0, 0.5])
    eps = np.array([0.25, 0.2, 0.54])
    lam = np.array([s[1] for s in subs])
    P_beta = block_diag_weighted([s[0] for s in subs], beta)
    ev = np.linalg.eigvalsh(P_beta)
    r = radius_h1(beta, lam, eps, P_beta)
    ref = np.sqrt(ev[-1] / ev[0]) * np.sqrt(np.sum(beta * eps) / (2 * np.min(beta * lam)))
    assert r.holds and r.eta == pytest.approx(ref, rel=1e-13)
    for (P, lq, *_), e in zip(subs, eps):
        ev_i = np.linalg.eigvalsh(P)
        ri = radius_decoupled(P, lq, e)
        assert ri.eta == pytest.approx(np.sqrt(ev_i[-1] / ev_i[0]) * np.sqrt(e / (2 * lq)),
                                       rel=1e-13)
    rc = radius_centralized(P_beta, lam.min(), 0.3)
    assert rc.eta == pytest.approx(np.sqrt(ev[-1] / ev[0]) * np.sqrt(0.3 / (2 * lam.min())),
                                   rel=1e-13)
