"""manipctl.checks: the problems of a configuration file, one line each, ``<path>: <rule> (got <value>)``."""

from __future__ import annotations

import re

import numpy as np
import pytest

from manipctl.checks import (NOTHING, Problems, boolean, choice, first_problem, integer, line, number, show, string,
                            unknown)
from manipctl.errors import ConfigError


def test_a_line_names_the_path_the_rule_and_the_value():
    assert line("designs[1].controller", "must be one of linear, local", "lqr") == \
        "designs[1].controller: must be one of linear, local (got 'lqr')"
    assert line("robot", "required field is missing") == "robot: required field is missing"
    assert line("", "must be a mapping", 3) == "must be a mapping (got 3)"
    assert line("x", "rule", NOTHING) == "x: rule"


def test_long_values_are_cut():
    text = show("a" * 200)
    assert len(text) == 60 and text.endswith("...")
    assert show([1, 2]) == "[1, 2]"


def test_problems_are_raised_together_with_their_source():
    pr = Problems()
    pr.raise_for("f.yaml")  # nothing to raise
    pr.add("a", "must be > 0", -1)
    pr.append("b.c: unknown field (allowed: d)")
    with pytest.raises(ConfigError) as exc:
        pr.raise_for("f.yaml")
    assert str(exc.value).splitlines() == ["f.yaml: a: must be > 0 (got -1)", "f.yaml: b.c: unknown field (allowed: d)"]


@pytest.mark.parametrize(("value", "kw", "expect", "message"), [
    (2.5, {}, 2.5, None),
    (True, {}, None, "x: must be a finite number (got True)"),
    (float("nan"), {}, None, "x: must be a finite number (got nan)"),
    ("3", {}, None, "x: must be a finite number (got '3')"),
    (0.0, {"positive": True}, 0.0, "x: must be > 0 (got 0.0)"),
    (-1, {"nonneg": True}, -1.0, "x: must be >= 0 (got -1)"),
    (11, {"hi": 10}, None, "x: must be <= 10 (got 11)"),
])
def test_number(value, kw, expect, message):
    pr = Problems()
    assert number(value, "x", pr, **kw) == expect
    assert list(pr) == ([] if message is None else [message])


def test_integer_string_choice_unknown():
    pr = Problems()
    assert integer(5, "n", pr, 1, 10) == 5 and integer(True, "n", pr, 0, default=7) == 7
    assert integer(0, "n", pr, 1) is None and integer(12, "n", pr, 1, 10) is None
    assert string("ok", "s", pr) == "ok" and string(None, "s", pr, required=False) == ""
    assert string("a b", "s", pr, pattern=re.compile(r"^[A-Za-z0-9_.-]+$")) == "a b"
    assert choice("kalman", ("none", "kalman"), "o", pr) == "kalman" and choice("x", ("none", "kalman"), "o", pr) == "none"
    unknown({"a": 1, "zz": 2}, ("a", "b"), "top", pr)
    unknown({"q": 1}, ("a",), "", pr)
    assert list(pr) == ["n: must be an integer >= 0 (got True)", "n: must be an integer >= 1 (got 0)",
                        "n: must be an integer <= 10 (got 12)",
                        "s: must use letters, digits, '_', '-', '.' only (got 'a b')",
                        "o: must be one of none, kalman (got 'x')", "top.zz: unknown field (allowed: a, b)",
                        "q: unknown field (allowed: a)"]


def test_boolean():
    pr = Problems()
    assert boolean(True, "b", pr) is True and boolean(np.bool_(False), "b", pr) is False
    assert boolean(1, "b", pr) is None and boolean("yes", "b", pr, default=True) is True
    assert list(pr) == ["b: must be true or false (got 1)", "b: must be true or false (got 'yes')"]


def test_first_problem_runs_a_check_for_a_caller_that_stops_at_the_first():
    assert first_problem(number, 2.0, positive=True) == (2.0, None)
    assert first_problem(integer, -1, lo=0, hi=10) == (None, "must be an integer >= 0 (got -1)")
    assert first_problem(choice, "x", allowed=("a", "b")) == ("a", "must be one of a, b (got 'x')")


def test_a_scenario_reports_the_files_messages():
    """A Scenario's field problems read as the same check's in a study or campaign file (manipctl.checks)."""
    from manipctl.simulation import Scenario

    for kw, field, check, args in (({"payload": "heavy"}, "payload", number, {"nonneg": True}),
                                   ({"delay": 1}, "delay", boolean, {}),
                                   ({"seed": -3}, "seed", integer, {"lo": 0, "hi": 2**63 - 1}),
                                   ({"sensing": "camera"}, "sensing", choice, {"allowed": ("ideal", "encoder")})):
        pr = Problems()
        check(kw[field], path=field, problems=pr, **args)
        with pytest.raises(ConfigError) as exc:
            Scenario(**kw)
        assert str(exc.value) == f"scenario: {pr[0]}"
