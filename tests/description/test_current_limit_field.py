"""The drives' current-limit fields of a robot file: ``motor.peak_torque`` (N m at the motor shaft) and
``motor.current_limit`` (A), both optional. The limit is ``current_limit`` when given, else
``peak_torque / torque_constant``, else none. Messages: ``<source>: <field path>: <rule> (got <value>)``."""

from __future__ import annotations

import copy

import pytest
import yaml

from manipctl.description import load_robot, robot_from_dict, robot_to_dict
from manipctl.errors import RobotFileError


def _puma3_with(tmp_path, **motor_fields):
    data = copy.deepcopy(robot_to_dict(load_robot("puma3")))
    for key, value in motor_fields.items():
        data["joints"][1]["motor"][key] = value
    path = tmp_path / "arm.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False), encoding="utf-8")
    return path


def _problems(path) -> list[str]:
    with pytest.raises(RobotFileError) as info:
        load_robot(path)
    lines = str(info.value).splitlines()
    assert all(line.startswith(f"{path}: ") for line in lines)
    return [line[len(f"{path}: "):] for line in lines]


def test_limit_from_the_peak_torque(tmp_path):
    robot = load_robot(_puma3_with(tmp_path, peak_torque=0.9))
    m = robot.joints[1].motor
    assert m.peak_torque == 0.9 and m.current_limit is None
    assert m.effective_current_limit == 0.9 / 0.228
    assert robot.joints[0].motor.effective_current_limit is None  # no rating: no limit


def test_explicit_current_limit_wins(tmp_path):
    m = load_robot(_puma3_with(tmp_path, peak_torque=0.9, current_limit=3.0)).joints[1].motor
    assert m.effective_current_limit == 3.0


@pytest.mark.parametrize(("field", "value", "message"), [
    ("peak_torque", 0.0, "joints[1].motor.peak_torque: must be > 0 (got 0.0)"),
    ("peak_torque", -0.9, "joints[1].motor.peak_torque: must be > 0 (got -0.9)"),
    ("peak_torque", 2e4, "joints[1].motor.peak_torque: must be <= 10000 (the physical range of the field) "
                         "(got 20000.0)"),
    ("peak_torque", "0.9", "joints[1].motor.peak_torque: must be a number, not a string (got '0.9')"),
    ("current_limit", 0.0, "joints[1].motor.current_limit: must be > 0 (got 0.0)"),
    ("current_limit", -3.0, "joints[1].motor.current_limit: must be > 0 (got -3.0)"),
    ("current_limit", 2e5, "joints[1].motor.current_limit: must be <= 100000 (the physical range of the field) "
                           "(got 200000.0)"),
    ("current_limit", True, "joints[1].motor.current_limit: must be a number, not a boolean (got True)"),
])
def test_bad_values_are_named(tmp_path, field, value, message):
    assert _problems(_puma3_with(tmp_path, **{field: value})) == [message]


def test_misspelt_key_gets_a_suggestion(tmp_path):
    (line,) = _problems(_puma3_with(tmp_path, peak_torq=0.9))
    assert line.startswith("joints[1].motor.peak_torq: unknown key; did you mean 'peak_torque'?")


def test_round_trip_and_hash_of_robots_without_the_fields(tmp_path):
    puma = load_robot("puma3")
    d = robot_to_dict(puma)
    assert all("peak_torque" not in j["motor"] and "current_limit" not in j["motor"] for j in d["joints"])
    rated = load_robot(_puma3_with(tmp_path, peak_torque=0.9, current_limit=3.0))
    again = robot_from_dict(robot_to_dict(rated))
    assert again == rated and again.content_hash() == rated.content_hash() != puma.content_hash()


def test_catalog_ratings():
    """puma3 and its variants set no current limit (their torque rating is judged against, not enforced);
    panda's and ur5's published joint torques over their gear ratios are the motors' peak torques."""
    for name in ("puma3", "puma3-hd", "puma560", "planar2"):
        assert all(j.motor.effective_current_limit is None for j in load_robot(name).joints), name
    panda = load_robot("panda")
    assert [j.motor.peak_torque for j in panda.joints] == [0.87] * 4 + [0.12] * 3
    assert [round(j.motor.effective_current_limit, 9) for j in panda.joints] == [5.8] * 4 + [3.0] * 3
    ur5 = load_robot("ur5")
    assert [j.motor.peak_torque for j in ur5.joints] == [1.4851] * 3 + [0.2772] * 3


def test_ratings_are_judged_against_not_enforced(tmp_path):
    """``motor.rated_torque`` is the torque a run is judged against (else ``peak_torque``); it sets no current
    limit. ``payload.rated_mass`` is the arm's rated payload. Both round-trip; a robot without them keeps its
    dict (and hash) free of them."""
    m = load_robot(_puma3_with(tmp_path, rated_torque=0.8)).joints[1].motor
    assert m.torque_rating == 0.8 and m.effective_current_limit is None
    m = load_robot(_puma3_with(tmp_path, rated_torque=0.8, peak_torque=1.2)).joints[1].motor
    assert m.torque_rating == 0.8 and m.effective_current_limit == 1.2 / 0.228
    assert load_robot(_puma3_with(tmp_path, peak_torque=1.2, rated_torque=None)).joints[1].motor.torque_rating == 1.2
    data = copy.deepcopy(robot_to_dict(load_robot("planar2")))
    assert "rated_mass" not in data["payload"] and all("rated_torque" not in j["motor"] for j in data["joints"])
    data["payload"]["rated_mass"] = 1.5
    robot = robot_from_dict(data)
    assert robot.payload.rated_mass == 1.5 and robot_from_dict(robot_to_dict(robot)) == robot
    assert robot.content_hash() != load_robot("planar2").content_hash()


@pytest.mark.parametrize(("where", "value", "message"), [
    ("motor", 0.0, "joints[1].motor.rated_torque: must be > 0 (got 0.0)"),
    ("motor", "0.9", "joints[1].motor.rated_torque: must be a number, not a string (got '0.9')"),
    ("payload", -1.0, "payload.rated_mass: must be >= 0 (got -1.0)"),
])
def test_bad_ratings_are_named(tmp_path, where, value, message):
    if where == "motor":
        path = _puma3_with(tmp_path, rated_torque=value)
    else:
        data = copy.deepcopy(robot_to_dict(load_robot("puma3")))
        data["payload"]["rated_mass"] = value
        path = tmp_path / "arm.yaml"
        path.write_text(yaml.safe_dump(data, sort_keys=False), encoding="utf-8")
    assert _problems(path) == [message]


def test_catalog_rated_payloads_and_torques():
    """The PUMA arms: motors 1-3 rated 0.9 N m (Corke's tau_max), rated payload 2.5 kg (flagged, not enforced);
    ur5 and panda: their published payloads, their motors judged against their peak torques."""
    for name in ("puma3", "puma3-hd", "puma560"):
        r = load_robot(name)
        assert r.payload.rated_mass == 2.5 and [j.motor.torque_rating for j in r.joints[:3]] == [0.9] * 3, name
    assert [j.motor.torque_rating for j in load_robot("puma560").joints[3:]] == [None] * 3
    assert load_robot("ur5").payload.rated_mass == 5.0 and load_robot("panda").payload.rated_mass == 3.0
    assert [j.motor.torque_rating for j in load_robot("panda").joints] == [0.87] * 4 + [0.12] * 3
    assert load_robot("planar2").payload.rated_mass is None
