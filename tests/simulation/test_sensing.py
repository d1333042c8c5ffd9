"""Realistic sensing (manipctl.simulation.sensing): encoders, measurement delay, per-joint estimators.

The numerics of the estimators are checked against closed forms and a direct Riccati recursion; the
runs against what they must be by construction (the encoder's grid, a run shifted by hand) and the lane
blocks against single runs.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from simulation_support import (LANE_ATOL, LANE_RTOL, LinearDesign, assert_batches_match_single_runs, metric_values,
                                run_estimator)

from manipctl.errors import ConfigError
from manipctl.simulation import Scenario, simulate, simulate_batch
from manipctl.simulation.sensing import (
    discretise,
    encoder_resolution,
    estimator_arrays,
    filtered_difference_arrays,
    kalman_arrays,
    measurement_variance,
)

GEAR = (62.6111, 107.815, 53.7063)  # puma3's gear ratios


# ---------------------------------------------------------------------------------------------- encoder
def test_encoder_resolution_is_one_count_of_the_motor_or_the_link():
    res = encoder_resolution(8000, "motor", np.array(GEAR))
    np.testing.assert_array_equal(res, 2 * np.pi / (8000 * np.array(GEAR)))
    np.testing.assert_array_equal(encoder_resolution(4096, "link", np.array(GEAR)), np.full(3, 2 * np.pi / 4096))


@pytest.mark.parametrize(("side", "counts"), [("motor", 8000), ("link", 20000)])
def test_the_measured_angle_lies_on_the_encoder_grid(puma3, puma_design, side, counts):
    """With the filtered-difference estimator the law's angle is the encoder reading itself: an integer
    number of counts, within half a count of the true angle."""
    sc = Scenario(payload=5.0, duration=0.3, sensing="encoder", encoder_counts=counts, encoder_side=side,
                  observer="filtered-difference")
    r = simulate(puma3, puma_design, sc)
    assert r.status == "ok"
    res = 2 * np.pi / (counts * np.array(GEAR)) if side == "motor" else np.full(3, 2 * np.pi / counts)
    qm = r.dataset["q_meas"].values
    q = r.dataset["q"].values
    n_counts = qm / res
    np.testing.assert_allclose(n_counts, np.round(n_counts), rtol=0, atol=1e-6)
    assert np.all(np.abs(qm - q) <= 0.5 * res * (1 + 1e-9))
    assert len(np.unique(np.round(n_counts[:, 1]))) > 10  # the shoulder moves over many counts
    attrs = r.dataset.attrs
    assert "sensing" in attrs and "encoder_resolution" in attrs["sensing"]


def test_ideal_sensing_is_todays_run_bit_for_bit(puma3, puma_design):
    """The sensing fields at their defaults: the same run, and the same scenario record, as before them."""
    a = simulate(puma3, puma_design, Scenario(payload=3.0, duration=0.2, quantization=1e-5, noise_q=1e-5, seed=4))
    b = simulate(puma3, puma_design, Scenario(payload=3.0, duration=0.2, quantization=1e-5, noise_q=1e-5, seed=4,
                                              sensing="ideal", observer="none", measurement_delay=0.0))
    for v in ("q", "qd", "q_meas", "qd_meas", "qdd_meas", "u"):
        np.testing.assert_array_equal(a.dataset[v].values, b.dataset[v].values)
    assert "sensing" not in Scenario().to_dict() and "measurement_delay" not in Scenario().to_dict()
    assert Scenario.from_dict(Scenario(sensing="encoder").to_dict()) == Scenario(sensing="encoder")


# ---------------------------------------------------------------------------------------------- delay
def test_a_delay_of_whole_periods_reads_the_logged_state_that_many_samples_back(puma3, puma_design):
    sc = Scenario(payload=8.0, duration=0.2, step=1e-4, control_period=1e-3, measurement_delay=3e-3)
    r = simulate(puma3, puma_design, sc)
    ds = r.dataset
    for meas, true in (("q_meas", "q"), ("qd_meas", "qd"), ("qdd_meas", "qdd")):
        m, t = ds[meas].values, ds[true].values
        np.testing.assert_array_equal(m[3:], t[:-3])
        np.testing.assert_array_equal(m[:3], np.repeat(t[:1], 3, axis=0))  # before t = 0: the initial state
    # and the loop really runs on it: not the undelayed run
    r0 = simulate(puma3, puma_design, sc.with_(measurement_delay=0.0))
    assert not np.array_equal(r0.dataset["q"].values, ds["q"].values)


def test_a_delay_between_samples_is_the_plant_on_the_rk4_grid(puma3):
    """Open loop (K = 0) with a feed-forward schedule, so the plant does not depend on what is measured:
    a 1 ms run whose sensors lag 0.5 ms reads, bit for bit, what a 0.5 ms run (the same voltages) logs
    half a period earlier."""
    n_s = 101
    t = np.arange(n_s) * 1e-3
    u = np.stack([0.2 * np.sin(30 * t), 3.6 + 0.3 * np.cos(20 * t), 0.5 + 0.1 * t], axis=1)
    slow = LinearDesign(K_blocks=np.zeros((3, 3)), control_period_s=1e-3, uff=u)
    fast = LinearDesign(K_blocks=np.zeros((3, 3)), control_period_s=5e-4, uff=np.repeat(u, 2, axis=0)[:2 * n_s - 1])
    a = simulate(puma3, slow, Scenario(payload=2.0, duration=0.1, measurement_delay=5e-4))
    b = simulate(puma3, fast, Scenario(payload=2.0, duration=0.1))
    assert a.status == b.status == "ok"
    np.testing.assert_array_equal(a.dataset["q"].values, b.dataset["q"].values[::2])  # the same plant
    for meas, true in (("q_meas", "q"), ("qd_meas", "qd"), ("qdd_meas", "qdd")):
        np.testing.assert_array_equal(a.dataset[meas].values[1:], b.dataset[true].values[1:-1:2])


# ---------------------------------------------------------------------------------------------- estimators
@pytest.mark.parametrize("fc", [20.0, 100.0])
def test_filtered_difference_on_a_ramp_and_a_parabola_is_its_closed_form(fc):
    T = 1e-3
    a = math.exp(-2 * math.pi * fc * T)
    F, g, h = filtered_difference_arrays(T, fc)
    k = np.arange(400)
    b = 0.7  # ramp y = y0 + b t: v_k = b (1 - a^k), w_k = k a^(k-1) (1 - a)^2 b / T
    est = run_estimator(F, g, h, 0.3 + b * k * T, np.zeros_like(k, dtype=float))
    np.testing.assert_allclose(est[:, 0], 0.3 + b * k * T, rtol=0, atol=1e-15)
    np.testing.assert_allclose(est[:, 1], b * (1 - a ** k), rtol=1e-10, atol=1e-12)
    w = np.where(k > 0, k * a ** np.maximum(k - 1, 0) * (1 - a) ** 2 * b / T, 0.0)
    np.testing.assert_allclose(est[:, 2], w, rtol=1e-8, atol=1e-9)
    c = 2.5  # parabola y = c t^2 / 2: raw differences c T (j - 1/2), v_k = (1 - a) sum_j a^(k-j) c T (j - 1/2)
    est = run_estimator(F, g, h, 0.5 * c * (k * T) ** 2, np.zeros(len(k)))
    s1 = (1 - a ** k) / (1 - a)  # sum_{m<k} a^m
    sm = a * (1 - k * a ** np.maximum(k - 1, 0) + (k - 1) * a ** k) / (1 - a) ** 2  # sum_{m<k} m a^m
    v = (1 - a) * c * T * ((k - 0.5) * s1 - sm)
    np.testing.assert_allclose(est[:, 1], v, rtol=1e-9, atol=1e-12)
    assert est[-1, 2] == pytest.approx(c, rel=1e-6)  # the acceleration settles on c
    lag = c * T * a / (1 - a) + 0.5 * c * T  # the velocity's steady lag behind c t_k
    assert c * k[-1] * T - est[-1, 1] == pytest.approx(lag, rel=1e-6)


def _nominal(A2=-2.48e4, A3=-334.9, b=986.8):
    A = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [0.0, A2, A3]])
    return A, b


@pytest.mark.parametrize("disturbance", [False, True])
def test_kalman_gain_equals_the_riccati_recursion(disturbance):
    A, b = _nominal()
    T, R, sj = 1e-3, (7.3e-6) ** 2 / 12, 3e3
    F, g, h, L = kalman_arrays(A, b, T, R, sj, disturbance)
    e3 = np.array([0.0, 0.0, 1.0])
    Ad, bd = discretise(A, b * e3, T)
    _, gd = discretise(A, e3, T)
    if disturbance:
        Ad = np.block([[Ad, gd[:, None]], [np.zeros((1, 3)), np.ones((1, 1))]])
        bd = np.append(bd, 0.0)
        Q = np.zeros((4, 4))
        Q[3, 3] = sj ** 2
    else:
        Q = sj ** 2 * np.outer(gd, gd)
    m = Ad.shape[0]
    c = np.eye(m)[:1]
    P = np.eye(m)
    for _ in range(20000):  # P- recursion: P <- Ad (P - P c' (c P c' + R)^-1 c P) Ad' + Q
        S = (c @ P @ c.T).item() + R
        P = Ad @ (P - (P @ c.T) @ (c @ P) / S) @ Ad.T + Q
    Lr = (P @ c.T).ravel() / ((c @ P @ c.T).item() + R)
    np.testing.assert_allclose(L, Lr, rtol=1e-7)
    np.testing.assert_allclose(F, (np.eye(m) - np.outer(L, c)) @ Ad, rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(h, (np.eye(m) - np.outer(L, c)) @ bd, rtol=1e-12, atol=1e-16)
    assert np.max(np.abs(np.linalg.eigvals(F))) < 1.0


@pytest.mark.parametrize("disturbance", [False, True])
def test_kalman_observer_error_converges_on_the_noise_free_nominal_subsystem(disturbance):
    A, b = _nominal()
    T = 1e-3
    F, g, h, _ = kalman_arrays(A, b, T, 1e-12, 3e3, disturbance)
    Ad, bd = discretise(A, b * np.array([0.0, 0.0, 1.0]), T)
    n = 3000
    u = 0.5 * np.sin(np.arange(n) * T * 7.0) + 0.2
    x = np.zeros((n, 3))
    x[0] = [0.1, 0.3, -2.0]  # the estimator starts at (y, 0, 0): wrong velocity and acceleration
    for k in range(1, n):
        x[k] = Ad @ x[k - 1] + bd * u[k - 1]
    est = run_estimator(F, g, h, x[:, 0], u)
    err = np.abs(est - x).max(axis=1)
    assert err[0] > 1.0
    assert err[-200:].max() < 1e-9 * (1.0 + np.abs(x).max())
    assert err[1000] < 1e-3 * err[0]


def test_measurement_variance_is_quantisation_plus_noise():
    np.testing.assert_allclose(measurement_variance(np.array([1e-5, 2e-5]), np.array([0.0, 1e-6])),
                               [1e-10 / 12, 4e-10 / 12 + 1e-12])
    assert measurement_variance(None, np.zeros(2)).min() > 0  # floored: an exact angle


def test_kalman_needs_the_design_nominal_subsystems(puma_design):
    with pytest.raises(ConfigError, match="observer.*nominal"):
        estimator_arrays("kalman", 3, 1e-3, puma_design, np.full(3, 1e-12))


# ---------------------------------------------------------------------------------------------- runs
@pytest.fixture(scope="module")
def documented_local(puma3_decomposition):
    from manipctl.design import design
    from manipctl.design.options import DesignOptions

    return design(puma3_decomposition[1], DesignOptions(controller="local", bounds="ratio", error_scaling=100.0,
                                                        boundary_layer="sampled", feedforward=True),
                  puma3_decomposition[2])


def test_documented_local_law_tracks_with_an_encoder_and_observer(puma3, puma_design, documented_local):
    """puma3, documented local law + feed-forward, 1 ms, 10 kg, the whole thesis move (3 s). Measured: ideal
    sensing 0.016 / 0.305 / 0.101 mrad; motor encoder (8,000 counts) + the default observer
    (kalman-disturbance) 0.022 / 0.315 / 0.106 mrad (worst joint 1.03 x ideal); the linear baseline
    (methods §9.1, ideal sensing) tens of mrad."""
    from manipctl.results.metrics import compute_metrics

    sc = Scenario(payload=10.0, duration=3.0)
    ideal = compute_metrics(simulate(puma3, documented_local, sc, documented_local.trajectory))
    enc = simulate(puma3, documented_local, sc.with_(sensing="encoder"), documented_local.trajectory)
    assert enc.status == "ok"
    m = compute_metrics(enc)
    assert max(m["max_e_q"]) <= 1.1 * max(ideal["max_e_q"])  # the worst joint: what the encoder costs
    linear = compute_metrics(simulate(puma3, puma_design, sc))
    assert np.all(np.array(m["max_e_q"]) < 0.1 * np.array(linear["max_e_q"]))  # still beats the baseline 10-fold
    # the observer's estimates are what the law used: their errors are small, not zero
    qd_err = np.abs(enc.dataset["qd_meas"].values - enc.dataset["qd"].values).max(axis=0)
    assert np.all(qd_err > 0) and np.all(qd_err < 0.05)




def _sensing_scenarios():
    base = [Scenario(payload=p, duration=0.4) for p in (0.0, 2.5, 7.0, 12.0, 20.0, 5.0)]
    base[1] = base[1].with_(sensing="encoder")
    base[2] = base[2].with_(sensing="encoder", observer="kalman", encoder_side="link", encoder_counts=2 ** 20)
    base[3] = base[3].with_(sensing="encoder", observer="filtered-difference", observer_cutoff=60.0, noise_q=2e-6,
                            seed=5)
    base[4] = base[4].with_(observer="kalman-disturbance", observer_jerk=300.0)  # an observer on the exact angle
    return base


@pytest.mark.parametrize("delay", [0.0, 3e-4])  # 3 ticks: between samples
def test_lanes_and_single_runs_agree_with_encoders_and_observers(puma3, documented_local, delay):
    """The estimator is one helper in both loops: the per-scenario batch equals single runs bit for bit,
    the lane blocks equal them to round-off (the lanes' own sine, as for every lane run)."""
    scs = [s.with_(measurement_delay=delay) for s in _sensing_scenarios()]
    traj = documented_local.trajectory
    per = assert_batches_match_single_runs(puma3, documented_local, scs, traj)
    # the sensing really acts: every row differs from the ideal one
    for j in range(1, 5):
        assert not np.array_equal(metric_values(per[j]), metric_values(simulate_batch(puma3, documented_local, [
            scs[j].with_(sensing="ideal", observer=None, observer_cutoff=None, observer_jerk=None, noise_q=0.0,
                         encoder_side="motor", encoder_counts=8000)], traj, lanes=False)[0]))


def test_a_batch_shares_one_measurement_delay(puma3, puma_design):
    with pytest.raises(ConfigError, match=r"scenarios\[1\]\.measurement_delay"):
        simulate_batch(puma3, puma_design, [Scenario(duration=0.1), Scenario(duration=0.1, measurement_delay=1e-3)])


# ---------------------------------------------------------------------------------------------- bad input
@pytest.mark.parametrize(("fields", "text"), [
    ({"sensing": "camera"}, "scenario: sensing: must be one of ideal, encoder"),
    ({"encoder_counts": 0}, "scenario: encoder_counts: must be an integer >= 1"),
    ({"encoder_counts": 12.5}, "scenario: encoder_counts: must be an integer"),
    ({"encoder_counts": True}, "scenario: encoder_counts: must be an integer"),
    ({"encoder_side": "gearbox"}, "scenario: encoder_side: must be one of motor, link"),
    ({"observer": "luenberger"}, "scenario: observer: must be one of none, filtered-difference"),
    ({"sensing": "encoder", "observer": "none"}, "scenario: observer: sensing 'encoder' measures the angle only"),
    ({"sensing": "encoder", "quantization": 1e-5}, "scenario: quantization: is set by the encoder"),
    ({"sensing": "encoder", "noise_qd": 1e-3}, "scenario: noise_qd: there is no velocity or acceleration sensor"),
    ({"observer_cutoff": -5.0}, "scenario: observer_cutoff: must be > 0"),
    ({"observer_jerk": float("nan")}, "scenario: observer_jerk: must be a finite number"),
    ({"measurement_delay": -1e-3}, "scenario: measurement_delay: must be >= 0"),
    ({"measurement_delay": 1.5e-4}, "scenario: measurement_delay: must be an integer multiple of the step"),
    ({"measurement_delay": 5.0}, "scenario: measurement_delay: must not exceed the duration"),
    ({"measurement_delay": "1ms"}, "scenario: measurement_delay: must be a finite number"),
])
def test_bad_sensing_fields_name_the_field(fields, text):
    with pytest.raises(ConfigError) as exc:
        Scenario(duration=1.0, **fields)
    assert text in str(exc.value)


# ---------------------------------------------------------------------------------------------- start
@pytest.fixture(scope="module")
def documented_local_septic(puma3_decomposition):
    """The documented local law + feed-forward on the jerk-continuous septic move (the cycloidal move's desired
    jerk steps at t = 0: its feed-forward steps there, a start-up transient of the trajectory, not of the drive)."""
    from manipctl.design import design
    from manipctl.design.options import DesignOptions
    from manipctl.trajectory import thesis_move

    return design(puma3_decomposition[1], DesignOptions(controller="local", bounds="ratio", error_scaling=100.0,
                                                        boundary_layer="sampled", feedforward=True),
                  thesis_move(3, "septic"))


def _split_max(r, name, t_split=0.02):
    t = np.asarray(r.dataset["time"].values)
    e = np.abs(r.dataset[name].values)
    return e[t < t_split].max(axis=0), e[t >= t_split].max(axis=0)


@pytest.mark.parametrize("sensing", [{}, {"sensing": "encoder"}])
@pytest.mark.parametrize("payload", [2.5, 20.0])
def test_bumpless_start_has_no_start_up_spike(puma3, documented_local_septic, sensing, payload):
    """From rest the law's first outputs leave the holding current: an acceleration error spike in the first
    ms (10 kg, ideal, cycloidal: 3.4 rad/s^2 on the shoulder against 0.79 in the rest of the run). With the
    bumpless start the first 20 ms are no worse than the rest, on every joint."""
    d = documented_local_septic
    sc = Scenario(payload=payload, duration=3.0, **sensing)
    rest = simulate(puma3, d, sc, d.trajectory)
    bump = simulate(puma3, d, sc.with_(start="bumpless"), d.trajectory)
    assert rest.status == bump.status == "ok"
    first, later = _split_max(bump, "e_qdd")
    assert np.all(first <= later), (first, later)
    if not sensing:  # from rest the shoulder's start-up spike is the run's largest (with the encoder's estimates
        first_rest, later_rest = _split_max(rest, "e_qdd")  # their noise can be larger later)
        assert first_rest[1] > later_rest[1]
    # the controller started from the drives' holding voltages
    u0 = puma3.motors.resistance * rest.dataset["i_a"].values[0]
    np.testing.assert_allclose(bump.dataset["u_cmd"].values[0] - rest.dataset["u_cmd"].values[0], u0,
                               rtol=1e-12, atol=1e-12)


def test_bumpless_start_in_lanes_and_batches(puma3, documented_local):
    from manipctl.results.metrics import compute_metrics

    scs = [Scenario(payload=p, duration=0.3, start="bumpless", **kw)
           for p, kw in ((0.0, {}), (10.0, {"sensing": "encoder"}), (20.0, {"sensing": "encoder", "observer": "kalman"}))]
    scs.append(Scenario(payload=10.0, duration=0.3))
    traj = documented_local.trajectory
    lanes = simulate_batch(puma3, documented_local, scs, traj, lanes=True)
    per = simulate_batch(puma3, documented_local, scs, traj, lanes=False)
    for j, sc in enumerate(scs):
        single = compute_metrics(simulate(puma3, documented_local, sc, traj))
        np.testing.assert_array_equal(metric_values(per[j]), metric_values(single))
        np.testing.assert_allclose(metric_values(lanes[j]), metric_values(per[j]), rtol=LANE_RTOL, atol=LANE_ATOL, equal_nan=True)


def test_bad_start_is_named():
    with pytest.raises(ConfigError, match="scenario: start: must be one of rest, bumpless"):
        Scenario(start="warm")


def test_the_kalman_arrays_are_solved_once_per_joint_set_up(documented_local):
    """estimator_arrays memoises each joint's Kalman arrays by value: a second run with the same set-up reuses
    them, gets arrays of its own (changing them changes nothing for the next run) and the same numbers."""
    from manipctl.simulation.sensing import _kalman_memo

    R = np.array([1e-11, 2e-11, 3e-11])
    first = estimator_arrays("kalman-disturbance", 3, 1e-3, documented_local, R, jerk_std=777.0)
    hits = _kalman_memo.cache_info().hits
    second = estimator_arrays("kalman-disturbance", 3, 1e-3, documented_local, R, jerk_std=777.0)
    assert _kalman_memo.cache_info().hits == hits + 3
    for nm in ("F", "G", "H", "L", "Zu"):
        np.testing.assert_array_equal(getattr(first, nm), getattr(second, nm))
        assert getattr(second, nm).flags.writeable
    second.F[:] = 0.0
    third = estimator_arrays("kalman-disturbance", 3, 1e-3, documented_local, R, jerk_std=777.0)
    np.testing.assert_array_equal(third.F, first.F)
    other = estimator_arrays("kalman-disturbance", 3, 1e-3, documented_local, R, jerk_std=778.0)
    assert not np.array_equal(other.F, first.F)
