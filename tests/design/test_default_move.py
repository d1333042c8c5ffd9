"""The default move of an arm (manipctl.trajectory.default_trajectory) stays inside its joint limits, and a
desired motion that leaves them is refused where a region is built around it (the bounds would not cover it).

panda's joint 4 turns in [-3.07, -0.07] rad: the old default (every joint from 0 to 0.5 rad) drove it through
angles the arm cannot reach, and the decomposition's region, clipped to the limits, did not contain the motion.
"""

from __future__ import annotations

import numpy as np
import pytest

from manipctl.decomposition import region_from_trajectory
from manipctl.decomposition.region import region_for_certificate
from manipctl.description import load_robot
from manipctl.errors import ConfigError
from manipctl.trajectory import (DEFAULT_CLEARANCE, DEFAULT_STROKE, cycloidal, default_trajectory,
                                 robot_default_trajectory)

CATALOG = ("planar2", "puma3", "puma560", "ur5", "panda")


@pytest.mark.parametrize("name", CATALOG)
def test_default_move_keeps_its_clearance_to_every_joint_limit(name):
    robot = load_robot(name)
    traj = robot_default_trajectory(robot)
    s = traj.evaluate(np.linspace(0.0, traj.duration, 401))
    lim = robot.q_limits()
    clearance = DEFAULT_CLEARANCE if robot.n != 3 else 0.0  # the thesis move is the thesis's
    assert np.all(s.q.min(axis=0) >= lim[:, 0] + clearance - 1e-12), name
    assert np.all(s.q.max(axis=0) <= lim[:, 1] - clearance + 1e-12), name
    region_from_trajectory(robot, traj)  # accepted: the motion is inside the limits


def test_joints_with_room_start_at_zero_and_the_others_mid_range():
    for name in ("planar2", "puma560", "ur5"):
        robot = load_robot(name)
        traj = robot_default_trajectory(robot)
        np.testing.assert_array_equal(traj.points[0], np.zeros(robot.n))
        np.testing.assert_array_equal(traj.points[-1], np.full(robot.n, DEFAULT_STROKE))
    panda = load_robot("panda")
    traj = robot_default_trajectory(panda)
    lim = panda.q_limits()
    # joint 4: [-3.0718, -0.0698] has no room at 0; joint 6: [-0.0175, 3.7525] leaves 0.0175 rad < 0.1 below 0
    mid = 0.5 * (lim[:, 0] + lim[:, 1]) - 0.5 * DEFAULT_STROKE
    np.testing.assert_array_equal(traj.points[0], [0.0, 0.0, 0.0, round(mid[3], 2), 0.0, round(mid[5], 2), 0.0])
    np.testing.assert_array_equal(traj.points[-1] - traj.points[0], np.full(7, DEFAULT_STROKE))
    # without limits: every joint from 0 (the generic move)
    np.testing.assert_array_equal(default_trajectory(7).points[0], np.zeros(7))


def test_a_range_narrower_than_the_move_is_refused_with_the_joint_named():
    lim = np.array([[-1.0, 1.0], [0.0, 0.6], [-2.0, 2.0], [-2.0, 2.0]])
    with pytest.raises(ConfigError, match="joint 2's range"):
        default_trajectory(4, lim)


def test_a_motion_outside_the_joint_limits_is_refused_where_its_region_is_built():
    panda = load_robot("panda")
    old = cycloidal(np.zeros(7), np.full(7, 0.5), 2.0)  # the old default: joint 4 at 0..0.5 rad
    with pytest.raises(ConfigError, match="panda_joint4.*outside its limits"):
        region_from_trajectory(panda, old)
    with pytest.raises(ConfigError, match="panda_joint4.*outside its limits"):
        region_for_certificate(panda, old)
