"""Bad study files: every problem is a ConfigError that names the file and the field."""

from __future__ import annotations

import textwrap

import pytest

from manipctl.errors import ConfigError
from manipctl.studies.runner import Runner
from manipctl.studies.spec import load_study

GOOD = """\
id: 40
name: tiny
title: A tiny study
robot: puma3
payload_range: [0, 20]
horizon: 0.5
scenario: {voltage_limit: 40}
cases:
  linear: {controller: linear, loads: [10]}
  local: {controller: local, preset: documented, loads: [10]}
figures:
  - {file: fig9_01_tiny, kind: timeseries, variable: e_q, select: {case: [linear, local]}}
claims:
  - id: t1
    text: local beats linear
    rule: {type: ratio, num: {case: local}, den: {case: linear}, value: max_e_q, op: "<=", threshold: 0.5}
"""


def write(tmp_path, text: str, name: str = "study.yaml"):
    p = tmp_path / name
    p.write_text(textwrap.dedent(text), encoding="utf-8")
    return p


def problems_of(tmp_path, text: str) -> str:
    with pytest.raises(ConfigError) as exc:
        load_study(write(tmp_path, text))
    return str(exc.value)


def test_the_good_file_loads(tmp_path):
    s = load_study(write(tmp_path, GOOD))
    assert s.id == 40 and [c.name for c in s.cases] == ["linear", "local"]
    assert s.claims[0].expect == "holds"  # a user's claim is expected to hold unless it says otherwise


@pytest.mark.parametrize("old, new, needles", [
    ("name: tiny", "name: tiny\ncolour: blue", ["study.yaml: colour: unknown field"]),
    ("id: 40", "id: -3", ["study.yaml: id: must be an integer >= 1"]),
    ("controller: linear,", "controller: lineer,", ["cases.linear.controller: must be one of"]),
    ("preset: documented,", "preset: documented, options: {bounds: rato},",
     ["cases.local.options", "bounds: must be one of element, ratio", "'rato'"]),
    ("preset: documented,", "preset: tuned,", ["cases.local.preset: must be one of literal, documented"]),
    ("preset: documented,", "preset: documented, options: {boundry_layer: sampled},",
     ["cases.local.options.boundry_layer: unknown design option"]),
    ("loads: [10]}\n  local", "loads: [-1]}\n  local", ["cases.linear.loads[0]: must be >= 0"]),
    ("loads: [10]}\n  local", "}\n  local", ["cases.linear.loads: missing"]),
    ("scenario: {voltage_limit: 40}", "scenario: {voltage_limt: 40}", ["study.yaml: scenario.voltage_limt: unknown scenario field"]),
    ("preset: documented,", "preset: documented, vary: {eps_scale: [1], q_scale: [2]},",
     ["cases.local.vary: must be a mapping with exactly one parameter"]),
    ("preset: documented,", "preset: documented, vary: {flux: [1, 2]},", ["cases.local.vary.flux: unknown parameter"]),
    ("preset: documented,", "preset: documented, vary: {perturbation: [S0, S9]},",
     ["cases.local.vary.perturbation[1]", "unknown preset 'S9'"]),
    ("variable: e_q", "variable: error", ["figures[0].variable: must be one of"]),
    ("kind: timeseries", "kind: movie", ["figures[0].kind: must be one of"]),
    ("select: {case: [linear, local]}", "select: {case: [linear, lokal]}", ["figures[0].select.case: unknown case 'lokal'"]),
    ("type: ratio", "type: ratios", ["claims[0].rule.type: must be one of"]),
    ("threshold: 0.5", "treshold: 0.5", ["claims[0].rule.treshold: unknown field", "claims[0].rule.threshold: missing"]),
    ("value: max_e_q", "value: max_error", ["claims[0].rule.value: unknown metric 'max_error'"]),
    ("text: local beats linear", "text: local beats linear\n    expect: maybe", ["claims[0].expect: must be one of"]),
    ("horizon: 0.5", "horizon: zero", ["horizon: must be a finite number"]),
])
def test_each_bad_field_is_named(tmp_path, old, new, needles):
    assert old in GOOD
    msg = problems_of(tmp_path, GOOD.replace(old, new, 1))
    for n in needles:
        assert n in msg, f"{n!r} not in:\n{msg}"


def test_all_problems_are_reported_at_once(tmp_path):
    msg = problems_of(tmp_path, GOOD.replace("controller: linear,", "controller: lineer,")
                      .replace("variable: e_q", "variable: error"))
    lines = msg.splitlines()
    assert len(lines) >= 2 and all(line.startswith("study.yaml: ") for line in lines)


def test_yaml_syntax_and_duplicate_keys(tmp_path):
    assert "not valid YAML" in problems_of(tmp_path, GOOD + "claims: [\n")
    msg = problems_of(tmp_path, GOOD.replace("horizon: 0.5", "horizon: 0.5\nhorizon: 1.0"))
    assert "duplicate key 'horizon'" in msg


def test_missing_file(tmp_path):
    with pytest.raises(ConfigError, match="cannot read study file"):
        load_study(tmp_path / "nope.yaml")


def test_a_claim_that_selects_no_run_fails_at_planning_naming_the_claim(tmp_path):
    s = load_study(write(tmp_path, GOOD.replace("num: {case: local}", "num: {case: local, payload: 20}")))
    with pytest.raises(ConfigError) as exc:
        Runner().plan(s)
    assert "claims[t1]" in str(exc.value) and "selects no run" in str(exc.value)


def test_an_eps_vector_of_the_wrong_length_fails_at_planning(tmp_path):
    s = load_study(write(tmp_path, GOOD.replace("preset: documented,", "preset: documented, options: {eps: [0.1, 0.2]},")))
    with pytest.raises(ConfigError) as exc:
        Runner().plan(s)
    assert "cases.local" in str(exc.value) and "eps" in str(exc.value)


def test_unknown_robot_fails_at_planning(tmp_path):
    s = load_study(write(tmp_path, GOOD.replace("robot: puma3", "robot: puma99")))
    with pytest.raises(ConfigError) as exc:
        Runner().plan(s)
    assert "cases.linear: robot 'puma99'" in str(exc.value)
