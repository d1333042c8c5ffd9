"""Tests of manipctl.design.robust: the Corless-Leitmann law and its lemma (methods §4.1, 4.3, 6)."""

from __future__ import annotations

import numpy as np
import pytest

from manipctl.design.linear import (
    DEFAULT_POLES,
    closed_loop_matrix,
    companion_gain,
    scaled_weight,
)
from manipctl.design.lyapunov import solve_lyapunov
from manipctl.design.robust import (
    VARIANTS,
    cl_control,
    cl_control_vector,
    cl_lemma_bound,
    cl_lemma_value,
    cl_lemma_value_vector,
    effective_eps,
    sat,
)
from manipctl.errors import ConfigError, DesignError

A_ROW = (0.0, -1.0e4, -335.0)
B_NOM = 900.0
B_VEC = np.array([0.0, 0.0, B_NOM])

#: Round-off allowance on the lemma's upper bound: the value is a difference of O(|mu|) terms,
#: so the allowance is relative to the bound with a few ulps of slack.
LEMMA_RTOL = 1e-12

#: "Tight": the best sample reaches the bound to within this fraction. The lemma's maximiser
#: |mu| = eps/2 is hit to within +-1.5 % by ~1 % of the samples; value deficit is quadratic
#: ((1 - 2t)^2 for |mu| = t eps), so 1e-3 is reached with high margin at 2e4 samples.
TIGHT_FRAC = 1e-3

N_SAMPLES = 20_000


@pytest.fixture(scope="module")
def P_design():
    """Lyapunov matrix of the PUMA-like nominal joint, poles (-20,-150,-250), Q = S^T S (methods §12.9)."""
    K = companion_gain(A_ROW, B_NOM, DEFAULT_POLES)
    return solve_lyapunov(closed_loop_matrix(A_ROW, B_NOM, K), scaled_weight(1.0, 20.0)).P


def _samples(rng, P, b, rho, eps, variant, n):
    """States whose |mu| spans [0, 3 eps] (boundary layer and beyond) plus far-away states."""
    d = rng.standard_normal((n, 3))
    s_unit = d @ (P @ b)
    scale = rho if variant == "cl81" else 1.0
    t = rng.uniform(0.0, 3.0, n)
    t[: n // 10] = rng.uniform(3.0, 1e4, n // 10)  # far outside the layer
    x = d * (t * eps / (scale * np.abs(s_unit)))[:, None]
    return x


def test_sat():
    assert sat(0.3) == 0.3 and sat(-0.3) == -0.3
    assert sat(5.0) == 1.0 and sat(-5.0) == -1.0 and sat(0.0) == 0.0
    np.testing.assert_array_equal(sat(np.array([-2.0, -1.0, 0.5, 1.0, 3.0])),
                                  [-1.0, -1.0, 0.5, 1.0, 1.0])


@pytest.mark.parametrize("variant", VARIANTS)
def test_cl_control_piecewise_formula(P_design, variant):
    rng = np.random.default_rng(1)
    rho, eps = 7.0, 0.25
    x = _samples(rng, P_design, B_VEC, rho, eps, variant, 2000)
    phi, mu = cl_control(x, P_design, B_VEC, rho, eps, variant)
    s = x @ (P_design @ B_VEC)  # same association as the implementation (P is ill-conditioned)
    np.testing.assert_allclose(mu, (rho * s) if variant == "cl81" else s, rtol=1e-14)
    out = np.abs(mu) > eps
    np.testing.assert_allclose(phi[out], -rho * mu[out] / np.abs(mu[out]), rtol=1e-14)
    np.testing.assert_allclose(phi[~out], -rho * mu[~out] / eps, rtol=1e-14)
    assert out.any() and (~out).any()
    assert np.all(np.abs(phi) <= rho * (1 + 1e-15))
    # continuity across the layer edge
    for m in (eps * (1 - 1e-12), eps * (1 + 1e-12)):
        xs = np.array([0.0, 0.0, m / ((rho if variant == "cl81" else 1.0) * (P_design @ B_VEC)[2])])
        ph, mm = cl_control(xs, P_design, B_VEC, rho, eps, variant)
        assert isinstance(ph, float) and isinstance(mm, float)
        assert mm == pytest.approx(m, rel=1e-9)
        assert ph == pytest.approx(-rho, rel=1e-9)


def test_cl_control_batch_equals_single(P_design):
    rng = np.random.default_rng(2)
    x = rng.standard_normal((50, 3)) * 1e-3
    rho = rng.uniform(0.0, 10.0, 50)
    eps = rng.uniform(0.1, 1.0, 50)
    phi, mu = cl_control(x, P_design, B_VEC, rho, eps)
    assert phi.shape == (50,) and mu.shape == (50,)
    for k in range(50):
        p1, m1 = cl_control(x[k], P_design, B_VEC, rho[k], eps[k])
        # batch (matrix product) and single (vector product) differ only by BLAS round-off
        assert p1 == pytest.approx(phi[k], rel=1e-12, abs=1e-300)
        assert m1 == pytest.approx(mu[k], rel=1e-12, abs=1e-300)


def test_cl_control_zero_state_and_zero_rho(P_design):
    phi, mu = cl_control(np.zeros(3), P_design, B_VEC, 5.0, 0.1)
    assert phi == 0.0 and mu == 0.0
    phi, mu = cl_control(np.ones(3), P_design, B_VEC, 0.0, 0.1)
    assert phi == 0.0


@pytest.mark.parametrize("variant", VARIANTS)
@pytest.mark.parametrize("rho,eps", [(7.0, 0.25), (0.3, 0.54), (150.0, 1e-4)])
def test_cl_lemma_holds_and_is_tight(P_design, variant, rho, eps):
    rng = np.random.default_rng(12345)
    x = _samples(rng, P_design, B_VEC, rho, eps, variant, N_SAMPLES)
    # admissible uncertainties: half uniform in [-rho, rho], half at the worst extremes +-rho
    e = rng.uniform(-rho, rho, N_SAMPLES)
    e[::2] = rho * rng.choice([-1.0, 1.0], N_SAMPLES // 2)
    val = cl_lemma_value(x, P_design, B_VEC, rho, eps, e, variant)
    bound = cl_lemma_bound(rho, eps, variant)
    assert bound == (eps / 4 if variant == "cl81" else rho * eps / 4)
    assert np.max(val) <= bound * (1 + LEMMA_RTOL)
    assert np.max(val) >= bound * (1 - TIGHT_FRAC)
    # worst-case e = rho sign(s) at |mu| = eps/2 attains the bound exactly
    s_unit = (P_design @ B_VEC)[2]
    scale = rho if variant == "cl81" else 1.0
    xs = np.array([0.0, 0.0, 0.5 * eps / (scale * s_unit)])
    assert cl_lemma_value(xs, P_design, B_VEC, rho, eps, rho, variant) == pytest.approx(bound,
                                                                                       rel=1e-12)


def test_leitmann81_exceeds_cl81_bound_when_rho_gt_1(P_design):
    # The variants differ: with rho > 1 the Leitmann-1981 surface reaches rho eps/4 > eps/4.
    rho, eps = 5.0, 0.2
    xs = np.array([0.0, 0.0, 0.5 * eps / (P_design @ B_VEC)[2]])
    v = cl_lemma_value(xs, P_design, B_VEC, rho, eps, rho, "leitmann81")
    assert v == pytest.approx(rho * eps / 4, rel=1e-12)
    assert v > 4.0 * cl_lemma_bound(rho, eps, "cl81")


def test_cl_lemma_random_P_and_b():
    rng = np.random.default_rng(99)
    for _ in range(20):
        G = rng.standard_normal((3, 3))
        P = G @ G.T + 0.01 * np.eye(3)
        b = rng.standard_normal(3)
        rho, eps = rng.uniform(0.1, 50.0), rng.uniform(1e-3, 1.0)
        x = _samples(rng, P, b, rho, eps, "cl81", 2000)
        e = rng.uniform(-rho, rho, 2000)
        assert np.max(cl_lemma_value(x, P, b, rho, eps, e)) <= eps / 4 * (1 + LEMMA_RTOL)


def test_inadmissible_e_can_violate_lemma(P_design):
    # the lemma needs |e| <= rho: far outside the layer with |e| = 2 rho it fails
    rho, eps = 1.0, 0.1
    xs = np.array([0.0, 0.0, 100.0 * eps / (rho * (P_design @ B_VEC)[2])])
    assert cl_lemma_value(xs, P_design, B_VEC, rho, eps, 2 * rho) > eps / 4


# --- vector (centralized) law ---------------------------------------------------------------
def _block_design():
    rng = np.random.default_rng(4)
    n, m = 9, 3
    G = rng.standard_normal((n, n))
    P = G @ G.T + 0.1 * np.eye(n)
    B = np.zeros((n, m))
    for i in range(m):
        B[3 * i + 2, :] = rng.uniform(-200.0, 200.0, m)
        B[3 * i + 2, i] = 900.0
    return P, B


@pytest.mark.parametrize("rho,eps", [(10.0, 0.5), (0.5, 1e-3)])
def test_vector_lemma(rho, eps):
    P, B = _block_design()
    rng = np.random.default_rng(8)
    n_s = N_SAMPLES
    d = rng.standard_normal((n_s, 9))
    s_unit = np.linalg.norm(d @ P @ B, axis=1)
    t = rng.uniform(0.0, 3.0, n_s)
    t[: n_s // 10] = rng.uniform(3.0, 1e4, n_s // 10)
    x = d * (t * eps / (rho * s_unit))[:, None]
    # admissible e: uniform in the ball ||e|| <= rho, and half at the worst case rho s/||s||
    u = rng.standard_normal((n_s, 3))
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    e = u * (rho * rng.uniform(0.0, 1.0, n_s) ** (1 / 3))[:, None]
    s = x @ P @ B
    e[::2] = rho * s[::2] / np.linalg.norm(s[::2], axis=1, keepdims=True)
    assert np.all(np.linalg.norm(e, axis=1) <= rho * (1 + 1e-15))
    val = cl_lemma_value_vector(x, P, B, rho, eps, e)
    assert val.shape == (n_s,)
    assert np.max(val) <= eps / 4 * (1 + LEMMA_RTOL)
    assert np.max(val) >= eps / 4 * (1 - TIGHT_FRAC)


def test_vector_law_formula_and_scalar_consistency(P_design):
    P, B = _block_design()
    rng = np.random.default_rng(9)
    x = rng.standard_normal((200, 9)) * 10.0 ** rng.uniform(-8.0, -3.0, (200, 1))
    rho, eps = 3.0, 0.05
    p, mu = cl_control_vector(x, P, B, rho, eps)
    np.testing.assert_allclose(mu, rho * (x @ (P @ B)), rtol=1e-13)
    nm = np.linalg.norm(mu, axis=1)
    out = nm > eps
    np.testing.assert_allclose(p[out], -rho * mu[out] / nm[out, None], rtol=1e-13)
    np.testing.assert_allclose(p[~out], -rho * mu[~out] / eps, rtol=1e-13)
    assert out.any() and (~out).any()
    # one input: the vector law is the scalar law
    xs = rng.standard_normal((100, 3)) * 1e-3
    pv, muv = cl_control_vector(xs, P_design, B_VEC.reshape(3, 1), rho, eps)
    ps, mus = cl_control(xs, P_design, B_VEC, rho, eps)
    np.testing.assert_allclose(pv[:, 0], ps, rtol=1e-14)
    np.testing.assert_allclose(muv[:, 0], mus, rtol=1e-14)


# --- inputs ------------------------------------------------------------------------------
def test_invalid_inputs(P_design):
    x = np.ones(3)
    with pytest.raises(DesignError, match="eps"):
        cl_control(x, P_design, B_VEC, 1.0, 0.0)
    with pytest.raises(DesignError, match="rho"):
        cl_control(x, P_design, B_VEC, -1.0, 0.1)
    with pytest.raises(ConfigError, match="variant"):
        cl_control(x, P_design, B_VEC, 1.0, 0.1, variant="cl82")
    with pytest.raises(DesignError, match="shape"):
        cl_control(np.ones(4), P_design, B_VEC, 1.0, 0.1)


def test_effective_eps():
    eps = np.array([0.25, 0.2, 0.54])
    np.testing.assert_array_equal(effective_eps(eps), eps)
    np.testing.assert_allclose(effective_eps(eps, "leitmann81", rho_sup=[10.0, 20.0, 5.0]),
                               [2.5, 4.0, 2.7], rtol=1e-15)
    with pytest.raises(DesignError, match="rho_sup"):
        effective_eps(eps, "leitmann81")
