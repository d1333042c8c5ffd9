"""Ideal lines: a claim with ``ideal:`` is decided on its cases as they sense (an encoder here) and again on
ideal-sensing twins of them, as its own claim; parsing, the errors, and a short study end to end."""

from __future__ import annotations

import argparse
import csv
import json

import pytest

from manipctl.cli.studies import add_study_parsers, cmd_study
from manipctl.errors import ConfigError
from manipctl.studies.spec import study_from_text

#: Two cases with the encoder and its default observer, one claim with an ideal line; 0.6 s at 10 kg.
STUDY = """\
id: 42
name: tiny_ideal
title: Encoder by default, ideal sensing as its own line
robot: puma3
payload_range: [0, 20]
horizon: 0.6
step: 2.0e-4
scenario: {voltage_limit: 40, sensing: encoder, encoder_counts: 4000}
cases:
  linear: {controller: linear, label: linear baseline, loads: [10]}
  local: {controller: local, preset: documented, label: local, loads: [10]}
  lin_exact: {controller: linear, label: linear exact, loads: [10], scenario: {sensing: ideal, observer: null}}
claims:
  - id: t1
    text: the local law beats the linear baseline ten times
    expect: holds
    ideal: holds
    rule: {type: ratio, num: {case: local}, den: {case: linear}, value: max_e_q, op: "<=", threshold: 0.1}
  - id: t2
    text: the linear law with the encoder is within 50 % of the exact one
    expect: holds
    rule: {type: ratio, num: {case: linear}, den: {case: lin_exact}, value: max_e_q, op: within, threshold: 0.5}
"""


def test_the_ideal_line_is_its_own_claim_on_twin_cases():
    s = study_from_text(STUDY, "tiny.yaml")
    assert [c.id for c in s.claims] == ["t1", "t1-ideal", "t2"]
    line = s.claims[1]
    assert line.ideal_of == "t1" and line.expect == "holds" and line.text.startswith("Ideal sensing")
    assert line.rule.num.cases == ("local_ideal",) and line.rule.den.cases == ("linear_ideal",)
    assert s.claims[0].rule.num.cases == ("local",)  # the claim itself is unchanged
    twin = s.case("local_ideal")
    base = s.case("local")
    assert twin.scenario == {"sensing": "ideal", "observer": None} and twin.label == "local, ideal sensing"
    assert (twin.controller, twin.preset, twin.options, twin.loads) == (base.controller, base.preset, base.options,
                                                                         base.loads)
    assert "lin_exact_ideal" not in [c.name for c in s.cases]  # t2 has no ideal line


def test_paired_cases_are_renamed_too():
    text = STUDY.replace("rule: {type: ratio, num: {case: local}, den: {case: linear}, value: max_e_q,",
                         "rule: {type: ratio, pairs: [[local, linear], [lin_exact, linear]], value: max_e_q,")
    line = study_from_text(text, "tiny.yaml").claims[1]
    assert line.rule.pairs == (("local_ideal", "linear_ideal"), ("lin_exact", "linear_ideal"))


def test_a_twin_drops_the_case_s_own_sensing_fields():
    text = STUDY.replace("local: {controller: local, preset: documented, label: local, loads: [10]}",
                         "local: {controller: local, preset: documented, label: local, loads: [10], "
                         "scenario: {observer: filtered-difference, observer_cutoff: 200, noise_q: 1.0e-6}}")
    twin = study_from_text(text, "tiny.yaml").case("local_ideal")
    assert twin.scenario == {"noise_q": 1.0e-6, "sensing": "ideal", "observer": None}


@pytest.mark.parametrize("old, new, needle", [
    ("    ideal: holds\n", "    ideal: maybe\n", "claims[0].ideal: must be one of holds, fails, none"),
    ("scenario: {voltage_limit: 40, sensing: encoder, encoder_counts: 4000}", "scenario: {voltage_limit: 40}",
     "claims[t1].ideal: no case of the rule senses with an encoder"),
    ("  lin_exact:", "  local_ideal: {controller: local, label: taken, loads: [10]}\n  lin_exact:",
     "claims[t1].ideal: the ideal-sensing twin of case 'local' would be named 'local_ideal'"),
])
def test_bad_ideal_lines_are_named(old, new, needle):
    assert old in STUDY
    with pytest.raises(ConfigError) as exc:
        study_from_text(STUDY.replace(old, new), "tiny.yaml")
    assert needle in str(exc.value) and str(exc.value).startswith("tiny.yaml: ")


def test_an_ideal_line_end_to_end(tmp_path):
    f = tmp_path / "tiny.yaml"
    f.write_text(STUDY, encoding="utf-8")
    p = argparse.ArgumentParser(prog="manipctl")
    add_study_parsers(p.add_subparsers(dest="command", required=True))
    out = tmp_path / "out"
    assert cmd_study(p.parse_args(["study", str(f), "--out", str(out), "--no-progress"])) == 0
    rows = {r["case"]: r for r in csv.DictReader((out / "metrics.csv").open(encoding="utf-8"))}
    assert set(rows) == {"linear", "local", "lin_exact", "linear_ideal", "local_ideal"}
    verdicts = {c["id"]: c for c in json.loads((out / "verdicts.json").read_text(encoding="utf-8"))["claims"]}
    joints = ("waist", "shoulder", "elbow")

    def worst(num, den):
        return max(float(rows[num][f"max_e_q[{j}]"]) / float(rows[den][f"max_e_q[{j}]"]) for j in joints)

    assert verdicts["t1"]["decisive"]["value"] == pytest.approx(worst("local", "linear"), rel=1e-12)
    assert verdicts["t1-ideal"]["decisive"]["value"] == pytest.approx(worst("local_ideal", "linear_ideal"), rel=1e-12)
    # the two lines are different runs: the encoder moves the local law's error
    assert verdicts["t1"]["decisive"]["value"] != verdicts["t1-ideal"]["decisive"]["value"]
    # the twin of the linear case is the exact-sensing run the study already has (same scenario, same bits)
    assert [rows["linear_ideal"][f"max_e_q[{j}]"] for j in joints] == [rows["lin_exact"][f"max_e_q[{j}]"] for j in joints]
    folders = sorted(p.name for p in (out / "runs").iterdir())
    assert len(folders) == 4  # linear_ideal's run is lin_exact's, made once
    for name in folders:
        man = json.loads((out / "runs" / name / "manifest.json").read_text(encoding="utf-8"))
        sensing = man["scenario"].get("sensing", "ideal")  # manifests leave out default fields
        assert sensing == ("ideal" if name.endswith(("-ideal-10-kg", "lin-exact-10-kg")) else "encoder"), name
