"""Comma-separated value options on the command line: negative first values, '=' spelling, empty items.

argparse reads a token that starts with '-' as an option unless it is a plain negative number, so
``--q -0.5,0.2,0.1`` used to fail with "expected one argument"; ``manipctl.cli.common.CLIParser`` joins such a
value to its option. An empty item ("0,,0") is an error that names the option (exit 2).
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys

import numpy as np
import pytest

from manipctl.cli.common import join_negative_values, parse_vector
from manipctl.cli.main import build_parser
from manipctl.cli.simulate import parse_perturbation
from manipctl.errors import ConfigError


def _dynamics(cli, *argv):
    code, out, err = cli("dynamics", "puma3", *argv, "--payload", "5", "--json")
    assert code == 0, err
    return json.loads(out)


def test_dynamics_accepts_negative_first_values_in_both_spellings(cli):
    q, qd, qdd = "-0.5,0.2,0.1", "-.3,0,0.25", "-1e-3,0.5,-0.5"
    spaced = _dynamics(cli, "--q", q, "--qd", qd, "--qdd", qdd)
    joined = _dynamics(cli, f"--q={q}", f"--qd={qd}", f"--qdd={qdd}")
    assert spaced == joined
    assert spaced["q"] == [-0.5, 0.2, 0.1]
    assert spaced["qd"] == [-0.3, 0.0, 0.25]
    assert spaced["qdd"] == [-1e-3, 0.5, -0.5]
    # the values really reach the model: the sign of the first acceleration changes the waist torque
    other = _dynamics(cli, "--q", q, "--qd", qd, "--qdd", "1e-3,0.5,-0.5")
    assert spaced["tau"][0] != other["tau"][0]
    np.testing.assert_allclose(spaced["tau"][1:], other["tau"][1:], rtol=1e-3)


def test_installed_entry_point_reads_sys_argv_the_same_way():
    proc = subprocess.run([sys.executable, "-m", "manipctl.cli", "dynamics", "puma3", "--q", "-0.5,0.2,0.1",
                           "--qd", "-0.1,0,0", "--json"], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    d = json.loads(proc.stdout)
    assert d["q"] == [-0.5, 0.2, 0.1] and d["qd"] == [-0.1, 0.0, 0.0]


@pytest.mark.parametrize("option", ["--q", "--qd", "--qdd"])
@pytest.mark.parametrize("value", ["0,,0", ",0,0", "0,0,", "-0.5,,0", "0, ,0"])
def test_empty_list_item_exits_2_naming_the_option(cli, option, value):
    argv = ["dynamics", "puma3", "--q", "0,0,0"]
    argv = argv[:2] + [option, value] + (argv[2:] if option != "--q" else [])
    code, out, err = cli(*argv)
    assert code == 2
    assert out == ""
    lines = err.strip().splitlines()
    assert lines == [f"error: {option}: empty value in the comma-separated list (got {value!r})"]


def test_empty_item_in_a_design_option_exits_2_before_any_work(cli):
    code, _, err = cli("design", "puma3", "--controller", "local", "--eps", "0.1,,0.2")
    assert code == 2
    assert err.strip() == "error: --eps: empty value in the comma-separated list (got '0.1,,0.2')"


def test_design_poles_with_a_negative_first_value(cli):
    code, out, err = cli("design", "puma3-hd", "--controller", "local", "--poles", "-20,-150,-250",
                         "--samples", "300", "--json")
    assert code in (0, 1), err  # 1: the certificate does not hold; the options were accepted either way
    assert json.loads(out)["options"]["poles"] == [-20.0, -150.0, -250.0]


def _subcommand_parsers() -> dict[str, argparse.ArgumentParser]:
    sub = next(a for a in build_parser()._actions if isinstance(a, argparse._SubParsersAction))
    return dict(sub.choices)


#: the arguments each subcommand needs besides the option under test
BASE = {"dynamics": ["puma3", "--q", "0,0,0"], "design": ["puma3", "--controller", "local"],
        "simulate": ["puma3", "--controller", "local"], "eta-table": ["puma3", "--controller", "local"]}


def _single_value_options():
    parsers = _subcommand_parsers()
    for cmd in BASE:
        for act in parsers[cmd]._actions:
            if act.option_strings and act.nargs is None and act.choices is None:
                opt = act.option_strings[-1]
                yield pytest.param(cmd, opt, act.dest, act.type is None, id=f"{cmd}{opt}")


def _outcome(parser, argv):
    try:
        return vars(parser.parse_args(argv))
    except ConfigError as exc:
        return f"ConfigError: {exc}"


@pytest.mark.parametrize("cmd, option, dest, is_text", list(_single_value_options()))
def test_every_single_value_option_takes_a_value_starting_with_minus(cmd, option, dest, is_text):
    """``--opt -V`` parses exactly like ``--opt=-V`` for every option of the robot subcommands."""
    parser = build_parser()
    value = "-3" if option in ("--samples", "--seed") else ("-0.5,0.25" if is_text else "-0.5")
    spaced = _outcome(parser, [cmd, *BASE[cmd], option, value])
    joined = _outcome(parser, [cmd, *BASE[cmd], f"{option}={value}"])
    assert spaced == joined
    assert isinstance(spaced, dict), spaced  # parsing accepts it; the command's own checks come later
    assert spaced[dest] == (value if is_text else float(value) if "." in value else int(value))


def test_list_of_options_covers_the_vector_options():
    names = {p.values[1] for p in _single_value_options()}
    assert {"--q", "--qd", "--qdd", "--eps", "--q-scale", "--poles", "--payload-range", "--beta",
            "--perturbation"} <= names


def test_join_leaves_options_flags_and_the_double_dash_alone():
    parser = _subcommand_parsers()["dynamics"]
    assert join_negative_values(parser, ["puma3", "--q", "-1,2,3", "--json"]) == ["puma3", "--q=-1,2,3", "--json"]
    # a flag takes no value: the token after it is not joined (argparse then reports it)
    assert join_negative_values(parser, ["--json", "-1,2"]) == ["--json", "-1,2"]
    # an option name after an option is not a value
    assert join_negative_values(parser, ["--q", "--qd", "1"]) == ["--q", "--qd", "1"]
    # words that merely start with '-' are left to argparse
    assert join_negative_values(parser, ["--q", "-x"]) == ["--q", "-x"]
    assert join_negative_values(parser, ["--", "--q", "-1"]) == ["--", "--q", "-1"]


def test_parse_vector_rejects_empty_items_and_keeps_its_other_checks():
    np.testing.assert_array_equal(parse_vector("-0.5, 0.2,0.1", "q", 3), [-0.5, 0.2, 0.1])
    for text in ("", ",", "1,,2", "1,2,"):
        with pytest.raises(ConfigError, match=r"^--q: empty value"):
            parse_vector(text, "q")
    with pytest.raises(ConfigError, match="expected 3 values"):
        parse_vector("1,2", "q", 3)
    with pytest.raises(ConfigError, match="finite"):
        parse_vector("1,inf,2", "q")


def test_perturbation_rows_with_negative_and_empty_values():
    assert parse_perturbation("-0.1,0,0;0,0,0.2;0,-0.3,0", 3) == ((-0.1, 0.0, 0.0), (0.0, 0.0, 0.2),
                                                                   (0.0, -0.3, 0.0))
    with pytest.raises(ConfigError, match=r"^--perturbation: empty value"):
        parse_perturbation("0,,0;0,0,0;0,0,0", 3)
