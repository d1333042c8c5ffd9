"""A study case with ``certify:`` end to end: the LMI certificate in the records, per-joint eta in the
``inside_eta`` rule, the ``eta_ratio`` figure and the certificate columns of a table."""

from __future__ import annotations

import json

import pytest

from manipctl.report.reproduce import run_study_file

#: puma3-hd, linear + feed-forward, the continuous-time certificate on sampled bounds (the case that holds
#: without a supply limit; the 40 V drive limit makes the voltage bound fail, which the claims check too).
STUDY = """\
id: 42
name: certify_e2e
title: LMI certificate of a study case
robot: puma3-hd
payload_range: [0, 2.5]
horizon: 1.0
step: 2.0e-4
cases:
  lin: {controller: linear, options: {feedforward: true}, label: linear + ff, loads: [2.5],
        certify: {bounds_method: sampled, margins: [0.1, 0.5, 30], control_period: 0}}
tables:
  - {name: certs, title: certificates, rows: case_label,
     columns: [{label: hd, select: {case: lin}, values: [cert.holds, cert.decay_rate, cert.eta, max_e_q]}]}
figures:
  - {file: fig9_01_eta_ratio, kind: eta_ratio, select: {case: lin}}
claims:
  - id: c1
    text: the simulated error of every joint is below its certified radius
    expect: none
    rule: {type: inside_eta, joints: all, select: {case: lin}}
  - id: c2
    text: the certificate's voltage bound stays within the drives' 40 V
    expect: none
    rule: {type: certificate, select: {case: lin}, require: [{field: u_bound_max, op: "<=", value: 40}]}
"""


@pytest.fixture(scope="module")
def result(tmp_path_factory):
    d = tmp_path_factory.mktemp("cert_study")
    f = d / "study.yaml"
    f.write_text(STUDY, encoding="utf-8")
    return run_study_file(f, d / "out", figure_workers=0, store_timeseries=False), d / "out"


def test_records_carry_the_lmi_certificate(result):
    res, _ = result
    rec = res.results[0].records[0]
    cert = rec.certificate
    assert cert["certificate"] == "lmi" and cert["bounds_method"] == "sampled"
    assert cert["bounds_rigorous"] is False
    assert len(cert["eta_joints"]) == 3 and cert["eta"] == max(cert["eta_joints"])
    # the inequalities verify and the set fits the region; the 40 V limit of puma3-hd's drives is exceeded
    assert cert["region_contains_ball"] is True
    assert cert["holds"] is False and "voltage bound" in cert["failure"]
    assert "thesis_holds" in cert and cert["thesis_holds"] is None  # the linear law has no thesis certificate


def test_claims_use_per_joint_radii_and_the_voltage_bound(result):
    res, _ = result
    claims = {c.claim.id: c for c in res.results[0].claims}
    c1 = claims["c1"].verdict
    assert len(c1.items) == 3  # one item per joint, each against its own eta
    assert all(it.value is not None and 0 < it.value < 1 for it in c1.items)
    assert claims["c1"].holds is False  # the certificate does not hold (voltage), so the rule does not either
    assert claims["c2"].holds is False


def test_figure_and_table_are_written(result):
    _, out = result
    assert (out / "figures" / "fig9_01_eta_ratio.png").stat().st_size > 10_000
    verdicts = json.loads((out / "verdicts.json").read_text(encoding="utf-8"))
    assert verdicts
    table = (out / "certs.md").read_text(encoding="utf-8")
    assert "holds" in table and "eta" in table and "linear + ff" in table
