"""Decomposition bounds (methods §3): containment at fresh random points, matching, the lumped uncertainty."""

from __future__ import annotations

import numpy as np
import pytest

from manipctl.decomposition.bounds import coefficients_at
from manipctl.errors import ConfigError

FRESH_POINTS = 300


def _fresh(dec, seed):
    rng = np.random.default_rng(seed)
    return dec.region.sample(rng, FRESH_POINTS)


@pytest.mark.parametrize("fixture", ["puma3_decomposition", "puma3hd_decomposition"])
def test_bounds_contain_true_coefficients_at_random_points(fixture, request):
    model, dec, _ = request.getfixturevalue(fixture)
    n = dec.n
    ii = np.arange(n)
    off = ~np.eye(n, dtype=bool)
    rbar, bbar, abar = dec.ratio_a.mid, dec.b.mid, dec.a.mid
    for z in _fresh(dec, 99):
        A3, B, g = coefficients_at(model, z)
        bd = np.diag(B)
        assert dec.a.contains(A3[ii, ii, :]).all()
        assert dec.a_inter.contains(A3 * off[:, :, None]).all()
        assert dec.b.contains(bd).all()
        assert dec.b_inter.contains(B * off).all()
        assert dec.gamma.contains(g).all()
        assert dec.ratio_a.contains(A3[ii, ii, :] / bd[:, None]).all()
        assert dec.ratio_b.contains((B / bd[:, None]) * off).all()
        assert dec.ratio_gamma.contains(g / bd).all()
        H = (A3[ii, ii, :] - abar - (bd - bbar)[:, None] * rbar) / bbar[:, None]
        assert dec.h_ratio.contains(H).all()


def test_puma3_b_ranges_match_spec_10_3(puma3_decomposition):
    """methods §10.3 [N]: b ranges [164, 1168], [629, 1355], [757, 3788] (the prototype's sampled, 5 % inflated
    bounds); ours come from a different sampling and polishing, so agree only to about 15 %."""
    _, dec, _ = puma3_decomposition
    np.testing.assert_allclose(dec.b.hi, [1168, 1355, 3788], rtol=0.15)
    assert np.all(dec.b.lo > 0)
    np.testing.assert_allclose(dec.constants().delta_bar, [0.75, 0.37, 0.67], atol=0.08)


def test_puma3hd_b_ranges_match_spec_13_5(puma3hd_decomposition):
    _, dec, _ = puma3hd_decomposition
    np.testing.assert_allclose(dec.b.lo, [215, 152, 312], rtol=0.03)
    np.testing.assert_allclose(dec.b.hi, [250, 158, 325], rtol=0.03)
    np.testing.assert_allclose(dec.constants().delta_bar, [0.079, 0.020, 0.020], atol=0.01)


def test_ratio_is_far_tighter_than_element_on_a_geared_arm(puma3_decomposition):
    """methods §3.4 warning: a^1_32 / b^1 is nearly constant (~ -K_b N) while both vary ~7x separately."""
    _, dec, _ = puma3_decomposition
    lo, hi = dec.ratio_a.lo[0, 1], dec.ratio_a.hi[0, 1]
    assert -15.6 < lo < hi < -14.4
    assert dec.a.lo[0, 1] < 4 * dec.a.hi[0, 1] < 0  # separate element bounds span a factor > 4
    c_el, c_ra = dec.constants("element"), dec.constants("ratio")
    assert np.all(c_ra.h[:, 1] < 0.2 * c_el.h[:, 1])


def test_matching_model_b_is_matched_model_a_is_not(puma3_decomposition):
    _, dec, _ = puma3_decomposition
    assert dec.matching_residual == 0.0
    assert dec.model_a_unmatched > 1.0


@pytest.mark.parametrize("mode", ["element", "ratio"])
def test_lumped_uncertainty_identity_and_bounds(puma3_decomposition, mode):
    """e_i = delta_i (u_i + w_i.x_i) + h_i.x_i + sum g_ij.x_j + sum beta_ij u_j + gamma_i/bbar_i - u_ff_i (methods §3.4)
    holds exactly with the true plant, and every true coefficient lies within its bound."""
    model, dec, _ = puma3_decomposition
    c = dec.constants(mode)
    n = dec.n
    rng = np.random.default_rng(4)
    for z in _fresh(dec, 7)[:60]:
        x = model.stack_state(z[:n], z[n:2 * n], z[2 * n:3 * n])
        m = z[-1]
        u = rng.uniform(-30, 30, n)
        xd = x.reshape(n, 3) + rng.normal(scale=[0.02, 0.1, 0.3], size=(n, 3))
        jerk = rng.normal(scale=2.0, size=n)
        qddd = model.rhs_b(x, u, m)[2::3]
        xt = x.reshape(n, 3) - xd
        e = (qddd - jerk - np.sum(c.a_nominal * xt, axis=1) - c.b_nominal * u) / c.b_nominal
        A3, B, g = coefficients_at(model, z)
        xs = x.reshape(n, 3)
        uff = (jerk - np.sum(c.a_nominal * xd, axis=1)) / c.b_nominal
        delta = (np.diag(B) - c.b_nominal) / c.b_nominal
        for i in range(n):
            if mode == "element":
                h = (A3[i, i] - c.a_nominal[i]) / c.b_nominal[i]
            else:
                h = (A3[i, i] - c.a_nominal[i] - (B[i, i] - c.b_nominal[i]) * c.w[i]) / c.b_nominal[i]
            gij = A3[i] / c.b_nominal[i]
            bij = B[i] / c.b_nominal[i]
            inter = sum(gij[j] @ xs[j] + bij[j] * u[j] for j in range(n) if j != i)
            rebuilt = delta[i] * (u[i] + c.w[i] @ xs[i]) + h @ xs[i] + inter + g[i] / c.b_nominal[i] - uff[i]
            assert rebuilt == pytest.approx(e[i], rel=1e-9, abs=1e-9)
            assert abs(delta[i]) <= c.delta_bar[i]
            assert np.all(np.abs(h) <= c.h[i] + 1e-15)
            for j in range(n):
                if j != i:
                    assert np.all(np.abs(gij[j]) <= c.g[i, j])
                    assert abs(bij[j]) <= c.beta[i, j]
            assert abs(g[i] / c.b_nominal[i]) <= c.gamma[i]


def test_bad_region_or_options(puma3_decomposition):
    from manipctl.decomposition import OperatingRegion, decompose

    model, dec, _ = puma3_decomposition
    with pytest.raises(ConfigError, match="samples"):
        decompose(model, dec.region, samples=5)
    with pytest.raises(ConfigError, match="inflation"):
        decompose(model, dec.region, inflation=-0.1)
    with pytest.raises(ConfigError, match="lower bound above upper"):
        OperatingRegion(q=np.array([[1.0, 0.0]] * 3), qd=dec.region.qd, qdd=dec.region.qdd, payload=(0, 1))
    with pytest.raises(ConfigError, match="bounds: must be one of"):
        dec.constants("both")
