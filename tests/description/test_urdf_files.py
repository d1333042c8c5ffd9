"""Robot files in URDF form (and the placement form they become): what loads, and every class of problem
with the message it must show (the robot file, the URDF file and the element or field).

Each test writes a small URDF (:func:`urdf_text`, three links on two revolute joints, a fixed ``tool``
link, inertials off their link origins) and a robot file naming it into ``tmp_path``, with one change.
"""

from __future__ import annotations

import copy
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

from manipctl.description import load_robot, robot_from_dict, robot_to_dict
from manipctl.description.robot import Robot
from manipctl.errors import RobotFileError

INERTIAL = ('<inertial><origin xyz="0.1 0 0.05" rpy="0 0.3 0"/><mass value="2.0"/>'
            '<inertia ixx="0.02" ixy="0" ixz="0" iyy="0.03" iyz="0" izz="0.04"/></inertial>')
LIMIT = '<limit lower="-2" upper="2" effort="50" velocity="3"/>'


def urdf_text(*, j2_type="revolute", j2_limit=LIMIT, link2_inertial=INERTIAL, extra="",
              j2_parent="link1") -> str:
    return f"""<?xml version="1.0"?>
<robot name="two">
  <link name="base_link"/>
  <link name="link1">{INERTIAL}</link>
  <link name="link2">{link2_inertial}</link>
  <link name="tool">{INERTIAL}</link>
  <joint name="shoulder" type="revolute"><parent link="base_link"/><child link="link1"/>
    <origin xyz="0 0 0.3" rpy="0 0 0"/><axis xyz="0 0 1"/>{LIMIT}</joint>
  <joint name="elbow" type="{j2_type}"><parent link="{j2_parent}"/><child link="link2"/>
    <origin xyz="0.4 0 0" rpy="1.5707963267948966 0 0"/><axis xyz="0 1 0"/>{j2_limit}</joint>
  <joint name="tool_mount" type="fixed"><parent link="link2"/><child link="tool"/>
    <origin xyz="0.3 0 0" rpy="0 0 0.5"/></joint>
  {extra}
</robot>
"""


MOTOR = {"rotor_inertia": 2.0e-4, "viscous_friction": 1.0e-3, "torque_constant": 0.2,
         "back_emf_constant": 0.2, "resistance": 1.5, "inductance": 3.0e-3, "gear_ratio": 80.0}


def robot_doc() -> dict:
    return {"name": "two", "description": "two-joint URDF arm", "source": "test", "gravity": [0.0, 0.0, -9.81],
            "kinematics": {"urdf": "two.urdf", "base_link": "base_link", "tip_link": "tool"},
            "drives": {"shoulder": dict(MOTOR), "elbow": dict(MOTOR)},
            "payload": {"mass_range": [0.0, 2.0], "com": [0.05, 0.0, 0.0]}}


def write(tmp_path: Path, doc: dict | None = None, urdf: str | None = None) -> Path:
    (tmp_path / "two.urdf").write_text(urdf_text() if urdf is None else urdf)
    path = tmp_path / "two.yaml"
    path.write_text(yaml.safe_dump(robot_doc() if doc is None else doc, sort_keys=False))
    return path


def problems(tmp_path: Path, doc: dict | None = None, urdf: str | None = None) -> list[str]:
    path = write(tmp_path, doc, urdf)
    with pytest.raises(RobotFileError) as info:
        load_robot(path)
    err = info.value
    assert err.source == str(path)
    assert str(err).splitlines() == [f"{err.source}: {p}" for p in err.problems]
    for line in err.problems:
        assert "Traceback" not in line and "pydantic" not in line
    return err.problems


def changed(**kw) -> dict:
    doc = copy.deepcopy(robot_doc())
    for key, value in kw.items():
        doc[key] = value
    return doc


# -- what loads ----------------------------------------------------------------------------------------
def test_urdf_robot_loads_with_placements_limits_and_merged_tool(tmp_path):
    robot = load_robot(write(tmp_path))
    assert robot.kinematics == "frames" and robot.joint_names == ("shoulder", "elbow")
    assert robot.joints[0].q_limits == (-2.0, 2.0) and robot.joints[0].qd_limits == (-3.0, 3.0)
    j2 = robot.joints[1]
    np.testing.assert_array_equal(j2.frame.translation, [0.4, 0.0, 0.0])
    np.testing.assert_allclose(j2.frame.rotation, [[1, 0, 0], [0, 0, -1], [0, 1, 0]], atol=1e-16)
    np.testing.assert_array_equal(j2.frame.axis, [0.0, 1.0, 0.0])
    # link2 + tool (fixed 0.3 m along x, turned 0.5 rad about z): 4 kg, COM the mean of the two COMs
    c_tool = np.array([0.3, 0.0, 0.0]) + np.array([[np.cos(0.5), -np.sin(0.5), 0], [np.sin(0.5), np.cos(0.5), 0],
                                                   [0, 0, 1]]) @ [0.1, 0.0, 0.05]
    assert j2.link.mass == 4.0
    np.testing.assert_allclose(j2.link.com, 0.5 * (np.array([0.1, 0.0, 0.05]) + c_tool), rtol=0, atol=1e-15)
    # the payload's com is given in the tool frame
    np.testing.assert_allclose(robot.payload.com, [0.3 + 0.05 * np.cos(0.5), 0.05 * np.sin(0.5), 0.0],
                               atol=1e-15)
    assert Robot.from_dict(robot.to_dict()) == robot
    assert robot.origin == str((tmp_path / "two.yaml").resolve())


def test_limits_override_the_urdf(tmp_path):
    robot = load_robot(write(tmp_path, changed(limits={"elbow": {"qd": [-1.0, 1.5]}})))
    assert robot.joints[1].q_limits == (-2.0, 2.0) and robot.joints[1].qd_limits == (-1.0, 1.5)


def test_gear_ratio_from_a_transmission(tmp_path):
    trans = ('<transmission name="t_elbow"><type>transmission_interface/SimpleTransmission</type>'
             '<joint name="elbow"><hardwareInterface>EffortJointInterface</hardwareInterface></joint>'
             '<actuator name="m_elbow"><mechanicalReduction>120.5</mechanicalReduction></actuator></transmission>')
    doc = robot_doc()
    del doc["drives"]["elbow"]["gear_ratio"]
    robot = load_robot(write(tmp_path, doc, urdf_text(extra=trans)))
    assert robot.joints[1].motor.gear_ratio == 120.5
    doc["drives"]["elbow"]["gear_ratio"] = 60.0  # the robot file's value is used where it gives one
    assert load_robot(write(tmp_path, doc, urdf_text(extra=trans))).joints[1].motor.gear_ratio == 60.0


def test_continuous_joint_with_limits_in_the_robot_file_loads(tmp_path):
    robot = load_robot(write(tmp_path, changed(limits={"elbow": {"q": [-6.0, 6.0]}}),
                             urdf_text(j2_type="continuous", j2_limit='<limit effort="5" velocity="2"/>')))
    assert robot.joints[1].q_limits == (-6.0, 6.0) and robot.joints[1].qd_limits == (-2.0, 2.0)


# -- problems ------------------------------------------------------------------------------------------
def test_missing_urdf_file(tmp_path):
    (p,) = problems(tmp_path, changed(kinematics={"urdf": "nope.urdf", "base_link": "base_link",
                                                  "tip_link": "tool"}))
    assert p.startswith("nope.urdf: URDF file not found (") and "nope.urdf)" in p


def test_malformed_urdf(tmp_path):
    (p,) = problems(tmp_path, urdf="<robot name='x'><link name='a'></robot>")
    assert p.startswith("two.urdf: not a readable URDF file: not well-formed XML: ")


def test_joint_naming_a_missing_link(tmp_path):
    (p,) = problems(tmp_path, urdf=urdf_text(j2_parent="link9"))
    assert p == "two.urdf: <joint name=\"elbow\">: parent link 'link9' is not a link of the file"


def test_missing_base_or_tip_link_gets_a_suggestion(tmp_path):
    (p,) = problems(tmp_path, changed(kinematics={"urdf": "two.urdf", "base_link": "base_link",
                                                  "tip_link": "tol"}))
    assert p == "kinematics.tip_link: no link 'tol' in two.urdf; did you mean 'tool'?"


def test_tip_not_below_base(tmp_path):
    (p,) = problems(tmp_path, changed(kinematics={"urdf": "two.urdf", "base_link": "link2",
                                                  "tip_link": "link1"}))
    assert p == "kinematics.tip_link: link 'link1' is not below base_link 'link2' in two.urdf"


def test_a_loop_is_reported(tmp_path):
    loop = ('<joint name="back" type="fixed"><parent link="tool"/><child link="link1"/></joint>')
    (p,) = problems(tmp_path, urdf=urdf_text(extra=loop))
    assert p == ('two.urdf: <link name="link1">: a loop: the link is the child of both <joint name="shoulder"> '
                 'and <joint name="back"> (a URDF is a tree)')


def test_prismatic_joint_on_the_chain(tmp_path):
    (p,) = problems(tmp_path, urdf=urdf_text(j2_type="prismatic"))
    assert p.startswith('two.urdf: <joint name="elbow">: prismatic joints are not supported')


def test_continuous_joint_without_limits(tmp_path):
    (p,) = problems(tmp_path, urdf=urdf_text(j2_type="continuous", j2_limit='<limit effort="5" velocity="2"/>'))
    assert p == ('two.urdf: <joint name="elbow">: continuous joint without position limits: give '
                 'limits.elbow.q in the robot file')


def test_joint_without_velocity_limit(tmp_path):
    (p,) = problems(tmp_path, urdf=urdf_text(j2_limit='<limit lower="-1" upper="1" effort="5" velocity="0"/>'))
    assert p == 'two.urdf: <joint name="elbow">: no velocity limit (<limit velocity> > 0): give limits.elbow.qd'


def test_non_physical_inertial(tmp_path):
    bad = ('<inertial><origin xyz="0 0 0"/><mass value="1.0"/>'
           '<inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.05"/></inertial>')
    (p,) = problems(tmp_path, urdf=urdf_text(link2_inertial=bad))
    assert p.startswith('two.urdf: <link name="link2"> <inertial>: principal moments (0.01, 0.01, 0.05) '
                        "violate the triangle inequality")
    neg = bad.replace('izz="0.05"', 'izz="-0.05"')
    (p,) = problems(tmp_path, urdf=urdf_text(link2_inertial=neg))
    assert p.startswith('two.urdf: <link name="link2"> <inertial>: inertia tensor is not positive semi-definite')


def test_drives_must_match_the_moving_joints(tmp_path):
    doc = robot_doc()
    doc["drives"]["elbo"] = doc["drives"].pop("elbow")
    assert problems(tmp_path, doc) == [
        "drives.elbo: not a moving joint of the chain from 'base_link' to 'tool' in two.urdf (shoulder, elbow); "
        "did you mean 'elbow'?",
        "drives: missing the drive of joint 'elbow' (every moving joint of the chain needs one: shoulder, elbow)"]


def test_limits_of_an_unknown_joint(tmp_path):
    (p,) = problems(tmp_path, changed(limits={"tool_mount": {"q": [-1.0, 1.0]}}))
    assert p.startswith("limits.tool_mount: not a moving joint of the chain")


def test_gear_ratio_missing_everywhere(tmp_path):
    doc = robot_doc()
    del doc["drives"]["elbow"]["gear_ratio"]
    assert problems(tmp_path, doc) == [
        "drives.elbow.gear_ratio: missing (give it here, or a <transmission> with a mechanicalReduction for "
        "the joint in two.urdf)"]


def test_drive_field_problems_name_the_drive(tmp_path):
    doc = robot_doc()
    doc["drives"]["elbow"]["resistance"] = -1.0
    assert problems(tmp_path, doc) == ["drives.elbow.resistance: must be > 0 (got -1.0)"]


def test_joints_and_kinematics_together(tmp_path):
    doc = changed(joints=[])
    assert "joints: give either joints or kinematics (a URDF file), not both" in problems(tmp_path, doc)


def test_cli_reports_a_broken_urdf_without_traceback(tmp_path):
    path = write(tmp_path, urdf=urdf_text(j2_type="prismatic"))
    proc = subprocess.run([sys.executable, "-m", "manipctl.cli", "describe", str(path)],
                          capture_output=True, text=True)
    assert proc.returncode == 2
    assert "two.yaml: two.urdf: <joint name=\"elbow\">: prismatic joints are not supported" in proc.stderr
    assert "Traceback" not in proc.stderr


# -- the placement form of the file schema -----------------------------------------------------------
def _frames_dict(tmp_path) -> dict:
    return robot_to_dict(load_robot(write(tmp_path)))


def test_placement_form_accepts_rpy(tmp_path):
    data = _frames_dict(tmp_path)
    data["joints"][1]["origin"] = {"xyz": [0.4, 0.0, 0.0], "rpy": [1.5707963267948966, 0.0, 0.0]}
    robot = robot_from_dict(data)
    np.testing.assert_allclose(robot.joints[1].frame.rotation, [[1, 0, 0], [0, 0, -1], [0, 1, 0]], atol=1e-16)


def test_placement_form_rejects_a_non_rotation_and_a_non_unit_axis(tmp_path):
    data = _frames_dict(tmp_path)
    data["joints"][0]["origin"]["rotation"] = [[1.0, 0.0, 0.0], [0.0, 0.7071068, -0.7071068], [0.0, 0.7071068,
                                                                                                0.7071068]]
    data["joints"][1]["axis"] = [0.0, 2.0, 0.0]
    with pytest.raises(RobotFileError) as info:
        robot_from_dict(data, "frames.yaml")
    lines = info.value.problems
    assert len(lines) == 2
    assert lines[0].startswith("joints[0].origin: rotation must be a proper rotation matrix")
    assert lines[1] == "joints[1].axis: must be a unit vector (|axis| = 2) (got [0.0, 2.0, 0.0])"


def test_placement_form_needs_one_form_for_every_joint(tmp_path):
    data = _frames_dict(tmp_path)
    data["joints"][1] = robot_to_dict(load_robot("planar2"))["joints"][1]
    with pytest.raises(RobotFileError) as info:
        robot_from_dict(data, "mixed.yaml")
    assert "joints[1]: every joint must use the same form (origin and axis, or dh)" in info.value.problems


def test_example_robot_data_paths_need_the_package(tmp_path, monkeypatch):
    from importlib import metadata

    from manipctl.description import list_robots

    def missing(name):
        raise metadata.PackageNotFoundError(name)

    monkeypatch.setattr(metadata, "distribution", missing)
    doc = changed(kinematics={"urdf": "example-robot-data:ur_description/urdf/ur5_robot.urdf",
                              "base_link": "base_link", "tip_link": "tool0"})
    assert problems(tmp_path, doc) == [
        "kinematics.urdf: 'example-robot-data:ur_description/urdf/ur5_robot.urdf' needs the example-robot-data "
        "package, which is not installed (pip install 'manipctl[robots]')"]
    listed = {e.name: e for e in list_robots()}
    assert listed["ur5"].n_joints == 0 and "pip install 'manipctl[robots]'" in listed["ur5"].description
    assert listed["puma560"].n_joints == 6
