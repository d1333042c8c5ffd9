"""Batches: one compiled call over scenarios. The one-scenario-per-thread path (``lanes=False``, and any
batch with a model-B plant) equals single runs bit for bit, serial or parallel; the lane path (the
default for model-A batches) equals them to round-off (tests/simulation/test_lanes.py, LANE_RTOL)."""

from __future__ import annotations

import numpy as np
import pytest
from simulation_support import LinearDesign

from manipctl.errors import ConfigError
from manipctl.results.metrics import METRIC_NAMES, compute_metrics, metrics_table
from manipctl.simulation import ParameterScale, Scenario, simulate, simulate_batch


@pytest.fixture(scope="module")
def scenarios():
    return [
        Scenario(payload=0.0, duration=1.0),
        Scenario(payload=12.0, duration=1.0, noise_q=1e-4, noise_qdd=0.1, seed=7, quantization=1e-5),
        Scenario(payload=20.0, duration=1.0, delay=True, voltage_limit=10.0),
        Scenario(payload=5.0, duration=1.0, payload_change=(0.5, 15.0), perturbation=0.5),
        Scenario(payload=8.0, duration=1.0, parameter_scale=ParameterScale(link_mass=1.2, resistance=0.9)),
        Scenario(payload=20.0, duration=1.0, current_limit=(10.0, 4.5, 10.0)),  # the shoulder's drive saturates
    ]


LANE_RTOL = 1e-9  # lane path vs single runs: round-off only (see tests/simulation/test_lanes.py)


def _same(row, single):
    for name in METRIC_NAMES:
        assert row[name] == single[name], name  # exact equality of the floats (None for non-finite)
    assert row["status"] == single["status"] and row["n_samples"] == single["n_samples"]


def _close(row, single):
    for name in METRIC_NAMES:
        a = np.array(row[name] if isinstance(row[name], list) else [row[name]], dtype=float)
        b = np.array(single[name] if isinstance(single[name], list) else [single[name]], dtype=float)
        np.testing.assert_allclose(a, b, rtol=LANE_RTOL, atol=1e-12, equal_nan=True, err_msg=name)
    assert row["status"] == single["status"] and row["n_samples"] == single["n_samples"]


def test_batch_metrics_equal_single_runs_bit_for_bit(puma3, puma_design, scenarios):
    rows = simulate_batch(puma3, puma_design, scenarios)  # a model-B scenario: the per-scenario path
    assert [r["index"] for r in rows] == list(range(len(scenarios)))
    for row, sc in zip(rows, scenarios):
        single = simulate(puma3, puma_design, sc)
        _same(row, compute_metrics(single))
        assert row["payload"] == sc.payload and row["seed"] == sc.seed
    serial = simulate_batch(puma3, puma_design, scenarios, parallel=False)
    for a, b in zip(rows, serial):
        _same(a, b)
    # and the scenarios really differ
    assert len({r["max_e_q"][1] for r in rows}) == len(rows)
    assert rows[-1]["current_limit_exceeded"] is True and rows[-1]["peak_current"][1] == 4.5
    assert not any(r["current_limit_exceeded"] for r in rows[:-1])
    # the same model-A scenarios in lanes: round-off close to the single runs
    lanes = simulate_batch(puma3, puma_design, [sc for sc in scenarios if sc.perturbation is None], lanes=True)
    for row, single in zip(lanes, [r for r, sc in zip(rows, scenarios) if sc.perturbation is None]):
        _close(row, single)


def test_batch_of_payloads_and_parameter_scales(puma3, puma_design):
    base = Scenario(duration=1.0, noise_q=1e-5, seed=2)
    rows = simulate_batch(puma3, puma_design, np.array([0.0, 10.0, 20.0]), base_scenario=base)
    assert [r["payload"] for r in rows] == [0.0, 10.0, 20.0]
    single = compute_metrics(simulate(puma3, puma_design, base.with_(payload=10.0)))
    _close(rows[1], single)
    _same(simulate_batch(puma3, puma_design, np.array([10.0]), base_scenario=base, lanes=False)[0], single)
    # joint-2 error grows with the load (gravity), as the baseline should show
    e2 = [r["max_e_q"][1] for r in rows]
    assert e2[0] < e2[1] < e2[2]
    scales = [None, ParameterScale(link_mass=(1.0, 1.5, 1.0)), ParameterScale(motor_constant=0.8)]
    rows_s = simulate_batch(puma3, puma_design, [base.with_(payload=10.0)] * 3, parameter_scales=scales)
    _close(rows_s[0], single)
    for r, ps in zip(rows_s[1:], scales[1:]):
        _close(r, compute_metrics(simulate(puma3, puma_design, base.with_(payload=10.0, parameter_scale=ps))))
        assert r["max_e_q"] != rows_s[0]["max_e_q"]
    table = metrics_table(rows)
    assert len(table) == 3 and "max_e_q[shoulder]" in list(table.columns)


def test_batch_reports_divergence_per_scenario(puma3, puma_design):
    bad = LinearDesign(K_blocks=-0.3 * puma_design.K_blocks)
    rows = simulate_batch(puma3, bad, [Scenario(payload=0.0), Scenario(payload=20.0, divergence_error=0.5)])
    singles = [simulate(puma3, bad, sc) for sc in (Scenario(payload=0.0), Scenario(payload=20.0, divergence_error=0.5))]
    for r, s in zip(rows, singles):
        assert r["status"] == "diverged" == s.status
        assert r["message"] == s.message and r["diverged_at"] == s.diverged_at
        _close(r, compute_metrics(s))


def test_batch_needs_one_time_grid(puma3, puma_design):
    with pytest.raises(ConfigError, match=r"scenarios\[1\]\.duration: a batch shares one time grid"):
        simulate_batch(puma3, puma_design, [Scenario(duration=1.0), Scenario(duration=2.0)])
    with pytest.raises(ConfigError, match=r"scenarios\[1\]\.step"):
        simulate_batch(puma3, puma_design, [Scenario(duration=1.0), Scenario(duration=1.0, step=2e-4)])
    with pytest.raises(ConfigError, match="the batch is empty"):
        simulate_batch(puma3, puma_design, [])
    with pytest.raises(ConfigError, match="parameter_scales: 1 entries for 2 scenarios"):
        simulate_batch(puma3, puma_design, np.array([0.0, 1.0]), parameter_scales=[None])
