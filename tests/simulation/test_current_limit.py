"""Drive current limits (manipctl.simulation.plant, "Drive current limit"): the armature current of a drive
with current limiting stays within [-I_max, I_max]; at the limit di_a/dt is clamped to zero where the circuit
pushes outward, so the motor torque is K_a I_max.

The analytic case is the one-joint arm of ``simulation_support`` (a link turning about the vertical axis:
no gravity, constant inertia H) driven by a constant voltage against its viscous friction. Without a limit
the current first rises towards U / R_a (electrical time constant L_a / R_a = 3 ms) and then falls as the
back-emf builds up. With a limit I_max small enough the current reaches I_max within the first step and
stays there: the joint then obeys H qdd = K_r I_max - B_r qd, a first-order system whose velocity tends to
qd_ss = K_r I_max / B_r (the constant friction load K_r I_max at steady state), which is below the
velocity (U - R_a I_max) / (K_b n) at which the circuit would stop pushing the current up.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from simulation_support import LinearDesign

from manipctl.errors import ConfigError
from manipctl.results.metrics import METRIC_NAMES, compute_metrics, metrics_from_series
from manipctl.simulation import Scenario, simulate, simulate_batch
from manipctl.trajectory import cycloidal

U_CONST = 24.0  # V, held for the whole run
I_MAX = 0.3  # A
DURATION = 2.0  # s: about 10 mechanical time constants H / B_r


def _constant_voltage(n_samples: int) -> LinearDesign:
    """u = U_CONST on every sample: no feedback (K = 0), a constant feed-forward schedule."""
    return LinearDesign(K_blocks=np.zeros((1, 3)), uff=np.full((n_samples, 1), U_CONST))


@pytest.fixture(scope="module")
def constant_voltage_runs(one_joint):
    traj = cycloidal([0.0], [0.0], DURATION)  # the desired motion does not enter (K = 0)
    n_s = int(round(DURATION / 1e-3)) + 1
    des = _constant_voltage(n_s)
    # the joint turns away from the (static) desired motion: no tracking-error divergence test here
    base = Scenario(payload=0.0, duration=DURATION, divergence_error=100.0)
    free = simulate(one_joint, des, base.with_(current_limit=None), traj)
    limited = simulate(one_joint, des, base.with_(current_limit=I_MAX), traj)
    return free, limited


def _joint_constants(model):
    m = model.motors
    H = float(model.total_inertia([0.0], 0.0)[0, 0])
    return H, float(m.K_r[0]), float(m.B_r[0]), float(m.resistance[0]), float(m.back_emf_joint[0])


def test_the_analytic_case_is_what_the_physics_says(one_joint):
    """The numbers the test relies on: the unlimited drive would carry far more than I_max, and the
    saturated steady state qd_ss lies below the velocity where the circuit would let go of the limit."""
    H, Kr, Br, Ra, Kbn = _joint_constants(one_joint)
    qd_ss = Kr * I_MAX / Br
    assert U_CONST / Ra > 40 * I_MAX  # the stall current the voltage asks for
    assert qd_ss < (U_CONST - Ra * I_MAX) / Kbn  # at qd_ss the circuit still pushes the current up
    assert DURATION > 9 * H / Br


def test_current_settles_exactly_at_the_limit_and_torque_at_ka_imax(one_joint, constant_voltage_runs):
    free, limited = constant_voltage_runs
    assert free.status == "ok" and limited.status == "ok"
    i_free = free["i_a"][:, 0]
    assert i_free.max() > 10 * I_MAX  # without the limit the current shoots far above it
    i = limited["i_a"][:, 0]
    assert i[0] == 0.0  # no gravity: the holding current is zero
    np.testing.assert_array_equal(i[1:], I_MAX)  # at the limit from the first sample on, exactly
    H, Kr, Br, _, _ = _joint_constants(one_joint)
    qd = limited["qd"][:, 0]
    qdd = limited["qdd"][:, 0]
    # the acceleration sensor reads H^-1 (K_r I_max - B_r qd): the torque is K_r I_max at the joint
    np.testing.assert_allclose(qdd[1:], (Kr * I_MAX - Br * qd[1:]) / H, rtol=1e-12, atol=1e-12)
    # the saturated joint is the first-order system H qdd = K_r I_max - B_r qd: from t_1 on,
    # qd(t) = qd_ss + (qd(t_1) - qd_ss) exp(-B_r (t - t_1) / H)
    t = limited.time
    qd_ss = Kr * I_MAX / Br
    expected = qd_ss + (qd[1] - qd_ss) * np.exp(-Br * (t[1:] - t[1]) / H)
    np.testing.assert_allclose(qd[1:], expected, rtol=1e-9, atol=1e-12)
    assert abs(qd[-1] - qd_ss) < 1e-4 * qd_ss  # settled at the friction load's velocity
    # the applied voltage stayed U_CONST: the drive's effective voltage R_a I_max + K_b n qd is lower
    assert np.all(limited["u"][:, 0] == U_CONST)


def test_current_metrics_of_the_analytic_case(one_joint, constant_voltage_runs):
    free, limited = constant_voltage_runs
    ka = float(one_joint.robot.joints[0].motor.torque_constant)
    m = compute_metrics(limited)
    assert m["peak_current"] == [I_MAX]
    assert m["peak_torque"] == [ka * I_MAX]  # N m at the motor shaft
    n = m["n_samples"]
    assert m["frac_current_limited"] == [(n - 1) / n]  # every sample but t = 0
    assert m["current_limit_exceeded"] is True
    assert m["units"]["peak_current"] == "A" and m["units"]["peak_torque"] == "N m"
    # the same metrics from the stored time series (the run's drive_currents attribute)
    assert metrics_from_series(limited) == m
    # no limit and no rating (the test robot has none): nothing to exceed
    mf = compute_metrics(free)
    assert mf["peak_current"] == [float(np.abs(free["i_a"][:, 0]).max())]
    assert mf["frac_current_limited"] == [0.0] and mf["current_limit_exceeded"] is False


def test_a_run_below_the_limit_is_bit_identical(puma3, puma_design):
    free = simulate(puma3, puma_design, Scenario(payload=10.0, duration=1.0))
    peak = np.array(compute_metrics(free)["peak_current"])
    assert np.all(peak > 0.1)
    lim = tuple(float(v) for v in 2.0 * peak)  # never reached, not even between samples
    limited = simulate(puma3, puma_design, Scenario(payload=10.0, duration=1.0, current_limit=lim))
    for name in ("q", "qd", "qdd", "i_a", "u", "u_cmd"):
        np.testing.assert_array_equal(limited[name], free[name], err_msg=name)
    a, b = compute_metrics(limited), compute_metrics(free)
    for name in METRIC_NAMES:
        assert a[name] == b[name], name
    assert a["current_limit_exceeded"] is False


def test_puma3_limit_binds_on_the_shoulder_and_is_reported(puma3, puma_design):
    free = simulate(puma3, puma_design, Scenario(payload=20.0, duration=1.0))
    peak = compute_metrics(free)["peak_current"]
    lim = (10.0, 0.9 * peak[1], 10.0)
    run = simulate(puma3, puma_design, Scenario(payload=20.0, duration=1.0, current_limit=lim))
    m = compute_metrics(run)
    assert np.abs(run["i_a"][:, 1]).max() == lim[1]  # reached and never passed
    assert m["peak_current"][1] == lim[1] and m["current_limit_exceeded"] is True
    assert m["frac_current_limited"][0] == 0.0 and m["frac_current_limited"][1] > 0.0
    assert not np.array_equal(run["q"], free["q"])  # the limited torque changes the motion


def _limited_scenarios():
    return [
        Scenario(payload=20.0, duration=0.6, current_limit=(10.0, 4.5, 10.0)),
        Scenario(payload=12.0, duration=0.6, current_limit=3.0, noise_q=1e-4, seed=5),
        Scenario(payload=20.0, duration=0.6, current_limit=(2.0, 4.0, 1.0), voltage_limit=20.0, delay=True),
        Scenario(payload=5.0, duration=0.6),  # no limit, in the same block
    ]


def test_batch_with_active_limits_equals_single_runs_bit_for_bit(puma3, puma_design):
    scs = _limited_scenarios()
    rows = simulate_batch(puma3, puma_design, scs, lanes=False)
    hit = 0
    for row, sc in zip(rows, scs):
        single = compute_metrics(simulate(puma3, puma_design, sc))
        for name in METRIC_NAMES:
            assert row[name] == single[name], name
        assert row["status"] == single["status"] and row["n_samples"] == single["n_samples"]
        assert row["current_limit_exceeded"] is single["current_limit_exceeded"]
        hit += row["current_limit_exceeded"]
    assert hit >= 2 and rows[-1]["current_limit_exceeded"] is False  # the limits really act


def test_lanes_with_active_limits_equal_the_per_scenario_path(puma3, puma_design):
    from manipctl.dynamics.codegen import LANES

    scs = _limited_scenarios() * ((LANES // 4) + 1)  # more than one block
    lanes = simulate_batch(puma3, puma_design, scs, lanes=True)
    ref = simulate_batch(puma3, puma_design, scs, lanes=False)
    for a, b in zip(lanes, ref):
        assert a["status"] == b["status"] and a["n_samples"] == b["n_samples"]
        assert a["current_limit_exceeded"] is b["current_limit_exceeded"]
        for name in METRIC_NAMES:
            x = np.array([np.nan if v is None else v for v in a[name]], dtype=float)
            y = np.array([np.nan if v is None else v for v in b[name]], dtype=float)
            np.testing.assert_allclose(x, y, rtol=1e-9, atol=1e-12, equal_nan=True, err_msg=name)
    assert lanes[0]["current_limit_exceeded"] is True


def test_initial_holding_current_beyond_the_limit_starts_at_the_limit(puma3, puma_design):
    """At 20 kg the shoulder's static holding current exceeds 3 A: the drive starts at its limit (and the
    arm sags)."""
    run = simulate(puma3, puma_design, Scenario(payload=20.0, duration=0.2, current_limit=3.0))
    hold = simulate(puma3, puma_design, Scenario(payload=20.0, duration=0.2))
    assert hold["i_a"][0, 1] > 3.0
    assert run["i_a"][0, 1] == 3.0
    assert np.abs(run["i_a"]).max() <= 3.0


def test_scenario_current_limit_field():
    assert Scenario().current_limit == "robot"
    assert Scenario(current_limit="none").current_limit is None
    assert Scenario(current_limit=2).current_limit == 2.0
    assert Scenario(current_limit=[1.0, 2.0, 3.0]).current_limit == (1.0, 2.0, 3.0)
    sc = Scenario(current_limit=(1.0, 2.0, 3.0))
    assert Scenario.from_dict(sc.to_dict()) == sc
    for bad, text in ((-1.0, "must be > 0"), (0.0, "must be > 0"), ("lots", "must be 'robot'"),
                      (math.inf, "must be a finite number"), (True, "must be a number or a list")):
        with pytest.raises(ConfigError, match="current_limit") as exc:
            Scenario(current_limit=bad)
        assert text in str(exc.value)


def test_current_limit_per_joint_length_and_model_b_are_refused(puma3, puma_design):
    with pytest.raises(ConfigError, match=r"scenario: current_limit: must have 3 entries"):
        simulate(puma3, puma_design, Scenario(duration=0.1, current_limit=(1.0, 2.0)))
    with pytest.raises(ConfigError, match=r"current_limit.*model-A plant.*model B"):
        simulate(puma3, puma_design, Scenario(duration=0.1, current_limit=5.0, perturbation=0.5))
    # no limit (puma3's file has no rating) with a perturbation is fine
    assert simulate(puma3, puma_design, Scenario(duration=0.1, perturbation=0.5)).status == "ok"


def test_robot_rating_is_the_default_limit(puma3, puma_design):
    """A robot file's peak_torque sets the default limit (peak_torque / torque_constant); 'none' lifts it
    and the run is then compared with the rating."""
    from dataclasses import replace

    from manipctl.dynamics.integrated import build_model

    robot = puma3.robot
    rated = robot.with_joint_changes(1, motor=replace(robot.joints[1].motor, peak_torque=0.9))
    model = build_model(rated)
    i_rated = 0.9 / 0.228
    default = simulate(model, puma_design, Scenario(payload=20.0, duration=0.3))
    assert np.abs(default["i_a"][:, 1]).max() == i_rated
    m = compute_metrics(default)
    assert m["current_limit_exceeded"] is True and m["peak_torque"][1] == 0.228 * i_rated
    lifted = simulate(model, puma_design, Scenario(payload=20.0, duration=0.3, current_limit=None))
    ml = compute_metrics(lifted)
    assert ml["peak_current"][1] > i_rated and ml["current_limit_exceeded"] is True  # above the rating
    unrated = compute_metrics(simulate(puma3, puma_design, Scenario(payload=20.0, duration=0.3)))
    assert unrated["peak_current"] == ml["peak_current"] and unrated["current_limit_exceeded"] is False
