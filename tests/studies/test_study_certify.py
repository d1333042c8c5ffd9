"""A study case with ``certify:`` end to end: the LMI certificate in the records, per-joint eta in the
``inside_eta`` rule, the ``eta_ratio`` figure and the certificate columns of a table; the certified payload
envelope a case asks for (``certify.envelope``) with the case's own settings."""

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
        certify: {bounds_method: sampled, margins: [0.1, 0.5, 30], control_period: 0, envelope: [0, 5]}}
tables:
  - {name: certs, title: certificates, rows: case_label,
     columns: [{label: hd, select: {case: lin},
                values: [cert.holds, cert.decay_rate, cert.eta, max_e_q, cert.envelope_hi]}]}
figures:
  - {file: fig9_01_eta_ratio, kind: eta_ratio, select: {case: lin}}
  - {file: fig9_02_envelope, kind: envelope, select: {case: lin}}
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


#: the envelope searches run by the study (payload_envelope's own search is tested in
#: tests/design/test_envelope.py; each of its evaluations is a whole certificate, so it is recorded here)
ENVELOPE_CALLS: list = []


#: the runner's progress events (a 'certify' event per certificate and per envelope evaluation)
EVENTS: list = []


def _recorded_envelope(robot, options, **kw):
    ENVELOPE_CALLS.append((robot, options, kw))
    for h in (5.0, 0.0, 2.5):
        kw["on_evaluation"](h)
    rows = [{"value": 5.0, "holds": False, "eta": None, "decay_rate": None, "failure": "no"},
            {"value": 0.0, "holds": True, "eta": [1e-3] * 3, "decay_rate": 20.0, "failure": ""},
            {"value": 2.5, "holds": True, "eta": [2e-3] * 3, "decay_rate": 20.0, "failure": ""}]
    return {"kind": "payload", "lo": kw["lo"], "hi": 3.125, "searched": [kw["lo"], kw["hi"]], "limited": True,
            "rows": rows}


@pytest.fixture(scope="module")
def result(tmp_path_factory):
    import manipctl.design.certify as certify_mod

    d = tmp_path_factory.mktemp("cert_study")
    f = d / "study.yaml"
    f.write_text(STUDY, encoding="utf-8")
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(certify_mod, "payload_envelope", _recorded_envelope)
        return run_study_file(f, d / "out", figure_workers=0, store_timeseries=False, progress=EVENTS.append), d / "out"


def test_the_envelope_is_searched_with_the_case_settings(result):
    res, _ = result
    assert len(ENVELOPE_CALLS) == 1  # once per design, not per record
    robot, options, kw = ENVELOPE_CALLS[0]
    rec = res.results[0].records[0]
    assert robot.name == "puma3-hd" and options.controller == "linear" and options.feedforward
    assert (kw["lo"], kw["hi"]) == (0.0, 5.0)
    assert kw["bounds_method"] == "sampled" and kw["form"] == "region" and kw["margins"] == (0.1, 0.5, 30.0)
    assert kw["continuous_time"] is True and kw["control_period"] is None  # control_period: 0
    assert kw["trajectory"].n == 3 and kw["samples"] > 0 and kw["workers"] is not None
    cert = rec.certificate
    assert (cert["envelope_lo"], cert["envelope_hi"], cert["envelope_limited"]) == (0.0, 3.125, True)
    assert cert["envelope_searched"] == [0.0, 5.0] and len(cert["envelope_rows"]) == 3


def test_certificates_and_envelope_evaluations_report_progress(result):
    """A certificate or an envelope search sits minutes on one case: each certificate and each evaluation of
    the search is a 'certify' progress event."""
    texts = [e.text for e in EVENTS if e.phase == "certify"]
    assert texts[0] == "study 42: certificate of linear + ff (sampled, region form)"
    assert texts[1:] == [f"study 42: linear + ff: envelope, certificate on [0, {h}] kg" for h in ("5", "0", "2.5")]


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
    assert (out / "figures" / "fig9_02_envelope.png").stat().st_size > 10_000
    report = (out / "report.md").read_text(encoding="utf-8") if (out / "report.md").exists() else ""
    assert "fig9_02_envelope.png" in report and "Certified payload envelope of each law" in report
    verdicts = json.loads((out / "verdicts.json").read_text(encoding="utf-8"))
    assert verdicts
    table = (out / "certs.md").read_text(encoding="utf-8")
    assert "holds" in table and "eta" in table and "linear + ff" in table
    assert "cert.envelope_hi" in table and "3.125" in table
