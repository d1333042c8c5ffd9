"""Metrics once: a simulated run's metrics are the simulation loop's own accumulator (finalised, the time
series not read again), and recomputing them from the stored time series gives the same numbers."""

from __future__ import annotations

import json

import numpy as np
import pytest
from simulation_support import LinearDesign

from manipctl.design import design
from manipctl.results.metrics import METRIC_NAMES, compute_metrics, metrics_from_series
from manipctl.simulation import Scenario, simulate

TUNED = dict(bounds="ratio", error_scaling=100.0, boundary_layer="sampled")


@pytest.fixture(scope="module")
def designs(puma3_decomposition):
    _, dec, traj = puma3_decomposition
    return {c: design(dec, c, traj, **TUNED) for c in ("local", "hier2", "centralized")}


def _assert_equal_to_round_off(a, b):
    assert a["status"] == b["status"] and a["n_samples"] == b["n_samples"] and a["joints"] == b["joints"]
    for name in METRIC_NAMES:
        x = np.array([np.nan if v is None else v for v in a[name]], dtype=float)
        y = np.array([np.nan if v is None else v for v in b[name]], dtype=float)
        np.testing.assert_allclose(x, y, rtol=1e-14, atol=0.0, equal_nan=True, err_msg=name)


@pytest.mark.parametrize("kind", ["local", "hier2", "centralized"])
@pytest.mark.parametrize("features", [
    {},
    dict(noise_q=1e-4, noise_qd=1e-3, noise_qdd=0.05, seed=4, quantization=2e-5),
    dict(delay=True, voltage_limit=8.0, payload_change=(0.2, 18.0)),
    dict(perturbation=0.5),
])
def test_the_loops_accumulator_is_the_metric_source_and_equals_the_time_series(puma3, designs, kind, features):
    res = simulate(puma3, designs[kind], Scenario(payload=9.0, duration=0.4, **features))
    acc = res._accumulator  # the loop's, handed to the result
    assert acc.shape[1] == puma3.n and not acc.flags.writeable
    m = compute_metrics(res)
    assert type(res.__dict__["_dataset_value"]).__name__ == "_PendingDataset"  # no Dataset was assembled
    again = metrics_from_series(res)  # the stored time series, through the same accumulate()
    _assert_equal_to_round_off(m, again)
    assert json.dumps(m) == json.dumps(again)  # in fact bit for bit: the loop accumulates what it logs
    assert m == res.metrics()


def test_a_diverged_run_has_the_metrics_of_its_valid_samples(puma3, puma_design):
    bad = LinearDesign(K_blocks=-0.3 * puma_design.K_blocks)
    res = simulate(puma3, bad, Scenario(payload=20.0, duration=1.0, divergence_error=0.5))
    assert res.status == "diverged"
    m = compute_metrics(res)
    assert m["n_samples"] == res["q"].shape[0] < 1001
    assert json.dumps(m) == json.dumps(metrics_from_series(res))


def test_a_result_without_the_accumulator_reads_its_time_series(puma3, puma_design):
    from dataclasses import replace

    res = simulate(puma3, puma_design, Scenario(payload=3.0, duration=0.2, voltage_limit=6.0))
    plain = replace(res)  # a copy of the fields only (as a stored run): no accumulator
    assert getattr(plain, "_accumulator", None) is None
    assert json.dumps(compute_metrics(plain)) == json.dumps(compute_metrics(res))
