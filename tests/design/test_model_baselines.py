"""The model-based baselines pd-gravity and computed-torque (methods §9.3), checked against their equations.

Each law evaluates the nominal arm model (the robot file at the middle of the design's payload range: 10 kg
on puma3 0-20 kg) at the measured state at every control sample.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from manipctl import serialization as ser
from manipctl.design import design
from manipctl.design.runtime import COMPUTED_TORQUE, PD_GRAVITY
from manipctl.design.types import ControllerDesign
from manipctl.errors import ConfigError
from manipctl.simulation import Scenario, simulate, simulate_batch
from manipctl.simulation.controllers import control_law, control_law_reference
from manipctl.simulation.engine import _normalised


@pytest.fixture(scope="module")
def baselines(puma3_decomposition):
    model, dec, traj = puma3_decomposition
    return (model, dec, traj, design(dec, "pd-gravity", traj, model=model),
            design(dec, "computed-torque", traj, model=model))


def _compiled(ca, k, xt, x):
    n = ca.n
    u, fl = np.empty(n), np.empty(n)
    control_law(ca.kind, *_normalised(ca.kernel_args()), int(k), np.asarray(xt, float), np.asarray(x, float),
                np.zeros(n), u, fl)
    return u


def test_pd_gravity_holds_the_arm_at_a_static_equilibrium(baselines):
    """Zero error, qd = 0, nominal payload = true payload: the law's voltage, held, gives the current
    u / R_a (di/dt = 0 at qd = 0) whose acceleration on the model (numpy) is zero."""
    model, dec, traj, pdg, _ct = baselines
    m0 = pdg.extra["nominal_payload"]
    assert m0 == 10.0 and pdg.kind == PD_GRAVITY
    ca = pdg.controller_arrays(np.arange(0.0, 1.0, 1e-3), None, traj)
    from manipctl.simulation.plant import motor_table

    np.testing.assert_array_equal(ca.m_mot, motor_table(model.motors))  # the simulator's motor-table layout
    rng = np.random.default_rng(3)
    mot = model.motors
    for _ in range(20):
        q = rng.uniform(-1.5, 1.5, 3)
        x = model.stack_state(q, np.zeros(3), np.zeros(3))
        u = _compiled(ca, int(rng.integers(0, 1000)), np.zeros(9), x)
        i_a = u / mot.resistance  # the armature current at rest with u applied (L di/dt = u - R i - K_b n qd = 0)
        qdd = model.acceleration_from_current(q, np.zeros(3), i_a, m0)
        g = model.gravity(q, m0)
        assert np.all(np.abs(qdd) <= 1e-12 * (1.0 + np.abs(g).max()))
        # and it is not the trivial zero: the arm needs tens of N m at the shoulder
        assert np.abs(g).max() > 1.0 and np.abs(u).max() > 0.05


def test_pd_gravity_is_the_pd_law_plus_the_gravity_voltage(baselines):
    model, dec, traj, pdg, _ct = baselines
    pd = design(dec, "pd", traj)
    np.testing.assert_array_equal(pdg.K_full, pd.K_full)
    ca = pdg.controller_arrays(np.arange(0.0, 1.0, 1e-3), None, traj)
    rng = np.random.default_rng(4)
    q = rng.uniform(-1, 1, 3)
    xt = rng.normal(size=9) * 1e-2
    x = model.stack_state(q, rng.normal(size=3), rng.normal(size=3))
    u = _compiled(ca, 10, xt, x)
    g_volt = model.motors.resistance * model.gravity(q, 10.0) / model.motors.K_r
    np.testing.assert_allclose(u, -pd.K_full @ xt + g_volt, rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("which", ["pd-gravity", "computed-torque"])
def test_the_compiled_law_equals_the_numpy_reference_at_random_states(baselines, which):
    """The compiled law (RNEA with its dual-number derivative) against the Lagrange-Euler reference with a
    finite-difference torque rate."""
    model, dec, traj, pdg, ct = baselines
    d = pdg if which == "pd-gravity" else ct
    times = np.arange(0.0, 3.0, 1e-3)
    ca = d.controller_arrays(times, None, traj)
    rng = np.random.default_rng(11)
    worst = 0.0
    for _ in range(200):
        k = int(rng.integers(0, len(times) + 5))
        q = rng.uniform(-2.0, 2.0, 3)
        x = model.stack_state(q, rng.uniform(-2, 2, 3), rng.uniform(-20, 20, 3))
        xt = rng.normal(size=9) * np.tile([1e-2, 1e-1, 1.0], 3)
        u = _compiled(ca, k, xt, x)
        u_ref, flags = control_law_reference(ca, k, xt, x, np.zeros(3))
        assert not flags.any()
        worst = max(worst, float(np.max(np.abs(u - u_ref) / (1.0 + np.abs(u_ref)))))
    assert worst < 1e-9, worst


def test_computed_torque_gains_match_the_linear_baselines_bandwidth(baselines):
    _model, dec, traj, _pdg, ct = baselines
    lin = design(dec, "linear", traj)
    omega = np.array([np.min(np.abs(np.real(s.closed_loop_poles))) for s in lin.subsystems])
    np.testing.assert_allclose(omega, 20.0, rtol=1e-9)  # the default poles (-20, -150, -250)
    gains = np.asarray(ct.extra["error_gains"])
    np.testing.assert_allclose(gains[:, 0], omega**2, rtol=1e-12)
    np.testing.assert_allclose(gains[:, 1], 2.0 * omega, rtol=1e-12)
    assert ct.kind == COMPUTED_TORQUE and not np.any(ct.K_full)


def test_computed_torque_on_the_exact_model_has_the_designed_error_dynamics(baselines):
    """Nominal payload = true payload (10 kg), T = 0.1 ms: from an initial angle error e0 (qd = 0, the current
    the law commands at t = 0) the error follows e_ddot + K_d e_dot + K_p e = 0, i.e. with both poles at
    -omega: e(t) = e0 (1 + omega t) exp(-omega t), while the arm follows the thesis move. (Without the
    L_a di/dt term the double pole would split into -16.4 and -28.2: the current's 3 ms lag.)"""
    model, dec, traj, _pdg, ct = baselines
    w = 20.0
    q00 = traj.evaluate(np.array([0.0])).q[0]
    runs = []
    for e0 in (np.array([0.02, -0.015, 0.01]), np.zeros(3)):
        q0 = q00 + e0
        # the current the law commands at t = 0: v = qdd_d(0) - K_p e0 (qdd_d(0) = 0 on the cycloidal move)
        i0 = model.current_from_acceleration(q0, np.zeros(3), -(w * w) * e0, 10.0)
        sc = Scenario(payload=10.0, duration=0.5, step=1e-4, control_period=1e-4,
                      initial_state=tuple(model.stack_state(q0, np.zeros(3), i0)))
        r = simulate(model, ct, sc, traj)
        assert r.status == "ok"
        runs.append(np.asarray(r["e_q"]))
    t = np.asarray(r.time)
    e0 = np.array([0.02, -0.015, 0.01])
    ref = e0[None, :] * ((1.0 + w * t) * np.exp(-w * t))[:, None]
    # the run itself: the designed response to 0.3 % of e0 (measured 0.03-0.13 %)
    assert np.all(np.abs(runs[0] - ref) <= 3e-3 * np.abs(e0)[None, :]), np.abs(runs[0] - ref).max(axis=0) / np.abs(e0)
    # the forced part (the same run from zero error: the zero-order hold's residual, ~1e-5 rad) removed, the free
    # response to 0.1 % of e0 (measured 0.02-0.06 %) and its decay rate: log(e / (1 + w t)) falls with slope -w
    free = runs[0] - runs[1]
    assert np.abs(runs[1]).max() < 5e-5
    assert np.all(np.abs(free - ref) <= 1e-3 * np.abs(e0)[None, :]), np.abs(free - ref).max(axis=0) / np.abs(e0)
    sel = (t > 0.02) & (t < 0.3)
    for j in range(3):
        slope = np.polyfit(t[sel], np.log(free[sel, j] / e0[j] / (1.0 + w * t[sel])), 1)[0]
        assert abs(slope + w) < 0.01 * w, (j, slope)


def test_computed_torque_with_the_wrong_payload_leaves_the_gravity_error(baselines):
    """The law is only as good as its model: at 20 kg (nominal 10 kg) the shoulder error is the
    mismatch torque over K_p H, tens of mrad, against a fraction of a mrad at the nominal payload."""
    model, _dec, traj, _pdg, ct = baselines
    sc = Scenario(payload=20.0, duration=2.5, step=2e-4)
    e20 = np.abs(np.asarray(simulate(model, ct, sc, traj)["e_q"])).max(axis=0)
    e10 = np.abs(np.asarray(simulate(model, ct, Scenario(payload=10.0, duration=2.5, step=2e-4), traj)["e_q"])).max(axis=0)
    assert e10.max() < 1e-3 and e20[1] > 10 * e10[1]


@pytest.mark.parametrize("which", ["pd-gravity", "computed-torque"])
def test_the_designs_round_trip(baselines, which):
    _model, _dec, traj, pdg, ct = baselines
    d = pdg if which == "pd-gravity" else ct
    data = json.loads(json.dumps(d.to_data()))
    again = ControllerDesign.from_data(data)
    assert again.content_hash() == d.content_hash()
    assert again.controller == which and again.kind == d.kind
    times = np.arange(0.0, 0.5, 1e-3)
    a, b = d.controller_arrays(times, None, traj), again.controller_arrays(times, None, traj)
    for x, y in zip(a.kernel_args(), b.kernel_args()):
        if isinstance(x, np.ndarray):
            assert x.tobytes() == y.tobytes()
        else:
            assert x == y
    desc = d.to_dict()
    assert desc["kernel"] == which and desc["certificate_holds"] is None
    assert ser.canonical_json(d.to_data()) == ser.canonical_json(again.to_data())


def test_a_feed_forward_is_refused(baselines):
    model, dec, traj, _pdg, _ct = baselines
    for name in ("pd-gravity", "computed-torque"):
        with pytest.raises(ConfigError, match="feedforward"):
            design(dec, name, traj, model=model, feedforward=True)
        with pytest.raises(ConfigError, match="model"):
            design(dec, name, traj)


def test_batches_run_one_scenario_per_thread_and_refuse_lanes(baselines):
    model, _dec, traj, _pdg, ct = baselines
    base = Scenario(duration=0.5, step=2e-4)
    rows = simulate_batch(model, ct, [0.0, 20.0], traj, base_scenario=base)
    for row, m in zip(rows, (0.0, 20.0)):
        single = simulate(model, ct, Scenario(payload=m, duration=0.5, step=2e-4), traj)
        from manipctl.results.metrics import compute_metrics

        assert row["status"] == "ok"
        assert row["max_e_q"] == compute_metrics(single)["max_e_q"]  # the single run's kernel: the same bits
    with pytest.raises(ConfigError, match="computed-torque"):
        simulate_batch(model, ct, [0.0], traj, base_scenario=base, lanes=True)


def test_cli_design_and_simulate_both_baselines(cli):
    for name in ("pd-gravity", "computed-torque"):
        code, out, err = cli("design", "puma3", "--controller", name, "--samples", "1000", "--json")
        assert code == 0, err
        d = json.loads(out)
        assert d["controller"] == name and d["kernel"] == name and d["certificate_holds"] is None
        code, out, err = cli("simulate", "puma3", "--controller", name, "--samples", "1000", "--payload", "10",
                             "--duration", "0.5", "--json")
        assert code == 0, err
        s = json.loads(out)
        assert s["status"] == "ok" and s["controller"] == name and len(s["max_abs_error"]) == 3


def test_cli_bad_input_names_the_field(cli):
    code, out, err = cli("design", "puma3", "--controller", "computed-torque", "--feedforward", "--samples", "1000")
    assert code == 2
    assert "feedforward" in err and "Traceback" not in err
    assert len(err.strip().splitlines()) == 1 and err.startswith("error: ")


def test_cli_a_saved_design_reruns_to_the_bit(cli, tmp_path):
    out = tmp_path / "run"
    code, first, err = cli("simulate", "puma3", "--controller", "computed-torque", "--samples", "1000", "--payload",
                           "20", "--duration", "0.3", "--out", out, "--json")
    assert code == 0, err
    code, again, err = cli("simulate", "puma3", "--design", out, "--payload", "20", "--duration", "0.3", "--json")
    assert code == 0, err
    a, b = json.loads(first), json.loads(again)
    assert a["design_hash"] == b["design_hash"] and a["max_abs_error"] == b["max_abs_error"]


def test_export_refuses_a_model_based_law_by_name(cli, tmp_path):
    """No per-joint C law carries the nominal model: exporting a saved pd-gravity run is bad input that says
    why (exit 2, one line), not an internal 'unknown law kind'."""
    run = tmp_path / "run"
    code, _, err = cli("simulate", "puma3", "--controller", "pd-gravity", "--samples", "1000", "--duration", "0.05",
                       "--out", run, "--json")
    assert code == 0, err
    code, _, err = cli("export", run, "--target", "c", "--out", tmp_path / "exp")
    assert code == 2 and len(err.strip().splitlines()) == 1 and "Traceback" not in err
    assert "'pd-gravity'" in err and "nominal model" in err and "unknown law kind" not in err
    assert not (tmp_path / "exp").exists()
