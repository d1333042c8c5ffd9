"""Metric definitions on a hand-made run, and on-the-fly vs stored computation."""

from __future__ import annotations

import numpy as np
import pytest

from manipctl.results.metrics import METRIC_NAMES, compute_metrics
from manipctl.results.simresult import SimResult, build_result
from manipctl.simulation import Scenario, simulate


def _result(e_q, u, flags, sat, tc=0.1):
    n_t, n = e_q.shape
    z = np.zeros((n_t, n))
    log = {"q": e_q + 1.0, "qd": z + 0.5, "qdd": z, "i_a": z, "q_meas": e_q + 1.0, "qd_meas": z, "qdd_meas": z,
           "u": u, "u_cmd": u, "outside_layer": flags, "saturated": sat}
    xd = np.zeros((n_t, 4, n))
    xd[:, 0] = 1.0
    xd[:, 1] = 0.25
    xd[:, 2] = -2.0
    return build_result(status="ok", message="", diverged_at=None, cause_code=0, times=np.arange(n_t) * tc,
                        joints=["a", "b"], log=log, xd=xd, coord_times=np.zeros(0), coord=np.zeros((0, n)),
                        scenario={}, design={}, robot={}, seed=0, wall_time_s=0.0, attrs={"control_period": tc})


def test_metric_definitions_by_hand():
    e_q = np.array([[0.0, 1.0], [1.0, 1.0], [-2.0, 1.0], [0.5, 1.0], [0.25, 1.0]])
    u = np.array([[0.0, 3.0], [1.0, 3.0], [-1.0, 3.0], [1.0, 3.0], [1.0, 3.0]])
    flags = np.array([[1, 0], [1, 0], [0, 0], [1, 0], [0, 0]], dtype=float)
    sat = np.array([[0, 1], [0, 1], [1, 1], [1, 1], [0, 1]], dtype=float)
    m = compute_metrics(_result(e_q, u, flags, sat))
    assert m["joints"] == ["a", "b"] and m["n_samples"] == 5
    assert m["max_e_q"] == [2.0, 1.0]
    assert m["rms_e_q"] == pytest.approx([np.sqrt(5.3125 / 5), 1.0])
    assert m["final_e_q"] == [0.25, 1.0]
    assert m["max_e_qd"] == [0.25, 0.25] and m["final_e_qd"] == [0.25, 0.25]
    assert m["max_e_qdd"] == [2.0, 2.0] and m["rms_e_qdd"] == [2.0, 2.0]
    assert m["max_u"] == [1.0, 3.0] and m["rms_u"] == pytest.approx([np.sqrt(0.8), 3.0])
    assert m["frac_saturated"] == [0.4, 1.0]
    assert m["time_outside"] == pytest.approx([0.3, 0.0])
    assert m["layer_exits"] == [2.0, 0.0]  # starts outside (1), re-exits at k = 3 (2)
    assert m["tv_u_per_s"] == pytest.approx([5.0 / 0.4, 0.0])  # |1| + |-2| + |2| + 0 over 4 periods
    assert set(METRIC_NAMES) <= set(m) and m["units"]["tv_u_per_s"] == "V/s"


def test_result_metrics_match_the_loops_accumulator(puma3_model, quick_design):
    res = simulate(puma3_model, quick_design, Scenario(payload=10.0, duration=0.5, voltage_limit=5.0))
    m = res.metrics()
    ds = res.dataset
    np.testing.assert_array_equal(m["max_e_q"], np.abs(ds["e_q"].values).max(axis=0))
    np.testing.assert_allclose(m["rms_u"], np.sqrt((ds["u"].values ** 2).mean(axis=0)), rtol=1e-14)
    np.testing.assert_allclose(m["frac_saturated"], ds["saturated"].values.mean(axis=0), rtol=1e-15)
    tv = np.abs(np.diff(ds["u"].values, axis=0)).sum(axis=0) / 0.5
    np.testing.assert_allclose(m["tv_u_per_s"], tv, rtol=1e-12)
    assert isinstance(res, SimResult) and res.ok and res.summary()["status"] == "ok"
