"""load_robot / robot_from_dict / robot_to_dict: how targets are recognised, origins, inputs."""

from __future__ import annotations

import os
import shutil
from pathlib import Path

import numpy as np
import pytest
import yaml

import manipctl.description as description
from manipctl.description import (
    Robot,
    list_robots,
    load_robot,
    robot_from_dict,
    robot_to_dict,
)
from manipctl.errors import RobotFileError

DATA = Path(__file__).parent / "data"


def _catalog_path(name: str) -> Path:
    return Path(next(e.path for e in list_robots() if e.name == name))


def test_public_names_are_exported():
    for name in ("load_robot", "list_robots", "robot_from_dict", "robot_to_dict", "CatalogEntry",
                 "Robot", "Joint", "Link", "Motor", "DH", "Payload"):
        assert name in description.__all__ and hasattr(description, name)


def test_a_robot_passes_through():
    robot = load_robot("puma3")
    assert load_robot(robot) is robot


def test_catalog_name_versus_path(tmp_path, monkeypatch):
    # a bare name is a catalog entry; a string ending in .yaml is a path, even without a separator
    shutil.copy(_catalog_path("planar2"), tmp_path / "puma3.yaml")
    monkeypatch.chdir(tmp_path)
    assert load_robot("puma3").name == "puma3"
    from_file = load_robot("puma3.yaml")
    assert from_file.name == "planar2"
    assert from_file.origin == str(tmp_path / "puma3.yaml")
    os.rename("puma3.yaml", "arm.YML")
    assert load_robot("arm.YML").name == "planar2"
    assert load_robot(f".{os.sep}arm.YML").name == "planar2"


def test_path_like_and_string_paths_agree():
    path = _catalog_path("puma3-hd")
    assert load_robot(path) == load_robot(str(path)) == load_robot("puma3-hd")
    assert load_robot(path).origin == os.path.abspath(path)


def test_not_a_name_or_path_is_a_type_error():
    with pytest.raises(TypeError, match="catalog name, a path or a Robot"):
        load_robot(3)


def test_error_source_for_a_catalog_entry_and_a_dict():
    data = robot_to_dict(load_robot("planar2"))
    data["joints"][0]["motor"]["resistance"] = 0
    with pytest.raises(RobotFileError) as info:
        robot_from_dict(data)
    assert str(info.value) == "<dict>: joints[0].motor.resistance: must be > 0 (got 0)"
    assert robot_from_dict(robot_to_dict(load_robot("planar2")), source="scaled").origin == "scaled"


def test_robot_from_dict_accepts_numpy_values_and_tuples():
    data = robot_to_dict(load_robot("puma3"))
    data["gravity"] = np.array([0.0, 0.0, -9.81])
    data["payload"]["mass_range"] = (np.float64(0.0), np.int64(20))
    data["joints"][1]["motor"]["gear_ratio"] = np.float32(107.815) * 1.5
    data["joints"][2]["link"]["com"] = np.array([-0.0203, -0.0141, 0.070])
    robot = robot_from_dict(data)
    assert robot.payload.mass_range == (0.0, 20.0)
    assert robot.joints[1].motor.gear_ratio == pytest.approx(161.7225, rel=1e-6)  # float32 input
    assert robot.joints[2].link == load_robot("puma3").joints[2].link


def test_robot_from_dict_does_not_modify_its_input():
    data = robot_to_dict(load_robot("puma3"))
    before = yaml.safe_dump(data)
    robot_from_dict(data)
    assert yaml.safe_dump(data) == before


def test_scaling_a_parameter_through_the_dict():
    # the campaign use: dict -> change -> Robot, validated as a file would be
    data = robot_to_dict(load_robot("puma3"))
    for joint in data["joints"]:
        joint["motor"]["gear_ratio"] *= 1.5
    scaled = robot_from_dict(data)
    np.testing.assert_allclose(scaled.motor_array("gear_ratio"),
                               load_robot("puma3-hd").motor_array("gear_ratio"), rtol=1e-15)


def test_yaml_exponent_floats_are_numbers(tmp_path):
    # YAML 1.2 forms that PyYAML's YAML 1.1 resolver reads as strings
    text = _catalog_path("puma3").read_text(encoding="utf-8")
    text = text.replace("rotor_inertia: 2.0e-4", "rotor_inertia: 2e-4")
    text = text.replace("inductance: 4.8e-3", "inductance: 48E-4")
    text = text.replace("gear_ratio: 62.6111", "gear_ratio: 0.626111e2")
    file = tmp_path / "exp.yaml"
    file.write_text(text, encoding="utf-8")
    assert load_robot(file) == load_robot("puma3")


def test_literal_file_with_ints_and_exponents_reports_only_its_real_faults():
    # three_faults.yaml writes 2e-4 and the int 50: neither is a problem
    with pytest.raises(RobotFileError) as info:
        load_robot(DATA / "three_faults.yaml")
    assert len(info.value.problems) == 3
    assert not any("rotor_inertia" in p or "joints[0].motor.gear_ratio" in p
                   for p in info.value.problems)


def test_robot_to_dict_is_the_file_schema():
    data = robot_to_dict(load_robot("puma3"))
    assert list(data) == ["name", "description", "source", "gravity", "joints", "payload"]
    joint = data["joints"][0]
    assert list(joint) == ["name", "type", "dh", "limits", "link", "motor"]
    assert list(joint["link"]["inertia"]) == ["xx", "yy", "zz", "xy", "yz", "xz"]
    assert joint["motor"]["voltage_limit"] == 40.0


def test_off_diagonal_inertia_round_trips():
    data = robot_to_dict(load_robot("puma3"))
    data["joints"][1]["link"]["inertia"].update(xy=0.01, yz=-0.02, xz=0.03)
    robot = robot_from_dict(data)
    np.testing.assert_array_equal(robot.joints[1].link.inertia,
                                  [[0.13, 0.01, 0.03], [0.01, 0.524, -0.02], [0.03, -0.02, 0.539]])
    assert robot_to_dict(robot) == data


def test_loaded_robot_has_plain_float_fields():
    robot = load_robot("puma3")
    assert isinstance(robot, Robot)
    joint = robot.joints[0]
    for value in (joint.dh.a, joint.link.mass, joint.motor.gear_ratio, *joint.q_limits,
                  *robot.payload.mass_range):
        assert type(value) is float
    assert robot.dh_table().shape == (3, 4)
    assert robot.joints[0].link.inertia.shape == (3, 3)
