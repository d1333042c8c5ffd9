"""Current sensing: each drive measures its armature current, a Kalman observer reads it as a second
measurement with a current-bias state (manipctl.simulation.sensing).

The sensor row is checked against the motor's torque balance, the two-measurement gain against the Riccati
recursion, the observer against a nominal subsystem with a load, and the runs against encoder-only sensing
(measured) and the lane blocks against single runs.
"""

from __future__ import annotations

import numpy as np
import pytest
from simulation_support import assert_batches_match_single_runs, metric_values, run_estimator

from manipctl.errors import ConfigError
from manipctl.simulation import Scenario, simulate
from manipctl.simulation.sensing import current_measurement, discretise, kalman_arrays

# one joint's drive (PUMA-like, link side): inertia, damping, K_r = K_a n, R_a, L_a, K_b n
J, B, KR, RA, LA, KB = 5.2, 2.1, 24.0, 1.6, 4.8e-3, 25.0


def _physical_subsystem():
    """The third-order subsystem of the drive: J qdd + B qd = K_r i, L di/dt + R i + K_b qd = u."""
    a1 = -(RA * B + KR * KB) / (J * LA)
    a2 = -(B / J + RA / LA)
    b = KR / (J * LA)
    A = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [0.0, a1, a2]])
    return A, b


def test_the_sensor_row_is_the_motor_torque_balance():
    A, b = _physical_subsystem()
    c = current_measurement(b, B, KR, LA)
    rng = np.random.default_rng(3)
    for _ in range(5):
        x = rng.normal(size=3)
        np.testing.assert_allclose(c @ x, (J * x[2] + B * x[1]) / KR, rtol=1e-12)


def test_two_measurement_gain_equals_the_riccati_recursion():
    A, b = _physical_subsystem()
    T, R, R2, sj, sb = 1e-3, (1.2e-5) ** 2 / 12, (20 / 4096) ** 2 / 12, 1e3, 3e-3
    c = current_measurement(b, B, KR, LA)
    F, g, h, L = kalman_arrays(A, b, T, R, sj, True, (c, R2, sb))
    assert F.shape == (5, 5) and g.shape == (5, 2) and h.shape == (5,)
    e3 = np.array([0.0, 0.0, 1.0])
    Ad, bd = discretise(A, b * e3, T)
    _, gd = discretise(A, e3, T)
    Aa = np.zeros((5, 5))
    Aa[:3, :3], Aa[:3, 3], Aa[3, 3], Aa[4, 4] = Ad, gd, 1.0, 1.0
    Q = np.diag([0.0, 0.0, 0.0, sj ** 2, sb ** 2])
    C = np.array([[1.0, 0, 0, 0, 0], [0.0, c[1], c[2], 0.0, 1.0]])
    Rm = np.diag([R, R2])
    P = np.eye(5)
    for _ in range(20000):  # P- <- A (P - P C' (C P C' + R)^-1 C P) A' + Q
        S = C @ P @ C.T + Rm
        P = Aa @ (P - P @ C.T @ np.linalg.solve(S, C @ P)) @ Aa.T + Q
    Lr = P @ C.T @ np.linalg.inv(C @ P @ C.T + Rm)
    np.testing.assert_allclose(L, Lr, rtol=1e-6, atol=1e-12 * np.abs(Lr).max())
    np.testing.assert_allclose(F, (np.eye(5) - L @ C) @ Aa, rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(h, (np.eye(5) - L @ C) @ np.append(bd, [0.0, 0.0]), rtol=1e-12, atol=1e-16)
    assert np.max(np.abs(np.linalg.eigvals(F))) < 1.0


def test_the_observer_takes_the_load_up_in_its_current_bias():
    """The nominal subsystem driven by a chirp, with a constant load current of 0.7 A that the nominal model
    does not know (its torque balance: J qdd + B qd = K_r (i - 0.7)): from the exact angle and current the
    observer's velocity and acceleration converge to the true ones."""
    A, b = _physical_subsystem()
    T = 1e-3
    c = current_measurement(b, B, KR, LA)
    F, g, h, _ = kalman_arrays(A, b, T, 1e-14, 1e3, False, (c, 1e-14, 1e-3))
    Ad, bd = discretise(A, b * np.array([0.0, 0.0, 1.0]), T)
    n = 3000
    t = np.arange(n) * T
    u = 2.0 * np.sin(2 * np.pi * (1.0 + 3.0 * t) * t)
    x = np.zeros((n, 3))
    for k in range(1, n):
        x[k] = Ad @ x[k - 1] + bd * u[k - 1]
    load = 0.7
    y2 = x @ c + load
    est = run_estimator(F, g, h, x[:, 0], u, y2)
    late = slice(n // 2, None)
    for j in (1, 2):
        scale = np.abs(x[late, j]).max()
        assert np.abs(est[late, j] - x[late, j]).max() <= 1e-6 * scale


# ---------------------------------------------------------------------------------------------- runs
@pytest.fixture(scope="module")
def local_ff(puma3_decomposition):
    from manipctl.design import design
    from manipctl.design.options import DesignOptions

    return design(puma3_decomposition[1], DesignOptions(controller="local", bounds="ratio", error_scaling=100.0,
                                                        boundary_layer="sampled", feedforward=True),
                  puma3_decomposition[2])


def _run(puma3, d, **kw):
    r = simulate(puma3, d, Scenario(payload=10.0, duration=3.0, voltage_limit=40.0, sensing="encoder",
                                    start="bumpless", **kw), d.trajectory)
    assert r.status == "ok"
    ds = r.dataset
    tv = np.abs(np.diff(ds["u"].values, axis=0)).sum(axis=0) / 3.0
    est = np.abs(ds["qdd_meas"].values - ds["qdd"].values).max(axis=0)
    return np.abs(ds["e_q"].values).max(axis=0), tv, est, r


def test_current_sensing_smooths_the_input_at_the_same_tracking(puma3, local_ff):
    """puma3, documented local law + ff, 10 kg, encoder (8,000 counts on the motor), kalman-disturbance,
    bumpless start, 1 ms, 3 s. Measured: encoder only 0.0216 / 0.0968 / 0.0616 mrad, total variation of u
    2,364 / 1,673 / 818 V/s, acceleration estimate off by up to 4.0 / 4.3 / 8.1 rad/s^2; with the current
    sensor (12-bit over +-10 A) 0.0197 / 0.0982 / 0.0611 mrad, 50 / 48 / 33 V/s, 0.15 / 0.19 / 0.37 rad/s^2."""
    eq0, tv0, est0, _ = _run(puma3, local_ff)
    eq1, tv1, est1, r = _run(puma3, local_ff, current_sensing=True)
    assert np.all(eq1 <= 1.1 * eq0)
    assert np.all(tv1 <= 0.05 * tv0)
    assert np.all(est1 <= 0.2 * est0)
    s = r.dataset.attrs["sensing"]
    assert '"current_sensing": true' in s and "current_resolution" in s
    assert '"current_bias_std": 0.003' in s


def test_a_coarse_current_sensor_is_read_on_its_grid(puma3, local_ff):
    """A 0.5 A converter: its quantisation (R2 = res^2 / 12) costs the estimates against the default one.
    Measured: the acceleration estimate off by up to 1.12 / 1.69 / 3.18 rad/s^2 (4.9 mA: 0.15 / 0.19 / 0.37)."""
    _, _, est_fine, _ = _run(puma3, local_ff, current_sensing=True)
    _, _, est_coarse, _ = _run(puma3, local_ff, current_sensing=True, current_resolution=0.5)
    assert np.all(est_coarse > est_fine)


@pytest.mark.parametrize("delay", [0.0, 3e-4])
def test_lanes_and_single_runs_agree_with_current_sensing(puma3, local_ff, delay):
    traj = local_ff.trajectory
    scs = [Scenario(payload=p, duration=0.6, voltage_limit=40.0, sensing="encoder", measurement_delay=delay, **kw)
           for p, kw in ((10.0, {"current_sensing": True}), (2.5, {"current_sensing": True, "observer": "kalman",
                                                                 "current_resolution": 1e-3}),
                         (5.0, {}), (20.0, {"current_sensing": True, "start": "bumpless",
                                            "observer_current_bias": 1e-2}))]
    from manipctl.results.metrics import compute_metrics

    per = assert_batches_match_single_runs(puma3, local_ff, scs, traj)
    # the current is read: the same scenario without it is another run
    off = compute_metrics(simulate(puma3, local_ff, scs[0].with_(current_sensing=False), traj))
    assert not np.array_equal(metric_values(off), metric_values(per[0]))


@pytest.mark.parametrize(("fields", "text"), [
    ({"current_sensing": True}, "scenario: current_sensing: the measured current is read by a Kalman observer"),
    ({"current_sensing": True, "sensing": "encoder", "observer": "filtered-difference"},
     "scenario: current_sensing: the measured current is read by a Kalman observer"),
    ({"current_sensing": True, "sensing": "encoder", "perturbation": 0.5}, "model B, which has no armature current"),
    ({"current_resolution": 0.01}, "scenario: current_resolution: is a setting of current sensing"),
    ({"observer_current_bias": 0.01, "sensing": "encoder"}, "scenario: observer_current_bias: is a setting of current"),
    ({"current_sensing": True, "sensing": "encoder", "current_resolution": -1.0}, "scenario: current_resolution: must be >= 0"),
    ({"current_sensing": "yes", "sensing": "encoder"}, "scenario: current_sensing: must be true or false"),
    ({"current_sensing": True, "sensing": "encoder", "observer_current_bias": 0.0},
     "scenario: observer_current_bias: must be > 0"),
])
def test_bad_current_sensing_fields_name_the_field(fields, text):
    with pytest.raises(ConfigError) as exc:
        Scenario(duration=1.0, **fields)
    assert text in str(exc.value)


def test_current_sensing_round_trips_and_stays_out_of_default_records():
    sc = Scenario(sensing="encoder", current_sensing=True, current_resolution=(1e-3, 2e-3, 3e-3),
                  observer_current_bias=5e-3)
    assert Scenario.from_dict(sc.to_dict()) == sc
    assert not {"current_sensing", "current_resolution", "observer_current_bias"} & set(Scenario().to_dict())


def test_a_resolution_vector_of_the_wrong_length_is_named(puma3, local_ff):
    with pytest.raises(ConfigError, match="current_resolution.*3 entries"):
        simulate(puma3, local_ff, Scenario(duration=0.2, sensing="encoder", current_sensing=True,
                                           current_resolution=(1e-3, 1e-3)))
