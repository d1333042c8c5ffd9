"""D-H kinematics: the methods §1.1 matrix, chaining, and agreement with Pinocchio's joint frames."""

from __future__ import annotations

import numpy as np
import pytest

from manipctl.dynamics.kinematics import dh_transform, forward_kinematics, link_transforms

from dynamics_factories import REL_EXACT, PinocchioReference, arm_from_seed, random_state


def _rz(t):
    T = np.eye(4)
    T[:2, :2] = [[np.cos(t), -np.sin(t)], [np.sin(t), np.cos(t)]]
    return T


def _rx(t):
    T = np.eye(4)
    T[1:3, 1:3] = [[np.cos(t), -np.sin(t)], [np.sin(t), np.cos(t)]]
    return T


def _trans(x, y, z):
    T = np.eye(4)
    T[:3, 3] = [x, y, z]
    return T


def test_dh_transform_is_rotz_transz_transx_rotx():
    rng = np.random.default_rng(11)
    for _ in range(20):
        a, alpha, d, theta = rng.uniform(-3, 3, 4)
        expected = _rz(theta) @ _trans(0, 0, d) @ _trans(a, 0, 0) @ _rx(alpha)
        np.testing.assert_allclose(dh_transform(a, alpha, d, theta), expected, rtol=0, atol=1e-15)


def test_link_transforms_and_chain():
    robot, _, rng = arm_from_seed(5)
    dh = robot.dh_table()
    q = rng.uniform(-np.pi, np.pi, robot.n)
    A = link_transforms(dh, q)
    T = forward_kinematics(dh, q)
    assert A.shape == (robot.n, 4, 4) and T.shape == (robot.n + 1, 4, 4)
    np.testing.assert_array_equal(T[0], np.eye(4))
    for i in range(robot.n):
        a, alpha, d, off = dh[i]
        np.testing.assert_allclose(A[i], dh_transform(a, alpha, d, q[i] + off), atol=1e-15)
        np.testing.assert_allclose(T[i + 1], T[i] @ A[i], atol=1e-14)
        Rm = T[i + 1][:3, :3]
        np.testing.assert_allclose(Rm.T @ Rm, np.eye(3), atol=1e-13)


@pytest.mark.parametrize("seed", [0, 3, 6, 13])
def test_frames_match_pinocchio_joint_frames(seed):
    """Pinocchio's joint i frame is D-H frame i-1 turned by q_i about its z axis."""
    robot, payload, rng = arm_from_seed(seed)
    ref = PinocchioReference(robot, payload)
    q, _, _ = random_state(rng, robot.n)
    T = forward_kinematics(robot.dh_table(), q)
    oMi = ref.joint_frames(q)
    for i in range(robot.n):
        expected = T[i] @ _rz(q[i])
        assert np.max(np.abs(oMi[i] - expected)) <= REL_EXACT * max(1.0, np.max(np.abs(expected)))


def test_bad_shapes_raise():
    with pytest.raises(ValueError, match=r"shape \(N, 4\)"):
        link_transforms(np.zeros((3, 3)), np.zeros(3))
    with pytest.raises(ValueError, match=r"q must have shape \(2,\)"):
        forward_kinematics(np.zeros((2, 4)), np.zeros(3))
