"""Study 20 (payload pick-up during the move): the packaged file parses and plans, and a reduced copy runs end
to end with the pick-up metrics in its records, its table and its claims."""

from __future__ import annotations

import math

import numpy as np
import pytest

from manipctl.report.reproduce import run_study_file
from manipctl.results.pickup import pickup_metrics
from manipctl.studies.runner import plan_study, check_plan
from manipctl.studies.spec import beyond_study_files, load_packaged_studies, load_study


def _packaged():
    (f,) = [f for f in beyond_study_files() if f.name == "s20_pickup.yaml"]
    return load_study(f)


def test_the_packaged_study_parses_and_plans():
    s = _packaged()
    assert (s.id, s.slug) == (20, "s20_pickup") and s.robot == "puma3"
    assert s.payload_range == (0.0, 20.0)
    assert any(st.id == 20 for st in load_packaged_studies())
    planned = plan_study(s, quick=True)
    assert check_plan(s, planned) == []
    # every law starts empty and picks up 2.5, 10 or 20 kg at t = 1.0 s of a 3 s run, 40 V supply, 1 ms loop
    assert {p.scenario.payload_change for p in planned} == {(1.0, 2.5), (1.0, 10.0), (1.0, 20.0)}
    assert all(p.params["payload"] == 0.0 and p.scenario.voltage_limit == 40 for p in planned)
    assert all(p.options.control_period_s == 1e-3 for p in planned)
    controllers = {p.options.controller for p in planned}
    assert controllers == {"linear", "matched-linear", "local", "global", "centralized", "hier1", "hier2"}
    # each law at each of the three loads
    assert len(planned) == 8 * 3


#: Two laws, one pick-up (20 kg at 0.4 s), a 0.8 s run: the runner machinery, not the study's numbers.
STUDY = """\
id: 43
name: pickup_e2e
title: Pick-up metrics end to end
robot: puma3
payload_range: [0, 20]
horizon: 0.8
step: 2.0e-4
control_period: 1.0e-3
scenario: {voltage_limit: 40}
cases:
  linear: {controller: linear, label: linear baseline, loads: [0], scenario: {payload_change: [0.4, 20]}}
  local: {controller: local, preset: documented, options: {feedforward: true}, label: local + ff, loads: [0],
          scenario: {payload_change: [0.4, 20]}}
  still: {controller: linear, label: linear baseline, loads: [0]}
tables:
  - {name: pickup, title: pick-up, rows: case_label,
     columns: [{label: "20 kg", select: {case: [linear, local]}, values: [max_e_q_after_change, recovery_time]}]}
figures:
  - {file: fig_pickup_bar, kind: bar, metrics: [max_e_q_after_change], select: {case: [linear, local]}}
claims:
  - id: p1
    text: the local law's peak error after the pick-up is below the linear baseline's
    expect: none
    rule: {type: ratio, pairs: [[local, linear]], value: max_e_q_after_change, op: "<", threshold: 1.0}
  - id: p2
    text: the local law recovers within 0.4 s
    expect: none
    rule: {type: bound, select: {case: local}, value: recovery_time, op: "<=", threshold: 0.4}
"""


@pytest.fixture(scope="module")
def result(tmp_path_factory):
    d = tmp_path_factory.mktemp("pickup_study")
    f = d / "study.yaml"
    f.write_text(STUDY, encoding="utf-8")
    return run_study_file(f, d / "out", figure_workers=0, store_timeseries=False), d / "out"


def test_records_carry_the_pickup_metrics_of_their_time_series(result):
    res, _ = result
    recs = {r.planned.case: r for r in res.results[0].records}
    for name in ("linear", "local"):
        r = recs[name]
        assert r.status == "ok"
        t = np.asarray(r.result.time)
        e = np.asarray(r.result["e_q"])
        expected = pickup_metrics(t, e, 0.4)
        assert r.metrics["max_e_q_after_change"] == expected["max_e_q_after_change"]
        assert r.metrics["recovery_time"] == expected["recovery_time"]
        assert len(r.metrics["recovery_time"]) == 3
        k0 = int(np.searchsorted(t, 0.4))
        np.testing.assert_array_equal(r.metrics["max_e_q_after_change"], np.max(np.abs(e[k0:]), axis=0))
        assert all(v == math.inf or 0 <= v <= 0.4 + 1e-9 for v in r.metrics["recovery_time"])
    # a run without a payload change has no pick-up values
    assert "recovery_time" not in recs["still"].metrics


def test_claims_are_judged_on_the_new_values(result):
    res, out = result
    claims = {c.claim.id: c for c in res.results[0].claims}
    recs = {r.planned.case: r for r in res.results[0].records}
    p1 = claims["p1"].verdict
    assert len(p1.items) == 3
    ratio = np.array(recs["local"].metrics["max_e_q_after_change"]) / np.array(recs["linear"].metrics["max_e_q_after_change"])
    assert claims["p1"].holds == bool(np.all(ratio < 1.0))
    rt = np.array(recs["local"].metrics["recovery_time"])
    assert claims["p2"].holds == bool(np.all(rt <= 0.4))
    table = (out / "pickup.md").read_text(encoding="utf-8")
    assert "local + ff" in table and "recovery_time" in table
    assert (out / "figures" / "fig_pickup_bar.png").stat().st_size > 5_000
