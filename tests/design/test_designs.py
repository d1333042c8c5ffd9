"""Designs on catalog robots: poles, Lyapunov pairs, the soundness of rho (the designs' own inequalities),
the certificates of methods §13, and the eta trends of Tables 5-1 / 5-2."""

from __future__ import annotations

import numpy as np
import pytest

from manipctl.design import DesignOptions, design
from manipctl.design.certificate import max_norm_on_ellipsoid
from manipctl.design.lyapunov import block_diag_weighted, lyapunov_residual
from manipctl.errors import ConfigError, DesignError

TUNED = dict(bounds="ratio", error_scaling=100.0, boundary_layer="sampled")


def test_pole_placement_and_lyapunov_pairs(puma3_decomposition):
    _, dec, traj = puma3_decomposition
    d = design(dec, "local", traj, error_scaling=20.0)
    for s in d.subsystems:
        np.testing.assert_allclose(np.sort(s.closed_loop_poles.real), [-250, -150, -20], rtol=1e-9)
        Acl = s.A_nominal - np.array([[0], [0], [s.b_nominal]]) @ s.K[None, :]
        S = np.diag([1.0, 1 / 20.0, 1 / 400.0])
        assert lyapunov_residual(S @ Acl @ np.linalg.inv(S), s.P_scaled, s.Q_scaled) < 1e-10
        assert np.linalg.eigvalsh(s.P_scaled).min() > 0
        # the original-unit P solves the same equation with Q = q S^T S
        assert lyapunov_residual(Acl, s.P, S.T @ s.Q_scaled @ S) < 1e-8
        assert np.all(s.K > 0)  # methods §4.1 pole rule: all-positive gains
        assert s.worst_true_pole_real < -10  # every sampled true decoupled loop is stable


def _random_admissible(model, d, dec, rng, t):
    """A random state in the region near the desired one, a random payload, and controls u_j that obey the
    law's structure u_j = -K_j xt_j + f uff_j + phi_j with |phi_j| <= rho_j."""
    n = dec.n
    s = d.trajectory.evaluate(np.array([t]))
    xd = np.stack([s.q[0], s.qd[0], s.qdd[0]], axis=1)
    xt = rng.uniform(-1, 1, (n, 3)) * [0.02, 0.1, 0.3]
    x = np.clip(xd + xt, np.stack([dec.region.q[:, 0], dec.region.qd[:, 0], dec.region.qdd[:, 0]], 1),
                np.stack([dec.region.q[:, 1], dec.region.qd[:, 1], dec.region.qdd[:, 1]], 1))
    xt = x - xd
    payload = rng.uniform(*dec.region.payload)
    return x, xd, xt, s.qddd[0], payload


@pytest.mark.parametrize("controller", ["local", "global"])
@pytest.mark.parametrize("fixture, opts", [
    ("puma3hd_decomposition", TUNED),
    ("puma3hd_decomposition", dict(bounds="element", feedforward=True)),
    ("puma3hd_decomposition", dict(bounds="ratio", error_scaling=20.0, surface="leitmann81")),
])
def test_rho_bounds_the_true_lumped_uncertainty(controller, fixture, opts, request):
    """|e'_i| <= rho_i (+ sum_j zeta_ij ||xi_j|| for local) at random admissible states (methods §4.2, §5)."""
    model, dec, traj = request.getfixturevalue(fixture)
    d = design(dec, controller, traj, **opts)
    c = dec.constants(d.options.bounds)
    n = dec.n
    rng = np.random.default_rng(17)
    f = 1.0 if d.options.feedforward else 0.0
    zeta = np.array(d.extra["zeta"]) if controller == "local" else np.zeros((n, n))
    worst = 0.0
    for _ in range(300):
        t = rng.uniform(0.0, 3.0)
        x, xd, xt, jerk, payload = _random_admissible(model, d, dec, rng, t)
        sch = d.schedules(np.array([t]))
        xi = np.linalg.norm(d.sigma * xt, axis=1)
        rho = sch["r0"][0] + d.G @ xi
        phi = rng.uniform(-1, 1, n) * rho
        uff = sch["uff_nominal"][0]
        u = -np.sum(np.array([s.K for s in d.subsystems]) * xt, axis=1) + f * uff + phi
        qddd = model.rhs_b(x.ravel(), u, payload)[2::3]
        e = (qddd - jerk - np.sum(c.a_nominal * xt, axis=1) - c.b_nominal * u) / c.b_nominal + f * uff
        bound = rho + zeta @ xi
        assert np.all(np.abs(e) <= bound + 1e-9), (np.abs(e), bound)
        worst = max(worst, float(np.max(np.abs(e) / bound)))
    assert worst > 0.02  # the bound is not vacuous by orders of magnitude everywhere


def test_literal_method_fails_on_puma3(puma3_decomposition):
    """methods §13.2: element bounds, Q = I, thesis eps: lambda_min(W_L) hugely negative, the M-matrix test fails."""
    _, dec, traj = puma3_decomposition
    d = design(dec, "local", traj, error_scaling=None)
    c = d.certificate
    assert c.holds is False
    assert c.test_matrix_min_eig < -1e3
    assert c.rho_system_ok is False
    assert c.comparison_m_matrix is False
    assert any("NOT met" in n for n in c.notes)
    h2 = design(dec, "hier2", traj, error_scaling=None)
    assert h2.certificate.holds is False and h2.certificate.test_matrix_min_eig < -1e3
    # with the default error scaling (omega_c = 20) it still fails, by a smaller margin
    scaled = design(dec, "local", traj)
    assert scaled.options.error_scaling == 20.0
    assert scaled.certificate.holds is False and scaled.certificate.test_matrix_min_eig < 0


@pytest.mark.parametrize("controller", ["local", "hier2"])
def test_certificate_holds_on_puma3hd_with_ratio_bounds(puma3hd_decomposition, controller):
    """methods §13.5: lambda_min(W_L) = 0.178 (omega_c 20) / 0.248 (omega_c 100); lambda_min(W_H2) ~ 0.97."""
    _, dec, traj = puma3hd_decomposition
    for w, lo, hi in ((20.0, 0.1, 0.3), (100.0, 0.15, 0.35)):
        d = design(dec, controller, traj, bounds="ratio", error_scaling=w)
        c = d.certificate
        assert c.holds is True
        if controller == "local":
            assert lo < c.test_matrix_min_eig < hi
        else:
            assert 0.9 < c.test_matrix_min_eig < 1.0
        assert np.isfinite(c.eta) and c.eta > 0
    tuned = design(dec, controller, traj, **TUNED)
    assert tuned.certificate.holds is True
    assert tuned.certificate.eta < 0.1  # the sampling-aware layer gives a meaningful (mrad-scale) ball


def test_closed_form_eta_equals_direct_maximisation(puma3hd_decomposition):
    _, dec, traj = puma3hd_decomposition
    d = design(dec, "global", traj, bounds="ratio", error_scaling=20.0)
    c = d.certificate
    P_beta = block_diag_weighted([s.P_scaled for s in d.subsystems], [s.beta for s in d.subsystems])
    assert max_norm_on_ellipsoid(P_beta, c.kappa) == pytest.approx(c.eta, rel=1e-6)


def test_eta_grows_with_eps_and_falls_with_q(puma3hd_decomposition):
    _, dec, traj = puma3hd_decomposition
    base = dict(bounds="ratio", error_scaling=20.0)
    e_small = design(dec, "global", traj, eps=(0.2, 0.15, 0.5), **base).certificate.eta
    e_big = design(dec, "global", traj, eps=(0.6, 0.3, 0.7), **base).certificate.eta
    assert e_small < e_big
    assert e_big / e_small == pytest.approx(np.sqrt(1.6 / 0.85), rel=1e-9)  # eta ~ sqrt(sum eps), beta = 1
    q1 = design(dec, "global", traj, q_scale=1.0, **base).certificate.eta
    q2 = design(dec, "global", traj, q_scale=2.0, **base).certificate.eta
    assert q2 == pytest.approx(q1 / np.sqrt(2.0), rel=1e-9)
    loc_small = design(dec, "local", traj, eps=(0.2, 0.15, 0.5), **base).certificate.eta
    loc_big = design(dec, "local", traj, eps=(0.6, 0.3, 0.7), **base).certificate.eta
    assert loc_small < loc_big


def test_centralized_kappa_below_one_on_puma3(puma3_decomposition):
    """methods §13.4: kappa = 0.93 with a minimax nominal; 1.22 > 1 with the element-midpoint nominal."""
    _, dec, traj = puma3_decomposition
    d = design(dec, "centralized", traj)
    assert d.certificate.input_gain_kappa < 1.0
    assert d.extra["central"]["kappa_midpoint"] > 1.0
    mid = design(dec, "centralized", traj, central_nominal="midpoint")
    assert mid.certificate.holds is False


def test_linear_design_has_no_certificate_and_gains_from_poles(puma3_decomposition):
    _, dec, traj = puma3_decomposition
    d = design(dec, "linear", traj)
    assert d.certificate.holds is None and d.certificate.test_matrix is None
    pd = design(dec, "pd", traj)
    assert np.all(np.array([s.K[2] for s in pd.subsystems]) == 0.0)
    lqr = design(dec, "linear", traj, linear_method="lqr")
    for s in lqr.subsystems:
        assert np.all(s.closed_loop_poles.real < 0)


def test_hierarchical_coordinator_period_is_a_parameter(puma3hd_decomposition):
    _, dec, traj = puma3hd_decomposition
    d = design(dec, "hier1", traj, coordinator_period_s=0.05, **TUNED)
    assert d.coordinator_period_s == 0.05
    fast = design(dec, "hier1", traj, coordinator_period_s=0.01, **TUNED)
    # a slower coordinator gets a proportionally smaller sampling-aware gain
    np.testing.assert_allclose(d.layer_gain_c * 5, fast.layer_gain_c, rtol=1e-12)


def test_bad_design_inputs(puma3_decomposition):
    _, dec, traj = puma3_decomposition
    with pytest.raises(ConfigError, match="eps"):
        design(dec, "local", traj, eps=(0.2, -0.1, 0.3))
    with pytest.raises(ConfigError, match="eps"):
        design(dec, "local", traj, eps=(0.2, 0.1))
    with pytest.raises(ConfigError, match="q_scale"):
        design(dec, "local", traj, q_scale=0.0)
    with pytest.raises(ConfigError, match="poles"):
        DesignOptions(controller="local", poles=(-1.0, 2.0, -3.0))
    with pytest.raises(ConfigError, match="controller"):
        DesignOptions(controller="fuzzy")
    from dataclasses import replace

    from manipctl.decomposition.bounds import Interval

    bad = replace(dec, b=Interval(np.array([-1.0, 1.0, 1.0]), dec.b.hi))
    with pytest.raises(DesignError, match="b_min <= 0"):
        design(bad, "local", traj)


def test_jerk_discontinuity_warning_only_when_the_law_reads_the_jerk(puma3hd_decomposition):
    import warnings

    from manipctl.trajectory import TrajectoryWarning, septic

    _, dec, traj = puma3hd_decomposition
    with pytest.warns(TrajectoryWarning, match="discontinuous desired jerk"):
        design(dec, "local", traj)
    with pytest.warns(TrajectoryWarning):
        design(dec, "linear", traj, feedforward=True)
    smooth = septic(np.zeros(3), np.array([1.0, 0.8, -0.8]), 2.0)
    with warnings.catch_warnings():
        warnings.simplefilter("error", TrajectoryWarning)
        design(dec, "linear", traj)
        design(dec, "local", smooth)
