"""The effort split u = u_ff + u_linear + u_robust of a run, and its chattering measure."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from manipctl.cli import main
from manipctl.design import design
from manipctl.results.effort import EFFORT_NAMES, effort_metrics, effort_split
from manipctl.simulation import Scenario, simulate

TUNED = dict(bounds="ratio", error_scaling=100.0, boundary_layer="sampled")
SC = Scenario(payload=10.0, duration=2.5, step=2e-4, voltage_limit=40.0)


@pytest.fixture(scope="module")
def runs(puma3_decomposition):
    model, dec, traj = puma3_decomposition
    designs = {"linear": design(dec, "linear", traj, **TUNED), "local": design(dec, "local", traj, **TUNED),
               "local_ff": design(dec, "local", traj, feedforward=True, **TUNED),
               # thesis eps x 0.001 with a constant layer: the local law that chatters (study 5)
               "chatter": design(dec, "local", traj, bounds="ratio", error_scaling=100.0,
                                 eps=(0.25e-3, 0.2e-3, 0.54e-3))}
    return {k: (d, simulate(model, d, SC, traj)) for k, d in designs.items()}


def test_the_parts_add_up_and_the_linear_law_has_no_robust_part(runs):
    for label, (d, r) in runs.items():
        p = effort_split(r, d)
        np.testing.assert_allclose(p["u_ff"] + p["u_start"] + p["u_linear"] + p["u_robust"], p["u_cmd"], rtol=0,
                                   atol=1e-9)
    d, r = runs["linear"]
    p = effort_split(r, d)
    assert np.abs(p["u_robust"]).max() <= 1e-9 * np.abs(p["u_cmd"]).max()
    assert not np.any(p["u_ff"])  # no feed-forward in this design


def test_inside_the_layer_the_robust_part_is_minus_g_s(runs):
    d, r = runs["local"]
    p = effort_split(r, d)
    assert not np.asarray(r["outside_layer"]).any()
    xm = np.stack([np.asarray(r[v]) for v in ("q_meas", "qd_meas", "qdd_meas")], axis=2)
    xd = np.stack([np.asarray(r[v]) for v in ("q_d", "qd_d", "qdd_d")], axis=2)
    s = (xm - xd).reshape(len(r.time), -1) @ np.asarray(d.S_rows).T
    expected = -np.asarray(d.layer_gain)[None, :] * s
    np.testing.assert_allclose(p["u_robust"], expected, rtol=1e-9, atol=1e-9 * np.abs(expected).max())
    m = effort_metrics(r, d)
    # without feed-forward the robust (high-gain) term carries most of the feedback: measured 7.7/14/5.0 V RMS
    # against 0.47/0.67/0.29 V for K_i x~
    assert all(rr > 5 * rl for rr, rl in zip(m["rms_u_robust"], m["rms_u_linear"]))


def test_a_bumpless_start_offset_is_its_own_part_not_robust_effort(puma3_decomposition, runs):
    # the bumpless start adds the constant u0 = R_a i_a(0) + K_b n qd(0) to every output: the linear law still
    # has no robust part, and u_start is that voltage, computed here from the run's own initial state
    model, _, traj = puma3_decomposition
    d = runs["linear"][0]
    r = simulate(model, d, dataclasses.replace(SC, start="bumpless", duration=0.5), traj)
    p = effort_split(r, d)
    m = model.motors
    u0 = (np.asarray(m.resistance) * np.asarray(r["i_a"])[0] + np.asarray(m.back_emf_joint) * np.asarray(r["qd"])[0])
    assert np.abs(u0).max() > 1.0  # measured 0 / 4.97 / 0.26 V at 10 kg: the shoulder is held against gravity
    np.testing.assert_allclose(p["u_start"], np.broadcast_to(u0, p["u_cmd"].shape), rtol=1e-12, atol=0)
    np.testing.assert_allclose(p["u_ff"] + p["u_start"] + p["u_linear"] + p["u_robust"], p["u_cmd"], rtol=0,
                               atol=1e-9)
    assert np.abs(p["u_robust"]).max() <= 1e-9 * np.abs(p["u_cmd"]).max()
    em = effort_metrics(r, d)
    np.testing.assert_allclose(em["peak_u_start"], np.abs(u0), rtol=1e-12)
    assert not any(effort_metrics(*runs["linear"][::-1])["peak_u_start"])  # a start at rest has none


def test_feed_forward_takes_over_the_effort(runs):
    m_ff = effort_metrics(*runs["local_ff"][::-1])
    m = effort_metrics(*runs["local"][::-1])
    assert all(f > 0 for f in m_ff["rms_u_ff"]) and not any(m["rms_u_ff"])
    # what the feedback still does shrinks with the feed-forward on (TV of u - u_ff per second)
    assert all(a < b for a, b in zip(m_ff["tv_feedback_per_s"], m["tv_feedback_per_s"]))


def test_the_chattering_measure_tells_a_chattering_law_apart(runs):
    smooth = effort_metrics(*runs["local"][::-1])
    chatter = effort_metrics(*runs["chatter"][::-1])
    # measured: 1e-11 to 1e-9 of the feedback power above the servo bandwidth for the smooth law, 0.6 to 0.9
    # for the chattering one
    assert max(smooth["hf_feedback_fraction"]) < 1e-6
    assert min(chatter["hf_feedback_fraction"]) > 0.3
    assert all(c > 100 * s for c, s in zip(chatter["tv_feedback_per_s"], smooth["tv_feedback_per_s"]))
    assert all(b > 0 for b in smooth["servo_bandwidth_hz"])


def test_simulate_json_reports_the_effort_split(capsys):
    code = main(["simulate", "puma3", "--controller", "local", "--bounds", "ratio", "--error-scaling", "100",
                 "--boundary-layer", "sampled", "--samples", "1000", "--duration", "0.5", "--step", "5e-4",
                 "--json"])
    out = json.loads(capsys.readouterr().out)
    assert code == 0
    eff = out["effort"]
    assert set(EFFORT_NAMES) <= set(eff) and eff["joints"] == ["waist", "shoulder", "elbow"]
    assert all(len(eff[k]) == 3 for k in EFFORT_NAMES)
