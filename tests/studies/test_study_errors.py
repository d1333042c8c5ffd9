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
    ("scenario: {voltage_limit: 40}", "scenario: {voltage_limit: -40}",
     ["study.yaml: scenario.voltage_limit: must be > 0 (got -40)"]),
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


def test_tube_certificates_take_interval_bounds_in_full_mode_and_refuse_them_in_continuous_time(tmp_path):
    """A tube-form case may be proven (interval bounds) in the full run and estimated (sampled) in quick mode;
    the plan hands each mode its bounds method. The interval tube encloses the held feed-forward, so a
    continuous-time (control_period 0) tube case with interval bounds is refused by name."""
    from manipctl.studies.runner import plan_study

    tube = ('linear: {controller: linear, options: {feedforward: true, feedforward_model: inverse-dynamics}, '
            'loads: [10], certify: {form: tube, bounds_method: interval, quick_bounds_method: sampled}}')
    text = GOOD.replace("linear: {controller: linear, loads: [10]}", tube)
    study = load_study(write(tmp_path, text))
    for quick, method in ((False, "interval"), (True, "sampled")):
        planned = [p for p in plan_study(study, quick) if p.case == "linear"]
        assert planned and all(p.certify == {"certificate": "lmi", "bounds_method": method, "form": "tube"}
                               for p in planned)
    bad = text.replace("quick_bounds_method: sampled}", "quick_bounds_method: sampled, control_period: 0}")
    msg = problems_of(tmp_path, bad)
    assert "cases.linear.certify.control_period" in msg and "continuous-time tube" in msg


def test_claims_on_full_mode_cases_only_are_left_to_the_full_run(tmp_path):
    """A claim whose every selected case is ``quick: false`` is not checked or decided in quick mode (its
    runs are not made there) and the result says so; in the full mode it is decided as usual."""
    from manipctl.studies.runner import check_plan, decide_claims, full_mode_claims, plan_study

    text = GOOD.replace("local: {controller: local, preset: documented, loads: [10]}",
                        "local: {controller: local, preset: documented, loads: [10], quick: false}")
    text += """\
  - id: t2
    text: the local law tracks to 10 mrad
    rule: {type: bound, value: max_e_q, select: {case: local}, op: "<=", threshold: 0.01}
"""
    study = load_study(write(tmp_path, text))
    assert full_mode_claims(study) == ("t2",)  # t1 also selects the quick-mode case 'linear'
    quick = plan_study(study, True)
    assert {p.case for p in quick} == {"linear"}
    assert any("t2" in p for p in check_plan(study, quick))  # checked as usual it could not be evaluated
    problems = check_plan(study, quick, quick=True)
    assert not any("t2" in p for p in problems)
    assert [c.claim.id for c in decide_claims(study, [], quick=True)] == ["t1"]
    assert [c.claim.id for c in decide_claims(study, [])] == ["t1", "t2"]
