"""The matched-gain linear baseline: the local law's linearisation inside its sampling-aware boundary layer."""

from __future__ import annotations

import numpy as np
import pytest

from manipctl.design import design
from manipctl.design.types import ControllerDesign
from manipctl.errors import DesignError
from manipctl.simulation import Scenario, simulate
from manipctl.simulation.controllers import LINEAR, control_law_reference

TUNED = dict(bounds="ratio", error_scaling=100.0, boundary_layer="sampled")


@pytest.fixture(scope="module")
def pair(puma3_decomposition):
    model, dec, traj = puma3_decomposition
    return model, traj, design(dec, "local", traj, **TUNED), design(dec, "matched-linear", traj, **TUNED)


def test_the_matched_gain_is_k_plus_layer_gain_times_s(pair):
    _model, _traj, local, matched = pair
    assert matched.kind == LINEAR and matched.controller == "matched-linear"
    g = np.asarray(local.layer_gain)
    assert np.all(g > 0)
    np.testing.assert_array_equal(matched.K_full, local.K_full + g[:, None] * local.S_rows)
    for i, sub in enumerate(matched.subsystems):
        np.testing.assert_array_equal(sub.K, matched.K_full[i, 3 * i:3 * i + 3])
        assert np.all(np.real(sub.closed_loop_poles) < 0)  # the nominal loop of K + g S is stable
    assert matched.certificate.holds is None  # a baseline: no robust certificate
    again = ControllerDesign.from_data(matched.to_data())
    assert again.content_hash() == matched.content_hash()


def test_inside_the_layer_the_local_law_is_the_matched_linear_law(pair):
    """At random errors inside every joint's layer the two laws' voltages agree to round-off."""
    _model, traj, local, matched = pair
    times = np.arange(0.0, 2.0, 1e-3)
    ca_l, ca_m = local.controller_arrays(times, None, traj), matched.controller_arrays(times, None, traj)
    np.testing.assert_array_equal(ca_l.uff, ca_m.uff)
    rng = np.random.default_rng(5)
    checked = 0
    for _ in range(2000):
        k = int(rng.integers(0, len(times)))
        xt = rng.normal(size=9) * np.tile([1e-3, 1e-2, 1e-1], 3) * 10 ** rng.uniform(-3, 1)
        u_l, flags = control_law_reference(ca_l, k, xt, xt, np.zeros(3))
        u_m, _ = control_law_reference(ca_m, k, xt, xt, np.zeros(3))
        if flags.any():
            continue
        checked += 1
        scale = np.abs(ca_m.K @ xt) + np.abs(ca_m.uff[k]) + 1e-12
        assert np.all(np.abs(u_l - u_m) <= 1e-9 * scale), (u_l, u_m)
    assert checked > 1500


def test_on_puma3_the_local_law_tracks_exactly_as_its_matched_linear_law(pair):
    """The documented local law on puma3 (20 kg, 1 ms, 40 V, 2.5 s): never outside its layer, so it runs as the
    matched linear law (measured: the same max errors to the bit, trajectories 7e-18 rad apart)."""
    model, traj, local, matched = pair
    sc = Scenario(payload=20.0, duration=2.5, step=2e-4, voltage_limit=40.0)
    rl, rm = simulate(model, local, sc, traj), simulate(model, matched, sc, traj)
    assert rl.status == rm.status == "ok"
    assert not np.asarray(rl["outside_layer"]).any()
    el = np.abs(np.asarray(rl["e_q"])).max(axis=0)
    em = np.abs(np.asarray(rm["e_q"])).max(axis=0)
    np.testing.assert_allclose(el, em, rtol=1e-12)
    assert float(np.abs(np.asarray(rl["q"]) - np.asarray(rm["q"])).max()) < 1e-12
    assert np.all(el < 3e-3)


def test_a_constant_boundary_layer_has_no_matched_linear_law(puma3_decomposition):
    _model, dec, traj = puma3_decomposition
    with pytest.raises(DesignError, match="boundary-layer sampled"):
        design(dec, "matched-linear", traj, bounds="ratio", error_scaling=100.0)
