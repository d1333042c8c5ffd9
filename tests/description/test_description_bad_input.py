"""Every class of invalid robot file gets its own test, pinning the message it must show.

Bad files are written into ``tmp_path`` from the valid puma3 description with one field changed
(:func:`variant`), plus a few literal files in ``tests/description/data``. Message format:
``<source>: <field path>: <rule> (got <value>)``, one line per problem.
"""

from __future__ import annotations

import copy
import re
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml

from manipctl.description import INERTIA_REL_TOL, load_robot, robot_from_dict, robot_to_dict
from manipctl.errors import RobotFileError

DATA = Path(__file__).parent / "data"
DELETE = object()  # sentinel: remove the key instead of setting it


def puma3_dict() -> dict:
    return robot_to_dict(load_robot("puma3"))


def _set(data: Any, path: str, value: Any) -> None:
    """Set (or delete, for DELETE) the item at ``path``, e.g. ``joints[1].motor.resistance``."""
    parts = [int(p[1:-1]) if p.startswith("[") else p for p in re.findall(r"\[\d+\]|[^.\[\]]+",
                                                                             path)]
    target = data
    for part in parts[:-1]:
        target = target[part]
    if value is DELETE:
        del target[parts[-1]]
    else:
        target[parts[-1]] = value


def variant(tmp_path: Path, changes: dict[str, Any], name: str = "puma3.yaml") -> Path:
    """Write the puma3 description with ``changes`` ({path: value}) applied; return the file."""
    data = copy.deepcopy(puma3_dict())
    for path, value in changes.items():
        _set(data, path, value)
    file = tmp_path / name
    file.write_text(yaml.safe_dump(data, sort_keys=False), encoding="utf-8")
    return file


def problems_of(target: Any) -> list[str]:
    """The problem lines of loading ``target`` (which must fail)."""
    with pytest.raises(RobotFileError) as info:
        load_robot(target)
    err = info.value
    assert err.source == (str(target) if not isinstance(target, str) else target)
    lines = str(err).splitlines()
    assert lines == [f"{err.source}: {p}" for p in err.problems]
    for line in lines:  # never a pydantic dump
        assert "pydantic" not in line and "Input should" not in line and "\n" not in line
    return err.problems


def single_problem(tmp_path: Path, changes: dict[str, Any]) -> str:
    problems = problems_of(variant(tmp_path, changes))
    assert len(problems) == 1, problems
    return problems[0]


# -- the helper itself -------------------------------------------------------------------------
def test_unchanged_variant_loads(tmp_path):
    assert load_robot(variant(tmp_path, {})) == load_robot("puma3")


def test_message_format_is_pinned(tmp_path):
    file = variant(tmp_path, {"joints[1].motor.resistance": -1.6})
    with pytest.raises(RobotFileError) as info:
        load_robot(file)
    assert str(info.value) == f"{file}: joints[1].motor.resistance: must be > 0 (got -1.6)"
    assert info.value.problems == ["joints[1].motor.resistance: must be > 0 (got -1.6)"]
    assert isinstance(info.value, ValueError)


# -- keys --------------------------------------------------------------------------------------
def test_unknown_key(tmp_path):
    assert (single_problem(tmp_path, {"joints[0].link.colour": "red"})
            == "joints[0].link.colour: unknown key (got 'red')")
    assert (single_problem(tmp_path, {"payload.tool": 1.0})
            == "payload.tool: unknown key (got 1.0)")


def test_misspelt_key_gets_a_suggestion_and_a_missing_key(tmp_path):
    data = puma3_dict()
    data["joints"][2]["motor"]["resistence"] = data["joints"][2]["motor"].pop("resistance")
    with pytest.raises(RobotFileError) as info:
        robot_from_dict(data)
    assert info.value.problems == [
        "joints[2].motor.resistance: missing required key",
        "joints[2].motor.resistence: unknown key; did you mean 'resistance'? (got 1.6)",
    ]


def test_degrees_are_not_accepted(tmp_path):
    problem = single_problem(tmp_path, {"joints[0].limits.q_deg": [-160, 160]})
    assert problem == ("joints[0].limits.q_deg: unknown key; degrees are not accepted, give SI "
                       "values (rad) (got [-160, 160])")


@pytest.mark.parametrize("path", ["name", "source", "joints[1].dh.offset", "joints[2].type",
                                  "joints[0].motor.gear_ratio", "payload.com", "payload",
                                  "joints[1].limits.qd"])
def test_missing_key(tmp_path, path):
    assert single_problem(tmp_path, {path: DELETE}) == f"{path}: missing required key"


def test_voltage_limit_is_optional(tmp_path):
    robot = load_robot(variant(tmp_path, {"joints[0].motor.voltage_limit": DELETE,
                                          "joints[1].motor.voltage_limit": None}))
    assert robot.joints[0].motor.voltage_limit is None
    assert robot.joints[1].motor.voltage_limit is None
    assert robot.joints[2].motor.voltage_limit == 40.0


# -- types -------------------------------------------------------------------------------------
def test_string_where_a_number_is_expected(tmp_path):
    assert (single_problem(tmp_path, {"joints[1].link.mass": "17.4"})
            == "joints[1].link.mass: must be a number, not a string (got '17.4')")


def test_bool_is_not_a_number(tmp_path):
    assert (single_problem(tmp_path, {"joints[0].dh.a": True})
            == "joints[0].dh.a: must be a number, not a boolean (got True)")


def test_number_where_a_string_is_expected(tmp_path):
    assert single_problem(tmp_path, {"name": 3}) == "name: must be a string (got 3)"
    assert (single_problem(tmp_path, {"joints[1].name": ""})
            == "joints[1].name: must not be empty (got '')")


def test_list_where_a_mapping_is_expected(tmp_path):
    assert (single_problem(tmp_path, {"joints[0].dh": [0.0, 1.57, 0.0, 0.0]})
            == "joints[0].dh: must be a mapping (got [0.0, 1.57, 0.0, 0.0])")


def test_scalar_where_a_list_is_expected(tmp_path):
    assert (single_problem(tmp_path, {"joints": "waist"})
            == "joints: must be a list (got 'waist')")


def test_int_is_accepted_for_float(tmp_path):
    robot = load_robot(variant(tmp_path, {"joints[1].motor.gear_ratio": 108,
                                          "payload.mass_range": [0, 20]}))
    assert robot.joints[1].motor.gear_ratio == 108.0
    assert type(robot.joints[1].motor.gear_ratio) is float
    assert robot.payload.mass_range == (0.0, 20.0)


# -- non-finite numbers ------------------------------------------------------------------------
@pytest.mark.parametrize("value", [float("nan"), float("inf"), float("-inf")])
def test_non_finite_number(tmp_path, value):
    assert (single_problem(tmp_path, {"joints[2].motor.inductance": value})
            == f"joints[2].motor.inductance: must be a finite number (got {value!r})")


def test_yaml_non_finite_literals():
    assert problems_of(DATA / "nonfinite.yaml") == [
        "gravity[2]: must be a finite number (got nan)",
        "joints[0].dh.a: must be a finite number (got inf)",
        "joints[0].dh.offset: must be a finite number (got -inf)",
        "joints[0].motor.voltage_limit: must be a finite number (got inf)",
    ]


# -- signs and ranges --------------------------------------------------------------------------
def test_negative_link_mass(tmp_path):
    assert (single_problem(tmp_path, {"joints[1].link.mass": -17.4})
            == "joints[1].link.mass: must be >= 0 (got -17.4)")


def test_negative_payload_mass(tmp_path):
    assert (single_problem(tmp_path, {"payload.mass_range": [-1.0, 20.0]})
            == "payload.mass_range[0]: must be >= 0 (got -1.0)")


@pytest.mark.parametrize("field", ["resistance", "inductance", "torque_constant", "gear_ratio"])
@pytest.mark.parametrize("value", [0.0, -2.5])
def test_strictly_positive_motor_fields(tmp_path, field, value):
    assert (single_problem(tmp_path, {f"joints[2].motor.{field}": value})
            == f"joints[2].motor.{field}: must be > 0 (got {value!r})")


@pytest.mark.parametrize("value", [0.0, -2.0e-4])
def test_rotor_inertia_must_be_positive_and_says_why(tmp_path, value):
    assert single_problem(tmp_path, {"joints[0].motor.rotor_inertia": value}) == (
        "joints[0].motor.rotor_inertia: must be > 0, since the motor model divides by the "
        f"rotor inertia J_m (got {value!r})")


@pytest.mark.parametrize("field", ["viscous_friction", "back_emf_constant"])
def test_non_negative_motor_fields(tmp_path, field):
    assert (single_problem(tmp_path, {f"joints[1].motor.{field}": -1e-3})
            == f"joints[1].motor.{field}: must be >= 0 (got -0.001)")
    robot = load_robot(variant(tmp_path, {f"joints[1].motor.{field}": 0.0}))  # 0 is allowed
    assert getattr(robot.joints[1].motor, field) == 0.0


def test_voltage_limit_must_be_positive(tmp_path):
    assert (single_problem(tmp_path, {"joints[0].motor.voltage_limit": 0.0})
            == "joints[0].motor.voltage_limit: must be > 0 (got 0.0)")


@pytest.mark.parametrize("path", ["joints[2].limits.q", "joints[0].limits.qd",
                                  "payload.mass_range"])
def test_lower_end_above_upper_end(tmp_path, path):
    assert (single_problem(tmp_path, {path: [2.0, 1.0]})
            == f"{path}: lower end exceeds upper end (got [2.0, 1.0])")


def test_equal_ends_are_allowed(tmp_path):
    robot = load_robot(variant(tmp_path, {"payload.mass_range": [5.0, 5.0]}))
    assert robot.payload.mass_range == (5.0, 5.0)


# -- inertia -----------------------------------------------------------------------------------
def _inertia(xx, yy, zz, xy=0.0, yz=0.0, xz=0.0) -> dict:
    return {"xx": xx, "yy": yy, "zz": zz, "xy": xy, "yz": yz, "xz": xz}


def test_inertia_not_positive_semidefinite(tmp_path):
    # eigenvalues of [[0.1, 0.2, 0], [0.2, 0.1, 0], [0, 0, 0.1]] are -0.1, 0.1, 0.3
    problem = single_problem(tmp_path, {"joints[1].link.inertia": _inertia(0.1, 0.1, 0.1,
                                                                            xy=0.2)})
    assert problem == ("joints[1].link.inertia: inertia tensor is not positive semi-definite: "
                       "principal moments (-0.1, 0.1, 0.3) (got xx=0.1, yy=0.1, zz=0.1, xy=0.2, "
                       "yz=0, xz=0)")


def test_negative_principal_moment_on_the_diagonal(tmp_path):
    problem = single_problem(tmp_path, {"joints[1].link.inertia": _inertia(-0.01, 0.5, 0.5)})
    assert problem.startswith("joints[1].link.inertia: inertia tensor is not positive "
                              "semi-definite: principal moments (-0.01, 0.5, 0.5)")


def test_toolbox_link3_inertia_breaks_the_triangle_inequality(tmp_path):
    problem = single_problem(tmp_path, {"joints[2].link.inertia": _inertia(0.066, 0.086, 0.0125)})
    assert problem == ("joints[2].link.inertia: principal moments (0.0125, 0.066, 0.086) violate "
                       "the triangle inequality I1 + I2 >= I3 of a rigid body (got xx=0.066, "
                       "yy=0.086, zz=0.0125, xy=0, yz=0, xz=0)")


def test_toolbox_link1_inertia_breaks_the_triangle_inequality(tmp_path):
    problem = single_problem(tmp_path, {"joints[0].link.inertia": _inertia(0.0, 0.35, 0.0)})
    assert problem.startswith("joints[0].link.inertia: principal moments (0, 0, 0.35) violate "
                              "the triangle inequality")


def test_triangle_check_uses_the_principal_moments_not_the_diagonal(tmp_path):
    # diag (0.3, 0.3, 0.3) passes a diagonal-only test; the xy product makes the principal
    # moments (0.05, 0.3, 0.55) and 0.05 + 0.3 < 0.55.
    problem = single_problem(tmp_path, {"joints[1].link.inertia": _inertia(0.3, 0.3, 0.3,
                                                                            xy=0.25)})
    assert "principal moments (0.05, 0.3, 0.55) violate the triangle inequality" in problem


def test_triangle_tolerance_is_relative_to_the_trace(tmp_path):
    # A thin rod (0, I, I) lies exactly on the boundary. Beyond the boundary by 1e3 x the
    # tolerance is rejected; by 1e-3 x the tolerance (rounding-size) is accepted.
    iyy = 0.086
    for factor, accepted in [(1e-3, True), (1e3, False)]:
        izz = iyy + factor * INERTIA_REL_TOL * 2 * iyy
        file = variant(tmp_path, {"joints[2].link.inertia": _inertia(0.0, iyy, izz)})
        if accepted:
            assert load_robot(file).joints[2].link.inertia[2, 2] == izz
        else:
            assert "violate the triangle inequality" in problems_of(file)[0]


# -- structure ---------------------------------------------------------------------------------
def test_empty_joint_list(tmp_path):
    assert (single_problem(tmp_path, {"joints": []})
            == "joints: must list at least one joint (got [])")


@pytest.mark.parametrize("path, value, rule", [
    ("joints[1].link.com", [0.0, 0.0], "must be a list of 3 numbers"),
    ("gravity", [0.0, 0.0, -9.81, 0.0], "must be a list of 3 numbers"),
    ("joints[0].limits.q", [1.0], "must be a list of 2 numbers [lower, upper]"),
    ("payload.mass_range", [0.0, 10.0, 20.0], "must be a list of 2 numbers [lower, upper]"),
    ("payload.com", [0.0, 0.4318], "must be a list of 3 numbers"),
    ("payload.com", 0.4318, "must be a list of 3 numbers"),
])
def test_vector_of_wrong_length(tmp_path, path, value, rule):
    assert single_problem(tmp_path, {path: value}) == f"{path}: {rule} (got {value!r})"


def test_vector_element_of_wrong_type(tmp_path):
    assert (single_problem(tmp_path, {"payload.com": [0.0, 0.0, "0.4318"]})
            == "payload.com[2]: must be a number, not a string (got '0.4318')")


def test_duplicate_joint_names(tmp_path):
    assert (single_problem(tmp_path, {"joints[2].name": "waist"})
            == "joints[2].name: duplicate joint name, also used by joints[0] (got 'waist')")


def test_duplicate_joint_names_reported_alongside_other_problems(tmp_path):
    problems = problems_of(variant(tmp_path, {"joints[2].name": "waist",
                                              "joints[2].motor.resistance": 0.0}))
    assert problems == ["joints[2].motor.resistance: must be > 0 (got 0.0)",
                        "joints[2].name: duplicate joint name, also used by joints[0] "
                        "(got 'waist')"]


def test_prismatic_joint(tmp_path):
    assert (single_problem(tmp_path, {"joints[1].type": "prismatic"})
            == "joints[1].type: only revolute joints are supported (got 'prismatic')")


# -- whole files -------------------------------------------------------------------------------
def test_all_problems_of_a_file_are_reported_at_once():
    file = DATA / "three_faults.yaml"
    with pytest.raises(RobotFileError) as info:
        load_robot(file)
    assert str(info.value).splitlines() == [
        f"{file}: joints[0].motor.resistance: must be > 0 (got -1.6)",
        f"{file}: joints[1].link.colour: unknown key (got 'red')",
        f"{file}: joints[1].motor.gear_ratio: must be a finite number (got nan)",
    ]


def test_many_problems_in_one_dict_are_all_reported():
    data = puma3_dict()
    faults = {"joints[0].link.mass": -1.0, "joints[1].motor.inductance": 0.0,
              "joints[2].limits.qd": [3.0, -3.0], "payload.com": [0.0], "gravity": "down",
              "joints[1].dh.alpha": float("nan"), "description": DELETE}
    for path, value in faults.items():
        _set(data, path, value)
    with pytest.raises(RobotFileError) as info:
        robot_from_dict(data)
    assert len(info.value.problems) == len(faults)
    reported = {p.split(": ")[0] for p in info.value.problems}
    assert reported == set(faults)
    assert info.value.source == "<dict>"


def test_not_yaml():
    problems = problems_of(DATA / "not_yaml.yaml")
    assert len(problems) == 1
    assert re.fullmatch(r"not valid YAML: .+ \(line \d+, column \d+\)", problems[0]), problems


def test_not_a_mapping():
    assert problems_of(DATA / "not_a_mapping.yaml") == [
        "(top level): must be a mapping of robot fields (got list "
        "[{'name': 'waist'}, {'name': 'shoulder'}])"]


def test_empty_file(tmp_path):
    file = tmp_path / "empty.yaml"
    file.write_text("# nothing here\n", encoding="utf-8")
    assert problems_of(file) == ["file is empty (expected a mapping of robot fields)"]


def test_missing_file(tmp_path):
    assert problems_of(tmp_path / "nope.yaml") == ["file not found"]
    assert problems_of(str(tmp_path / "nope.yaml")) == ["file not found"]


def test_directory_is_not_a_file(tmp_path):
    assert problems_of(tmp_path) == ["is a directory, not a robot file"]


def test_duplicate_yaml_keys():
    assert problems_of(DATA / "duplicate_keys.yaml") == [
        "line 12: duplicate key 'mass' (first given on line 11)"]


def test_quoted_number_in_yaml_is_a_string(tmp_path):
    text = (DATA / "three_faults.yaml").read_text(encoding="utf-8")
    text = text.replace("resistance: -1.6", "resistance: '1.6'").replace("      colour: red\n", "")
    text = text.replace("gear_ratio: .nan", "gear_ratio: 50")
    file = tmp_path / "quoted.yaml"
    file.write_text(text, encoding="utf-8")
    assert problems_of(file) == [
        "joints[0].motor.resistance: must be a number, not a string (got '1.6')"]


def test_unknown_catalog_name_lists_the_catalog():
    assert problems_of("puma9") == [
        "unknown robot 'puma9': not in the catalog (panda, planar2, puma3, puma3-hd, puma560, ur5); to load "
        "a file give a path ending in .yaml"]


def test_robot_from_dict_rejects_numpy_arrays_of_wrong_length():
    data = puma3_dict()
    data["payload"]["com"] = np.zeros(2)
    with pytest.raises(RobotFileError) as info:
        robot_from_dict(data, source="scaled")
    assert str(info.value) == "scaled: payload.com: must be a list of 3 numbers (got [0.0, 0.0])"
