"""The compiled closed loop on puma3: references, convergence, divergence, determinism, sensors,
actuator limits, payload change and structural perturbation."""

from __future__ import annotations

import numpy as np
import pytest
from simulation_support import LinearDesign

from manipctl.errors import ConfigError
from manipctl.simulation import Scenario, simulate, simulate_reference
from manipctl.simulation.controllers import HIER2, ControllerArrays, linear_arrays
from manipctl.trajectory import cycloidal, thesis_move

VARS = ("q", "qd", "qdd", "i_a", "u", "u_cmd")


def _max_rel(a, b, names=VARS):
    """Largest |a - b| of each variable relative to the variable's own scale (max |b|)."""
    return {v: float(np.abs(a[v] - b[v]).max() / max(np.abs(b[v]).max(), 1e-300)) for v in names}


class ArraysDesign:
    """A design that hands the engine fixed ControllerArrays (for timing tests of the coordinator)."""

    def __init__(self, make, control_period_s=1e-3, coordinator_period_s=None):
        self.make = make
        self.name, self.controller = "fixed", "test"
        self.control_period_s = control_period_s
        self.coordinator_period_s = coordinator_period_s

    def controller_arrays(self, sample_times, coordinator_times, trajectory):
        return self.make(len(sample_times), len(coordinator_times))

    def to_dict(self):
        return {"name": self.name}


# ---------------------------------------------------------------------------------------------------
def test_default_initial_state_is_the_static_equilibrium(puma3, puma_design):
    res = simulate(puma3, puma_design, Scenario(payload=15.0, duration=0.01))
    q0 = thesis_move().evaluate([0.0]).q[0]
    np.testing.assert_array_equal(res["q"][0], q0)
    np.testing.assert_array_equal(res["qd"][0], 0.0)
    np.testing.assert_allclose(res["i_a"][0], puma3.equilibrium_current(q0, 15.0), rtol=1e-15)
    # held by its own current: zero acceleration (to round-off of the gravity torque ~ 1e2 N m)
    assert np.abs(res["qdd"][0]).max() < 1e-12


@pytest.mark.parametrize("case", ["model_a", "perturbed"])
def test_compiled_loop_equals_the_numpy_reference_step_by_step(puma3, puma_design, case):
    """Same fixed step: noise, quantisation, delay, saturation and a payload change between samples all
    exercised; only round-off separates the two (Cholesky vs LU, loops vs matmul)."""
    sc = Scenario(payload=5.0, duration=0.1 if case == "model_a" else 0.03, noise_q=2e-5, noise_qd=1e-3,
                  noise_qdd=0.05, quantization=1e-5, delay=True, voltage_limit=[0.3, 2.0, 40.0],
                  payload_change=(0.01234, 18.0), seed=3,
                  perturbation=None if case == "model_a" else [[1, .3, .6], [.2, 1, .9], [.5, 0, 1]])
    eng = simulate(puma3, puma_design, sc)
    ref = simulate_reference(puma3, puma_design, sc, method="rk4")
    assert eng.status == ref.status == "ok"
    assert eng["saturated"][:, :2].any(axis=0).all()  # the limits on joints 1 and 2 bind
    err = _max_rel(eng.dataset, ref.dataset, VARS + ("q_meas", "qd_meas", "qdd_meas"))
    assert max(err.values()) < 1e-12, err  # observed ~6e-16 over 1000 steps


def test_halving_the_step_converges_at_fourth_order(puma3, puma_design):
    """3 s at 20 kg with h = 2e-4, 1e-4, 5e-5 (1 ms control): successive differences fall by 2^4."""
    runs = [simulate(puma3, puma_design, Scenario(payload=20.0, step=h)) for h in (2e-4, 1e-4, 5e-5)]
    d1 = _max_rel(runs[0].dataset, runs[1].dataset, ("q", "qd", "qdd", "i_a"))
    d2 = _max_rel(runs[1].dataset, runs[2].dataset, ("q", "qd", "qdd", "i_a"))
    for v in d1:
        assert 12.0 < d1[v] / d2[v] < 20.0, (v, d1[v], d2[v])
    # RK4 accumulates at most (T/h) (|lambda| h)^5 / 120 of relative error: with the electrical pole
    # |lambda| = R/L = 333 1/s, T = 3 s, h = 1e-4 that is 1e-5. Halving h must change nothing by more.
    bound = (3.0 / 1e-4) * (333.0 * 1e-4) ** 5 / 120.0
    assert max(d2.values()) < bound, (d2, bound)


def test_adaptive_reference_agrees_within_the_rk4_error_estimate(puma3, puma_design):
    """Engine (RK4, h = 1e-4) vs solve_ivp (rtol 1e-10) between the same samples: the difference is
    the RK4 error, which the Richardson estimate 16/15 |x_h - x_{h/2}| predicts."""
    sc = Scenario(payload=10.0, duration=0.3)
    ref = simulate_reference(puma3, puma_design, sc, method="adaptive", rtol=1e-10, atol=1e-12)
    e1, e2 = simulate(puma3, puma_design, sc), simulate(puma3, puma_design, sc.with_(step=5e-5))
    for v in ("q", "qd", "qdd", "i_a"):
        richardson = 16.0 / 15.0 * np.abs(e1[v] - e2[v]).max()
        actual = np.abs(e1[v] - ref[v]).max()
        adaptive_tol = 1e-10 * np.abs(ref[v]).max() * 10  # ~10 x its rtol after 300 restarts
        assert actual <= 1.5 * richardson + adaptive_tol, (v, actual, richardson)
        assert actual > 0.5 * richardson  # the estimate is the error, not a loose bound


# ---------------------------------------------------------------------------------------------------
def test_destabilising_gain_diverges_with_time_cause_and_data(puma3, puma_design):
    bad = LinearDesign(K_blocks=-0.3 * puma_design.K_blocks)  # positive feedback
    res = simulate(puma3, bad, Scenario(payload=10.0))
    assert res.status == "diverged"
    assert 0.0 < res.diverged_at < 3.0
    assert "diverged at t =" in res.message and "divergence_error" in res.message
    n = len(res.time)
    assert 1 < n < 3001
    assert res.time[-1] == pytest.approx(res.diverged_at, abs=1e-12)  # detected at that sample
    ds = res.dataset
    assert all(np.isfinite(ds[v].values).all() for v in ("q", "qd", "qdd", "i_a", "u"))
    # the last kept sample is the one that crossed the limit, the one before did not
    e = np.abs(res["e_q"])
    assert e[-1].max() > 1.0 and e[-2].max() <= 1.0
    # metrics still work on the kept data
    m = res.metrics()
    assert m["status"] == "diverged" and m["n_samples"] == n


def test_sanity_limits_and_non_finite_controls_stop_the_run(puma3, puma_design):
    ok = simulate(puma3, puma_design, Scenario(payload=10.0))
    vmax = np.abs(ok["qd"]).max()
    res = simulate(puma3, puma_design, Scenario(payload=10.0, divergence_velocity=0.5 * vmax))
    assert res.status == "diverged" and "rad/s" in res.message and "qd[" in res.message
    first = int(np.argmax(np.abs(ok["qd"]).max(axis=1) > 0.5 * vmax))  # first sample above, ok run
    assert ok.time[first - 1] < res.diverged_at <= ok.time[first] + 1e-12
    np.testing.assert_array_equal(res["q"], ok["q"][:len(res.time)])  # same run until then
    imax = np.abs(ok["i_a"]).max()
    res = simulate(puma3, puma_design, Scenario(payload=10.0, divergence_current=0.9 * imax))
    assert res.status == "diverged" and "i_a[" in res.message
    uff = np.zeros((3001, 3))
    uff[1234, 1] = np.nan
    nan_design = LinearDesign(K_blocks=puma_design.K_blocks, uff=uff)
    res = simulate(puma3, nan_design, Scenario(payload=10.0))
    assert res.status == "diverged" and "non-finite control voltage (joint shoulder)" in res.message
    assert res.diverged_at == pytest.approx(1.234)


def test_same_seed_same_bits_different_seed_different_noise(puma3, puma_design):
    sc = Scenario(payload=10.0, duration=0.5, noise_q=1e-4, noise_qd=1e-3, noise_qdd=0.1, seed=11)
    a, b = simulate(puma3, puma_design, sc), simulate(puma3, puma_design, sc)
    for v in a.dataset.data_vars:
        np.testing.assert_array_equal(a[v], b[v])
    c = simulate(puma3, puma_design, sc.with_(seed=12))
    assert np.all(a["q_meas"][1:] != c["q_meas"][1:])


def test_measurement_noise_has_the_requested_statistics(puma3, puma_design):
    std = np.array([1e-4, 2e-4, 5e-5])
    res = simulate(puma3, puma_design, Scenario(payload=10.0, noise_q=tuple(std), noise_qd=1e-3, noise_qdd=0.2,
                                               seed=5))
    n = len(res.time)
    for meas, true, s in (("q_meas", "q", std), ("qd_meas", "qd", np.full(3, 1e-3)),
                          ("qdd_meas", "qdd", np.full(3, 0.2))):
        z = (res[meas] - res[true]) / s
        # n = 3001 draws: std error of the mean 1/sqrt(n) = 0.018, of the std 1/sqrt(2n) = 0.013 (4-5 sigma)
        assert np.all(np.abs(z.mean(axis=0)) < 0.08) and np.all(np.abs(z.std(axis=0) - 1) < 0.06), meas
    zq = (res["q_meas"] - res["q"])[:, 0]
    zd = (res["qd_meas"] - res["qd"])[:, 0]
    assert abs(np.corrcoef(zq, zd)[0, 1]) < 4 / np.sqrt(n)


def test_quantisation_gives_encoder_levels(puma3, puma_design):
    res_rad = 2 * np.pi / 2**16  # a 16-bit encoder on the joint
    res = simulate(puma3, puma_design, Scenario(payload=10.0, duration=1.0, quantization=res_rad))
    levels = res["q_meas"] / res_rad
    np.testing.assert_allclose(levels, np.round(levels), rtol=0, atol=1e-6)
    assert np.abs(res["q_meas"] - res["q"]).max() <= 0.5 * res_rad * (1 + 1e-9)
    assert np.count_nonzero(res["q_meas"] != res["q"]) > 0.9 * res["q"].size
    np.testing.assert_array_equal(res["qd_meas"], res["qd"])  # only the angle is quantised


def test_saturation_clips_the_applied_voltage(puma3, puma_design):
    lim = np.array([6.0, 15.0, 5.0])
    res = simulate(puma3, puma_design, Scenario(payload=20.0, voltage_limit=tuple(lim)))
    u, uc, sat = res["u"], res["u_cmd"], res["saturated"].astype(bool)
    np.testing.assert_array_equal(u, np.clip(uc, -lim, lim))
    np.testing.assert_array_equal(sat, np.abs(uc) > lim)
    assert sat[:, 1].any() and np.abs(u).max(axis=0).tolist() == lim.tolist()
    free = simulate(puma3, puma_design, Scenario(payload=20.0))
    assert np.abs(free["u"][:, 1]).max() > 15.0  # the limit was binding...
    assert res.metrics()["max_e_q"][1] > free.metrics()["max_e_q"][1]  # ... and costs tracking


def test_payload_change_switches_the_plant_at_its_tick(puma3, puma_design):
    t_c = 2.2
    res = simulate(puma3, puma_design, Scenario(payload=0.0, payload_change=(t_c, 20.0)))
    light = simulate(puma3, puma_design, Scenario(payload=0.0))
    heavy = simulate(puma3, puma_design, Scenario(payload=20.0))
    k = round(t_c / 1e-3)
    np.testing.assert_array_equal(res["q"][:k], light["q"][:k])
    np.testing.assert_array_equal(res["i_a"][:k + 1], light["i_a"][:k + 1])  # states continuous at t_c
    # the acceleration sensor sees the new mass at t_c (right limit): gravity of 20 kg pulls joint 2 down
    assert res["qdd"][k, 1] < light["qdd"][k, 1] - 1.0
    # after the change the steady error of joint 2 moves to the 20 kg value (gravity-induced offset)
    fin, fin_light, fin_heavy = res["e_q"][-1, 1], light["e_q"][-1, 1], heavy["e_q"][-1, 1]
    assert abs(fin - fin_heavy) < 0.1 * abs(fin_heavy - fin_light)


def test_perturbation_E_one_is_the_model_a_plant_and_E_zero_differs(puma3, puma_design):
    sc = Scenario(payload=10.0, duration=0.5)
    a = simulate(puma3, puma_design, sc)
    b = simulate(puma3, puma_design, sc.with_(perturbation=1.0))
    assert a.dataset.attrs["plant"] == "model A" and "model B" in b.dataset.attrs["plant"]
    # two RK4 discretisations of the same ODE in two state spaces: they differ by the RK4 error, which
    # at h = 1e-4 is ~3e-9 of the scale in qdd (see the convergence test); allow 10x
    err = _max_rel(b.dataset, a.dataset, ("q", "qd", "qdd", "i_a", "u"))
    assert max(err.values()) < 3e-8, err
    c = simulate(puma3, puma_design, sc.with_(perturbation=0.0))
    assert c.status == "ok"
    assert _max_rel(c.dataset, a.dataset, ("q",))["q"] > 1e-3  # the interconnections matter


def test_coordinator_runs_at_its_period_and_sees_the_last_applied_voltage(puma3):
    """HIER2 with K = 0 and a zero lower level: u = uff + coord, coord_i = -rho_i sign(e_q,i(t_kc)),
    rho_i = |u_i(t_kc^-)| (Bu = I): held for T_c = 10 control periods."""
    n, cr = 3, 10
    uff = np.random.default_rng(4).normal(size=(201, n))

    def make(n_s, n_c):
        S_rows = np.zeros((n, 3 * n))
        for i in range(n):
            S_rows[i, 3 * i] = 1.0
        return ControllerArrays(kind=HIER2, K=np.zeros((n, 3 * n)), S_rows=S_rows, sigma=np.ones((n, 3)),
                                G=np.zeros((n, n)), r0=np.zeros((n_s, n)), uff=uff[:n_s], eps=np.ones(n),
                                layer_gain=np.zeros(n), r0c=np.zeros((n_c, n)), Bu=np.eye(n),
                                eps_c=np.full(n, 1e-300))

    design = ArraysDesign(make, coordinator_period_s=cr * 1e-3)
    traj = cycloidal([0, 0, 0], [0.2, 0.2, -0.2], 0.1)
    res = simulate(puma3, design, Scenario(payload=0.0, duration=0.2), traj)
    ds = res.dataset
    np.testing.assert_allclose(ds["coord_time"].values, np.arange(21) * 0.01, rtol=0, atol=1e-15)
    coord = ds["coord"].values
    u = res["u"]
    # held: u - uff is the coordinator's output of the last coordinator sample, for cr control periods
    np.testing.assert_array_equal(res["u_cmd"], uff + np.repeat(coord, cr, axis=0)[:201])
    assert len(np.unique(coord[:, 1])) > 5  # it does change from one coordinator sample to the next
    # it reads the voltage applied just before t_kc and the error sign at t_kc
    hold = puma3.motors.resistance * res["i_a"][0]
    for kc in range(21):
        k = kc * cr
        u_before = hold if k == 0 else u[k - 1]
        e = res["q_meas"][k] - ds["q_d"].values[k]
        np.testing.assert_allclose(coord[kc], -np.abs(u_before) * np.sign(e), rtol=1e-15, atol=0)


def test_bad_combinations_raise_config_error(puma3, puma_design):
    with pytest.raises(ConfigError, match="trajectory has 1 joints"):
        simulate(puma3, puma_design, Scenario(duration=0.01), cycloidal([0.0], [1.0], 1.0))
    short = ArraysDesign(lambda n_s, n_c: linear_arrays(np.zeros((3, 3)), np.zeros((5, 3))))
    with pytest.raises(ConfigError, match="schedules r0/uff have 5 rows for 11 control samples"):
        simulate(puma3, short, Scenario(duration=0.01))
    wrong_n = ArraysDesign(lambda n_s, n_c: linear_arrays(np.zeros((2, 3)), np.zeros((n_s, 2))))
    with pytest.raises(ConfigError, match="controller is for 2 joints"):
        simulate(puma3, wrong_n, Scenario(duration=0.01))
    with pytest.raises(ConfigError, match="scenario: control_period: must be an integer multiple of step"):
        simulate(puma3, puma_design, Scenario(duration=0.012, step=3e-4))


@pytest.mark.parametrize(("fields", "named"), [
    ({"current_limit": 3.0}, "current_limit"),
    ({"sensing": "encoder", "observer": "filtered-difference"}, "sensing / observer"),
    ({"measurement_delay": 2e-4}, "measurement_delay"),
    ({"start": "bumpless"}, "start (a bumpless start)"),
])
def test_the_reference_refuses_what_it_does_not_model(puma3, puma_design, fields, named):
    """The numpy twin has no current limit, encoder, estimator, measurement delay or bumpless start: it says so
    instead of running a different loop than the engine's."""
    sc = Scenario(payload=5.0, duration=0.01, **fields)
    with pytest.raises(ConfigError, match="simulate_reference models the ideal-sensing loop") as info:
        simulate_reference(puma3, puma_design, sc, method="rk4")
    assert named in str(info.value)
