"""Lane-blocked batches (manipctl.simulation.lanes): the plant vectorised across LANES scenarios.

The lane path must simulate the same closed loops as the one-scenario-per-thread path (which equals
single runs bit for bit, tests/simulation/test_batch.py): statuses, divergence ticks and sample counts
exactly, metrics to round-off. Round-off only, because the lane kernel evaluates sin/cos with its own
branch-free kernel (within a few ulp of libm) and LLVM forms fused multiply-adds differently in vector
code: ~1e-16 relative per dynamics call. LANE_RTOL bounds what the closed loop makes of that over a
run (measured: below 1e-11 on these scenarios), except on a run that itself amplifies round-off: the
centralized law with a constant layer against an 8 V supply turns a 1-ulp change of the payload into a
1e-8 relative change of its metrics. Such a run is held to its own conditioning instead
(:func:`_assert_close_or_ill_conditioned`), measured in the same test.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from simulation_support import LANE_ATOL, LANE_RTOL, LinearDesign, metric_values

from manipctl.design import design
from manipctl.design.options import DesignOptions
from manipctl.dynamics.codegen import LANES, dynamics_kernels
from manipctl.dynamics.params import rigid_body_params
from manipctl.errors import ConfigError
from manipctl.simulation import ParameterScale, Scenario, simulate_batch
from manipctl.simulation.plant import motor_table
from manipctl.trajectory import thesis_move


def _assert_same_run(a, b):
    """The same closed loop: status, sample count and divergence tick exactly."""
    assert a["status"] == b["status"], (a["message"], b["message"])
    assert a["n_samples"] == b["n_samples"] and a["diverged_at"] == b["diverged_at"]


def _assert_close(a, b):
    _assert_same_run(a, b)
    np.testing.assert_allclose(metric_values(a), metric_values(b), rtol=LANE_RTOL, atol=LANE_ATOL, equal_nan=True)


#: A lane run may differ from the per-scenario run by at most this many times what a 1-ulp change of the
#: payload does to the per-scenario run (the run's own sensitivity to round-off).
ROUNDOFF_FACTOR = 10.0


def _assert_close_or_ill_conditioned(model, design_, scenario, a, b):
    """:func:`_assert_close`, or, where the metrics differ by more than LANE_RTOL, the same statuses and ticks
    and metrics within ROUNDOFF_FACTOR x the change that a 1-ulp larger payload makes in the per-scenario
    path; that change must itself exceed LANE_RTOL / ROUNDOFF_FACTOR (a well-conditioned run gets no
    allowance)."""
    _assert_same_run(a, b)
    va, vb = metric_values(a), metric_values(b)
    if np.allclose(va, vb, rtol=LANE_RTOL, atol=LANE_ATOL, equal_nan=True):
        return
    (c,) = simulate_batch(model, design_, [scenario.with_(payload=float(np.nextafter(scenario.payload, np.inf)))],
                          lanes=False)
    vc = metric_values(c)
    sensitivity = float(np.nanmax(np.abs(vc - vb) / np.maximum(np.abs(vb), LANE_ATOL)))
    assert sensitivity > LANE_RTOL / ROUNDOFF_FACTOR, f"a well-conditioned run (sensitivity {sensitivity:.1e}) differs"
    np.testing.assert_allclose(va, vb, rtol=ROUNDOFF_FACTOR * sensitivity, atol=LANE_ATOL, equal_nan=True)


def _assert_same(a, b):
    assert a["status"] == b["status"] and a["n_samples"] == b["n_samples"] and a["message"] == b["message"]
    np.testing.assert_array_equal(metric_values(a), metric_values(b))


@pytest.fixture(scope="module")
def designs(puma3_decomposition):
    """One design of every kind the simulator knows (all have a lane form), and the variants of the
    hierarchical and centralized laws: HIER1 sending rho only (coord_mode 1) and the centralized law
    with a constant boundary layer (whose runs diverge at different ticks)."""
    traj = thesis_move(3)
    base = dict(bounds="ratio", error_scaling=100.0, boundary_layer="sampled")
    out = {}
    for kind, law, opts in (("linear", "linear", {}), ("pd", "pd", {}), ("local", "local", base),
                            ("global", "global", base), ("hier1", "hier1", base), ("hier2", "hier2", base),
                            ("hier1_rho", "hier1", dict(base, coordinator_sends="rho")),
                            ("centralized", "centralized", base), ("centralized_const", "centralized", {})):
        out[kind] = design(puma3_decomposition[1], DesignOptions(controller=law, **opts), traj)
    return out


def _scenarios(duration=0.6):
    rng = np.random.default_rng(11)
    scs = []
    for j in range(2 * LANES + 5):  # two full blocks and a padded one
        scs.append(Scenario(payload=float(rng.uniform(0, 20)), duration=duration,
                            parameter_scale=ParameterScale(link_mass=tuple(rng.uniform(0.9, 1.1, 3)),
                                                           resistance=float(rng.uniform(0.95, 1.05)))))
    # the sensor and actuator features, each in some lanes
    scs[1] = scs[1].with_(noise_q=1e-4, noise_qd=1e-3, noise_qdd=0.05, seed=3)
    scs[2] = scs[2].with_(quantization=2e-5)
    scs[3] = scs[3].with_(delay=True)
    scs[4] = scs[4].with_(voltage_limit=8.0)
    scs[5] = scs[5].with_(payload_change=(0.3, 19.0))
    scs[6] = scs[6].with_(payload=20.0, current_limit=(10.0, 4.5, 10.0))  # the shoulder's drive saturates
    scs[LANES + 2] = scs[LANES + 2].with_(payload_change=(0.1, 0.0), noise_q=5e-5, seed=9)
    return scs


ALL_LAWS = ["linear", "pd", "local", "global", "hier1", "hier1_rho", "hier2", "centralized", "centralized_const"]


@pytest.mark.parametrize("kind", ALL_LAWS)
def test_lanes_equal_the_per_scenario_path(puma3, designs, kind):
    scs = _scenarios()
    lanes = simulate_batch(puma3, designs[kind], scs, lanes=True)
    ref = simulate_batch(puma3, designs[kind], scs, lanes=False)
    assert len(lanes) == len(scs)
    for sc, a, b in zip(scs, lanes, ref):
        _assert_close_or_ill_conditioned(puma3, designs[kind], sc, a, b)
    # the features really act in their lanes: saturation at 8 V, and nowhere without a limit
    assert max(lanes[4]["frac_saturated"]) > 0.0
    assert max(lanes[0]["frac_saturated"]) == 0.0
    # and the current limit in its lane only
    assert lanes[6]["current_limit_exceeded"] is True and lanes[6]["peak_current"][1] == 4.5
    assert lanes[0]["current_limit_exceeded"] is False
    if kind in ("local", "global", "hier2"):  # the robust terms act outside their layers (in 0.6 s)
        assert any(max(r["time_outside"]) > 0.0 for r in lanes)


def test_lanes_with_substeps_and_divergence(puma3, designs, puma_design):
    """ratio > 1 (0.1 ms steps, 1 ms control), and runs that diverge at different ticks in one block."""
    scs = [Scenario(payload=p, duration=0.4, step=1e-4, control_period=1e-3) for p in (0.0, 7.0, 20.0)]
    for a, b in zip(simulate_batch(puma3, designs["local"], scs, lanes=True),
                    simulate_batch(puma3, designs["local"], scs, lanes=False)):
        _assert_close(a, b)
    bad = LinearDesign(K_blocks=-0.3 * puma_design.K_blocks)
    scs = [Scenario(payload=p, duration=1.0, divergence_error=e) for p, e in ((0.0, 1.0), (20.0, 0.5), (5.0, 0.2))]
    rows = simulate_batch(puma3, bad, scs, lanes=True)
    ref = simulate_batch(puma3, bad, scs, lanes=False)
    assert all(r["status"] == "diverged" for r in rows)
    assert len({r["diverged_at"] for r in rows}) == 3
    for a, b in zip(rows, ref):
        _assert_close(a, b)
        assert a["message"] == b["message"]


@pytest.mark.parametrize("kind", ["local", "hier2", "centralized"])
def test_a_scenario_gets_the_same_bits_in_any_lane_block_or_thread_count(puma3, designs, kind):
    import numba

    scs = _scenarios(duration=0.3)
    rows = simulate_batch(puma3, designs[kind], scs, lanes=True)
    perm = np.random.default_rng(5).permutation(len(scs))
    shuffled = simulate_batch(puma3, designs[kind], [scs[j] for j in perm], lanes=True)
    for j, row in zip(perm, shuffled):
        _assert_same(row, rows[j])
    serial = simulate_batch(puma3, designs[kind], scs, lanes=True, parallel=False)
    for a, b in zip(rows, serial):
        _assert_same(a, b)
    alone = simulate_batch(puma3, designs[kind], scs[7:8], lanes=True)  # a block of padding
    _assert_same(alone[0], rows[7])
    threads = numba.get_num_threads()
    try:
        numba.set_num_threads(1)
        one = simulate_batch(puma3, designs[kind], scs, lanes=True)
    finally:
        numba.set_num_threads(threads)
    for a, b in zip(rows, one):
        _assert_same(a, b)


@pytest.mark.parametrize("kind", ["hier1", "hier2", "centralized"])
def test_every_law_runs_in_lanes_by_default(puma3, designs, kind):
    """The hierarchical and centralized laws have a lane form: the default batch runs them in lanes (the
    same bits as lanes=True), round-off close to the per-scenario path and to single runs."""
    from manipctl.results.metrics import compute_metrics
    from manipctl.simulation import simulate

    scs = _scenarios(duration=0.3)[:5]
    rows = simulate_batch(puma3, designs[kind], scs)
    for a, b in zip(rows, simulate_batch(puma3, designs[kind], scs, lanes=True)):
        _assert_same(a, b)
    for a, b in zip(rows, simulate_batch(puma3, designs[kind], scs, lanes=False)):
        _assert_close(a, b)
    single = compute_metrics(simulate(puma3, designs[kind], scs[1]))
    _assert_close(rows[1], {**single, "message": "", "diverged_at": None})


def test_lanes_refused_where_they_cannot_run(puma3, designs):
    with pytest.raises(ConfigError, match="lanes"):
        simulate_batch(puma3, designs["local"], [Scenario(duration=0.1, perturbation=0.5)], lanes=True)
    with pytest.raises(ConfigError, match="lanes"):
        simulate_batch(puma3, designs["local"], [Scenario(duration=0.1)], lanes=True, dynamics="recursive")
    # the default picks the per-scenario path for them, and both agree with lanes=False
    rows = simulate_batch(puma3, designs["local"], [Scenario(duration=0.1, perturbation=0.5)])
    _assert_same(rows[0], simulate_batch(puma3, designs["local"], [Scenario(duration=0.1, perturbation=0.5)],
                                         lanes=False)[0])


def test_accel_lanes_matches_the_scalar_kernel(puma3):
    params = rigid_body_params(puma3.robot, 7.0)
    kern = dynamics_kernels(params)
    rng = np.random.default_rng(2)
    P = np.tile(kern.pack(params), (LANES, 1)) * rng.uniform(0.9, 1.1, (LANES, 1))
    mot = np.tile(motor_table(puma3.motors).ravel(), (LANES, 1))
    x = rng.uniform(-3.0, 3.0, (LANES, 9))
    ok, qdd = kern.acceleration_lanes(P, mot, x)
    assert ok.all()
    for l in range(LANES):
        ok1, ref = kern.acceleration(P[l], mot[l].reshape(8, 3), x[l])
        assert ok1
        np.testing.assert_allclose(qdd[l], ref, rtol=1e-12, atol=1e-12 * np.abs(ref).max())
    # a lane whose H is not positive definite is flagged, the others are not disturbed
    mot_bad = mot.copy()
    mot_bad[3, 0] = -1e3  # J_r of joint 1 (row 0 of the table) hugely negative in lane 3
    ok2, qdd2 = kern.acceleration_lanes(P, mot_bad, x)
    assert not ok2[3] and ok2[np.arange(LANES) != 3].all()
    np.testing.assert_array_equal(np.delete(qdd2, 3, axis=0), np.delete(qdd, 3, axis=0))


def test_lane_sine_is_within_a_few_ulp_of_libm(puma3):
    """The branch-free sin/cos of the lane kernel (Cody-Waite reduction + Taylor polynomials)."""
    import sys

    kern = dynamics_kernels(rigid_body_params(puma3.robot, 0.0))
    sincos = sys.modules[kern.source_path.stem]._sincos_lanes
    rng = np.random.default_rng(0)
    xs = np.concatenate([rng.uniform(-1e4, 1e4, 4000), rng.uniform(-4, 4, 4000), [0.0, math.pi / 4, -math.pi / 2]])
    s = np.array([sincos(float(v))[0] for v in xs])
    c = np.array([sincos(float(v))[1] for v in xs])
    # absolute error against libm in units of 2^-52 (the ulp of 1): reduction error grows with |x| / 2^20
    assert np.max(np.abs(s - np.sin(xs))) <= 4 * 2.0 ** -52
    assert np.max(np.abs(c - np.cos(xs))) <= 4 * 2.0 ** -52
    assert sincos(0.0) == (0.0, 1.0)


@pytest.mark.parametrize("robot", ["planar2", "puma560"])
def test_lanes_equal_the_per_scenario_path_for_other_joint_counts(robot):
    """N = 2 and N = 6: the gain sums take up to three joints' error rows per pass (one partial pass for
    N = 2, two full ones for N = 6), the other lane statements one row per joint."""
    from manipctl.design import design_for_robot

    b = design_for_robot(robot, DesignOptions(controller="local", bounds="ratio", error_scaling=100.0,
                                              boundary_layer="sampled"), samples=1500, polish=False)
    n = b.model.n
    rng = np.random.default_rng(3)
    lo, hi = b.model.robot.payload.mass_range
    scs = [Scenario(payload=float(rng.uniform(lo, hi)), duration=0.3,
                    parameter_scale=ParameterScale(link_mass=tuple(rng.uniform(0.9, 1.1, n))))
           for _ in range(LANES + 3)]
    scs[1] = scs[1].with_(noise_q=1e-4, seed=4)
    scs[2] = scs[2].with_(voltage_limit=5.0)
    traj = b.design.trajectory
    lanes = simulate_batch(b.model, b.design, scs, traj, lanes=True)
    ref = simulate_batch(b.model, b.design, scs, traj, lanes=False)
    for a, r in zip(lanes, ref):
        _assert_close(a, r)
    assert any(max(r["time_outside"]) > 0.0 for r in lanes)  # the robust term acts outside its layer
    assert max(lanes[2]["frac_saturated"]) > 0.0
