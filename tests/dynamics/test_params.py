"""Rigid-body parameters: parallel axis, exact payload addition (methods §1.2), immutability."""

from __future__ import annotations

import numpy as np
import pytest

from manipctl.dynamics.lagrange import pseudo_inertia
from manipctl.dynamics.params import (RigidBodyParams, inertia_about_origin, rigid_body_params,
                                      rigid_body_params_from_arrays)
from manipctl.errors import ConfigError

from dynamics_factories import REL_ROUNDOFF, arm_from_seed, random_inertial


def test_inertia_about_origin_matches_pinocchio_spatial_inertia():
    import pinocchio as pin

    rng = np.random.default_rng(3)
    for _ in range(10):
        lk = random_inertial(rng)
        I_o = inertia_about_origin(lk.mass, lk.com, lk.inertia)
        spatial = pin.Inertia(lk.mass, np.array(lk.com), np.array(lk.inertia)).matrix()
        np.testing.assert_allclose(I_o, spatial[3:, 3:], rtol=0, atol=1e-13)


def test_params_from_robot_fields():
    robot, _, _ = arm_from_seed(9)
    p = rigid_body_params(robot)
    assert p.n == robot.n
    np.testing.assert_array_equal(p.dh, robot.dh_table())
    np.testing.assert_array_equal(p.gravity, robot.gravity)
    for i, jt in enumerate(robot.joints):
        assert p.mass[i] == jt.link.mass
        np.testing.assert_allclose(p.first_moment[i], jt.link.mass * jt.link.com, atol=1e-15)
        np.testing.assert_allclose(p.com[i], jt.link.com, atol=1e-15)


def test_payload_added_exactly_to_last_pseudo_inertia():
    """J_N(xi) = J_N + m_L [r_L; 1][r_L; 1]^T (methods §1.2), other links untouched."""
    robot, _, _ = arm_from_seed(4)
    r = np.append(robot.payload.com, 1.0)
    J0 = pseudo_inertia(rigid_body_params(robot, 0.0))
    for m in (2.5, 10.0, 20.0):
        Jm = pseudo_inertia(rigid_body_params(robot, m))
        np.testing.assert_allclose(Jm[:-1], J0[:-1], rtol=0, atol=0)
        np.testing.assert_allclose(Jm[-1], J0[-1] + m * np.outer(r, r),
                                   rtol=0, atol=REL_ROUNDOFF * np.max(np.abs(Jm[-1])))


def test_pseudo_inertia_psd_for_physical_links():
    """Physically valid inertials (PSD + triangle inequality) give PSD pseudo-inertias."""
    rng = np.random.default_rng(8)
    for _ in range(50):
        lk = random_inertial(rng)
        p = rigid_body_params_from_arrays(np.zeros((1, 4)), [lk.mass], [lk.com], [lk.inertia],
                                          [0, 0, -9.81])
        w = np.linalg.eigvalsh(pseudo_inertia(p)[0])
        assert w.min() > -1e-12 * w.max()


def test_arrays_read_only_contiguous_float64():
    robot, _, _ = arm_from_seed(2)
    p = rigid_body_params(robot, 5.0)
    for name in ("dh", "mass", "first_moment", "inertia_origin", "gravity"):
        arr = getattr(p, name)
        assert arr.dtype == np.float64 and arr.flags.c_contiguous and not arr.flags.writeable
        with pytest.raises(ValueError):
            arr.flat[0] = 1.0
    with pytest.raises(AttributeError):
        p.mass = np.zeros(p.n)  # frozen dataclass


@pytest.mark.parametrize("bad", [-1.0, float("nan"), float("inf")])
def test_bad_payload_mass(bad):
    robot, _, _ = arm_from_seed(1)
    with pytest.raises(ConfigError, match="payload mass must be finite and >= 0"):
        rigid_body_params(robot, bad)


def test_shape_mismatch_rejected():
    with pytest.raises(ValueError, match="mass must have shape"):
        RigidBodyParams(dh=np.zeros((2, 4)), mass=np.ones(3), first_moment=np.zeros((2, 3)),
                        inertia_origin=np.zeros((2, 3, 3)), gravity=np.zeros(3))
