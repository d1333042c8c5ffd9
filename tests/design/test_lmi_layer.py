"""The sector form 'layer' of the LMI certificate (manipctl.design.lmi): a robust law certified inside its
boundary layer, where the Corless-Leitmann term is the linear -g_i s_i.

The certificate rests on one property of the compiled controller: for |s_i| <= min_k r0_i(t_k) / g_i the
sampling-aware term is exactly -g_i s_i, so the law is u = uff - (K + G_s S) x~. It is checked here against
the controller kernel the simulator runs, for both surface variants, with the half-width the certificate
computes; and just outside that half-width for the smallest r0 the law is not that linear law any more.
"""

from __future__ import annotations

import numpy as np
import pytest

from manipctl.design.api import design_for_robot
from manipctl.design.lmi import layer_check, layer_floor, layer_halfwidth, theta_vertices
from manipctl.design.options import DesignOptions
from manipctl.simulation.controllers import control_law
from manipctl.trajectory import septic

T = 2e-3


@pytest.fixture(scope="module", params=["cl81", "leitmann81"])
def local_design(request):
    traj = septic([0.0, -0.3, 0.2], [0.4, 0.3, -0.3], 1.0)
    opts = DesignOptions(controller="local", feedforward=True, feedforward_model="inverse-dynamics",
                         control_period_s=T, bounds="ratio", error_scaling=100.0, boundary_layer="sampled",
                         surface=request.param)
    return design_for_robot("puma3", opts, traj, payload_range=(0.0, 2.5), samples=2000).design


def _law(ca, k, xt):
    n = ca.n
    u, fl = np.empty(n), np.empty(n)
    control_law(ca.kind, *ca.kernel_args(), k, xt, np.zeros(3 * n), np.zeros(n), u, fl)
    return u, fl


def test_inside_the_layer_the_compiled_law_is_the_linear_high_gain_law(local_design):
    d = local_design
    tk = np.arange(0.0, 1.5, T)
    ca = d.controller_arrays(tk)
    g = np.asarray(d.layer_gain, float)
    S = np.asarray(d.S_rows, float)
    hw = layer_halfwidth(ca.r0, g)
    assert np.all(hw > 0) and np.all(layer_floor(ca.r0, g) > 1e-12)
    K1 = np.asarray(d.K_full, float) + g[:, None] * S
    rng = np.random.default_rng(7)
    n = ca.n
    for _ in range(200):
        k = int(rng.integers(0, len(tk)))
        xt = rng.normal(size=3 * n) * np.tile([1e-3, 1e-2, 1.0], n)
        s = S @ xt
        xt *= rng.uniform(0.0, 0.999) * np.min(hw / np.abs(s))  # every |s_i| inside the half-width
        u, fl = _law(ca, k, xt)
        want = ca.uff[k] - K1 @ xt
        assert np.all(fl == 0.0)
        np.testing.assert_allclose(u, want, rtol=0, atol=1e-9 * (1.0 + np.abs(want).max()))
    # at the sample of the smallest r0, with an error along s beyond the layer, the term saturates
    i = 0
    k = int(np.argmin(ca.r0[:, i]))
    xt = np.zeros(3 * n)
    xt[3 * i] = 1.0
    xt *= 3.0 * hw[i] / abs(S[i] @ xt)  # |s_i| = 3 x the half-width; xi grows rho only slightly here
    u, fl = _law(ca, k, xt)
    assert fl[i] == 1.0 and abs(u[i] - (ca.uff[k] - K1 @ xt)[i]) > 1e-3


def test_layer_check_is_the_support_function_of_the_ellipsoid():
    P = np.diag([4.0, 9.0, 1.0, 16.0, 25.0, 1.0])
    S = np.array([[1.0, 1.0, 0.0, 0.0, 0.0, 0.0], [0.0, 0.0, 0.0, 3.0, 0.0, 0.0]])
    ext_want = np.array([np.sqrt(1 / 4 + 1 / 9), 3.0 / 4.0])  # max |S_i x| on x^T P x <= 1
    ok, why, ext = layer_check(np.linalg.inv(P), S, ext_want * 1.001)
    assert ok and why == ""
    np.testing.assert_allclose(ext, ext_want, rtol=1e-14)
    ok, why, _ = layer_check(np.linalg.inv(P), S, np.array([1.0, 0.7]))
    assert not ok and "joint 2" in why and "boundary layer" in why
    r0 = np.array([[2.0, 5.0], [1.0, 6.0], [3.0, 4.0]])
    np.testing.assert_allclose(layer_halfwidth(r0, np.array([10.0, 2.0])), [0.1, 2.0])
    np.testing.assert_allclose(layer_floor(r0, np.array([10.0, 2.0])), [0.1, 2.0])  # min(r0^2/g, r0/g)
    assert np.array_equal(theta_vertices(3, True, "layer"), np.ones((1, 3)))
    assert theta_vertices(3, True).shape == (8, 3) and np.array_equal(theta_vertices(3, False, "layer"),
                                                                      np.zeros((1, 3)))


def test_layer_period_lowers_the_layer_gain_by_its_ratio(local_design):
    from manipctl.errors import ConfigError

    opts = local_design.options
    d3 = design_for_robot("puma3", opts.with_changes(layer_period_s=3 * T), local_design.trajectory,
                          payload_range=(0.0, 2.5), samples=2000).design
    np.testing.assert_allclose(np.asarray(d3.layer_gain), np.asarray(local_design.layer_gain) / 3.0, rtol=1e-12)
    assert np.array_equal(np.asarray(d3.K_full), np.asarray(local_design.K_full))
    assert d3.options.to_dict()["layer_period_s"] == 3 * T and "layer_period_s" not in opts.to_dict()
    with pytest.raises(ConfigError, match="layer_period_s: must be finite and >= the control period"):
        opts.with_changes(layer_period_s=0.5 * T)
    with pytest.raises(ConfigError, match="needs boundary_layer='sampled'"):
        opts.with_changes(boundary_layer="constant", layer_period_s=3 * T)
