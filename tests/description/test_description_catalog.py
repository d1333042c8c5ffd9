"""The catalog: every file loads and round-trips; the numbers are the documented ones; the two
inertia changes of puma3 do to the dynamics exactly what the provenance says.

The dynamics checks use a tiny numpy mass matrix written here from the textbook Jacobian form
M(q) = sum_i m_i Jv_i^T Jv_i + Jw_i^T R_i I_i R_i^T Jw_i, independent of manipctl.dynamics. It is
itself checked against the closed-form two-link arm (planar2) and against methods §10.1 numbers.
"""

from __future__ import annotations

import json
import os
import math
from dataclasses import FrozenInstanceError, replace
from pathlib import Path

import numpy as np
import pytest
import yaml

from manipctl.description import (
    CatalogEntry,
    Link,
    Robot,
    list_robots,
    load_robot,
    robot_from_dict,
    robot_to_dict,
)

CATALOG = ["panda", "planar2", "puma3", "puma3-hd", "puma560", "ur5"]
ROUND = 1e-12  # rounding-level agreement of two float evaluations of the same quantity
DEG = math.pi / 180


# -- an independent rigid-body model -----------------------------------------------------------
def _dh(a, alpha, d, offset, q):
    t = q + offset
    ct, st, ca, sa = math.cos(t), math.sin(t), math.cos(alpha), math.sin(alpha)
    return np.array([[ct, -ca * st, sa * st, a * ct],
                     [st, ca * ct, -sa * ct, a * st],
                     [0.0, sa, ca, d],
                     [0.0, 0.0, 0.0, 1.0]])


def _frames(robot: Robot, q) -> list[np.ndarray]:
    frames = [np.eye(4)]
    for row, qi in zip(robot.dh_table(), q):
        frames.append(frames[-1] @ _dh(*row, qi))
    return frames


def _jacobians(frames, link: int, point):
    """Linear and angular Jacobians (3, n) of a point fixed to link ``link`` (0-based)."""
    n = len(frames) - 1
    jv, jw = np.zeros((3, n)), np.zeros((3, n))
    for j in range(link + 1):
        z, o = frames[j][:3, 2], frames[j][:3, 3]
        jv[:, j] = np.cross(z, point - o)
        jw[:, j] = z
    return jv, jw


def mass_matrix_and_gravity(robot: Robot, q, payload_mass: float = 0.0, inertias=None):
    """M(q) (n, n) and the gravity torque G(q) (n,) with M qdd + C qd + G = tau."""
    inertias = [j.link.inertia for j in robot.joints] if inertias is None else inertias
    frames = _frames(robot, q)
    n = robot.n
    m_mat, grav = np.zeros((n, n)), np.zeros(n)
    for i, joint in enumerate(robot.joints):
        rot = frames[i + 1][:3, :3]
        com = (frames[i + 1] @ np.r_[joint.link.com, 1.0])[:3]
        jv, jw = _jacobians(frames, i, com)
        m_mat += joint.link.mass * jv.T @ jv + jw.T @ rot @ inertias[i] @ rot.T @ jw
        grav -= joint.link.mass * jv.T @ robot.gravity
    tip = (frames[n] @ np.r_[robot.payload.com, 1.0])[:3]
    jv, _ = _jacobians(frames, n - 1, tip)
    m_mat += payload_mass * jv.T @ jv
    grav -= payload_mass * jv.T @ robot.gravity
    return m_mat, grav


def coriolis(robot: Robot, q, qd, inertias=None, h: float = 1e-6):
    """C(q, qd) qd from the Christoffel symbols of M (central differences, step h rad)."""
    n = robot.n
    dm = np.zeros((n, n, n))  # dm[k] = dM/dq_k
    for k in range(n):
        e = np.zeros(n)
        e[k] = h
        dm[k] = (mass_matrix_and_gravity(robot, q + e, inertias=inertias)[0]
                 - mass_matrix_and_gravity(robot, q - e, inertias=inertias)[0]) / (2 * h)
    # c_i = sum_jk (dM_ij/dq_k - 0.5 dM_jk/dq_i) qd_j qd_k
    return np.einsum("kij,j,k->i", dm, qd, qd) - 0.5 * np.einsum("ijk,j,k->i", dm, qd, qd)


def random_states(robot: Robot, count: int, seed: int):
    rng = np.random.default_rng(seed)
    qlim, qdlim = robot.q_limits(), robot.qd_limits()
    q = rng.uniform(qlim[:, 0], qlim[:, 1], size=(count, robot.n))
    qd = rng.uniform(qdlim[:, 0], qdlim[:, 1], size=(count, robot.n))
    return q, qd


def toolbox_inertias(robot: Robot) -> list[np.ndarray]:
    """The PUMA link inertias as in Corke's toolbox, i.e. the catalog's with both changes undone."""
    inertias = [np.array(j.link.inertia) for j in robot.joints]
    inertias[0] = np.diag([0.0, 0.35, 0.0])
    inertias[2] = np.diag([0.066, 0.086, 0.0125])
    return inertias


# -- catalog listing and round trips -----------------------------------------------------------
def test_list_robots_lists_the_six_entries():
    entries = list_robots()
    assert [e.name for e in entries] == CATALOG
    assert {e.name: e.n_joints for e in entries} == {"panda": 7, "planar2": 2, "puma3": 3, "puma3-hd": 3,
                                                     "puma560": 6, "ur5": 6}
    for entry in entries:
        assert isinstance(entry, CatalogEntry)
        assert entry.description == load_robot(entry.name).description != ""
        assert Path(entry.path).is_file() and Path(entry.path).name == f"{entry.name}.yaml"
    with pytest.raises(FrozenInstanceError):
        entries[0].name = "other"


@pytest.mark.parametrize("name", CATALOG)
def test_catalog_file_loads_and_round_trips(name, tmp_path):
    robot = load_robot(name)
    assert robot.name == name
    assert robot.origin == f"catalog:{name}"
    data = robot_to_dict(robot)
    again = robot_from_dict(data)
    assert again == robot
    assert robot_to_dict(again) == data
    json.dumps(data)  # plain Python: usable in a JSON manifest
    file = tmp_path / f"{name}.yaml"
    file.write_text(yaml.safe_dump(data, sort_keys=False), encoding="utf-8")
    from_file = load_robot(file)
    assert from_file == robot
    assert from_file.origin == os.path.abspath(file)
    # the catalog file itself loads by path too
    entry = next(e for e in list_robots() if e.name == name)
    assert load_robot(Path(entry.path)) == robot


@pytest.mark.parametrize("name", CATALOG)
def test_catalog_file_has_a_provenance_header_and_source(name):
    entry = next(e for e in list_robots() if e.name == name)
    text = Path(entry.path).read_text(encoding="utf-8")
    header = text.split("\nname:")[0]
    assert text.startswith(f"# {name}:")
    assert len(header.splitlines()) >= 8
    assert len(load_robot(name).source) > 100


@pytest.mark.parametrize("name", ["puma3", "puma560"])
def test_documented_inertia_changes_are_in_header_and_source(name):
    robot = load_robot(name)
    for text in (robot.source, Path(next(e.path for e in list_robots()
                                         if e.name == name)).read_text(encoding="utf-8")):
        flat = " ".join(text.replace("#", " ").split())
        assert "(0, 0.35, 0) -> (0.175, 0.35, 0.175)" in flat
        assert "0.0125 -> 0.020" in flat


def test_robot_is_immutable():
    robot = load_robot("puma3")
    with pytest.raises(FrozenInstanceError):
        robot.name = "x"
    with pytest.raises(ValueError):
        robot.gravity[2] = 0.0
    with pytest.raises(ValueError):
        robot.joints[1].link.inertia[0, 0] = 1.0


def test_equality_compares_values_and_ignores_origin():
    a, b = load_robot("puma3"), robot_from_dict(robot_to_dict(load_robot("puma3")), "x")
    assert a == b and a.origin != b.origin
    link = a.joints[1].link
    heavier = a.with_joint_changes(1, link=Link(mass=link.mass, com=link.com,
                                                inertia=link.inertia * 1.01))
    assert heavier != a
    assert replace(a, gravity=np.array([0.0, 0.0, -9.80])) != a


# -- puma3 numbers: methods §10 -------------------------------------------------------------------
SPEC_10_1 = [  # d, a, alpha, mass, com, (Ixx, Iyy, Izz) as in the toolbox, limits in deg
    (0.0, 0.0, math.pi / 2, 0.0, (0.0, 0.0, 0.0), (0.0, 0.35, 0.0), (-160, 160)),
    (0.0, 0.4318, 0.0, 17.4, (-0.3638, 0.006, 0.2275), (0.13, 0.524, 0.539), (-45, 225)),
    (0.15005, 0.0203, -math.pi / 2, 4.8, (-0.0203, -0.0141, 0.070), (0.066, 0.086, 0.0125),
     (-225, 45)),
]
SPEC_10_2 = [  # J_m, gear ratio, B_m, K_a = K_b, R_a, L_a
    (200e-6, 62.6111, 1.48e-3, 0.228, 1.6, 4.8e-3),
    (200e-6, 107.815, 0.817e-3, 0.228, 1.6, 4.8e-3),
    (200e-6, 53.7063, 1.38e-3, 0.228, 1.6, 4.8e-3),
]
CATALOG_INERTIA = [(0.175, 0.35, 0.175), (0.13, 0.524, 0.539), (0.066, 0.086, 0.020)]


def test_puma3_matches_spec_section_10_tables():
    robot = load_robot("puma3")
    assert robot.n == 3
    np.testing.assert_array_equal(robot.gravity, [0.0, 0.0, -9.81])
    for joint, row, motor, inertia in zip(robot.joints, SPEC_10_1, SPEC_10_2, CATALOG_INERTIA):
        d, a, alpha, mass, com, _toolbox_inertia, (lo, hi) = row
        assert (joint.dh.d, joint.dh.a, joint.dh.offset) == (d, a, 0.0)
        assert joint.dh.alpha == alpha  # exact: the file holds repr(pi/2)
        assert joint.link.mass == mass
        np.testing.assert_array_equal(joint.link.com, com)
        np.testing.assert_array_equal(joint.link.inertia, np.diag(inertia))
        assert joint.q_limits == pytest.approx((lo * DEG, hi * DEG), abs=ROUND)
        assert joint.qd_limits == (-3.0, 3.0)
        m = joint.motor
        assert (m.rotor_inertia, m.gear_ratio, m.viscous_friction, m.torque_constant,
                m.back_emf_constant, m.resistance, m.inductance) == (motor[0], motor[1], motor[2],
                                                                   motor[3], motor[3], motor[4],
                                                                   motor[5])
        assert m.voltage_limit == 40.0
    assert robot.payload.mass_range == (0.0, 20.0)
    np.testing.assert_array_equal(robot.payload.com, [0.0, 0.0, 0.4318])
    # inertias differ from the toolbox only where documented
    for i, (row, inertia) in enumerate(zip(SPEC_10_1, CATALOG_INERTIA)):
        changed = [k for k in range(3) if row[5][k] != inertia[k]]
        assert changed == {0: [0, 2], 1: [], 2: [2]}[i]


def test_puma3_derived_quantities_match_spec_section_10_3():
    # methods §10.3 prints J_r to 3 decimals, K_u to integers and R_L to 0.1: compare at half a unit
    robot = load_robot("puma3")
    jm, gr = robot.motor_array("rotor_inertia"), robot.motor_array("gear_ratio")
    ka, la, ra = (robot.motor_array(k) for k in ("torque_constant", "inductance", "resistance"))
    np.testing.assert_allclose(jm * gr**2, [0.784, 2.325, 0.577], atol=5e-4)
    np.testing.assert_allclose(ka * gr / la, [2974, 5121, 2551], atol=0.5)
    np.testing.assert_allclose(ra / la, 333.3, atol=0.05)


def test_independent_model_reproduces_spec_numbers_with_toolbox_inertias():
    # methods §10.1 [N]: at q = 0 with no payload M and G as below (3 decimals / 2 decimals);
    # with 20 kg M_22 = 9.44, M_23 = 4.02, G_2 = 120.6. Tolerance: half the last printed digit.
    robot = load_robot("puma3")
    inertias = toolbox_inertias(robot)
    m0, g0 = mass_matrix_and_gravity(robot, np.zeros(3), inertias=inertias)
    np.testing.assert_allclose(m0, [[2.892, -0.079, -0.055], [-0.079, 1.625, 0.110],
                                    [-0.055, 0.110, 0.110]], atol=5e-4)
    np.testing.assert_allclose(g0, [0.0, 31.94, 0.0], atol=5e-3)
    m20, g20 = mass_matrix_and_gravity(robot, np.zeros(3), payload_mass=20.0, inertias=inertias)
    assert m20[1, 1] == pytest.approx(9.44, abs=5e-3)
    assert m20[1, 2] == pytest.approx(4.02, abs=5e-3)
    assert g20[1] == pytest.approx(120.6, abs=0.05)


def test_independent_model_matches_closed_form_two_link_arm():
    # planar2: textbook M and G of a two-link arm with uniform rods (gravity along -y0)
    robot = load_robot("planar2")
    a, m = 0.5, 3.0
    lc, inertia = a / 2, m * a**2 / 12
    assert [j.link.mass for j in robot.joints] == [m, m]
    for joint in robot.joints:
        np.testing.assert_array_equal(joint.link.com, [-lc, 0.0, 0.0])
        np.testing.assert_array_equal(joint.link.inertia, np.diag([0.0, inertia, inertia]))
    q_all, _ = random_states(robot, 50, seed=3)
    for q in q_all:
        c2 = math.cos(q[1])
        m11 = m * lc**2 + inertia + m * (a**2 + lc**2 + 2 * a * lc * c2) + inertia
        m12 = m * (lc**2 + a * lc * c2) + inertia
        m22 = m * lc**2 + inertia
        g1 = 9.81 * (m * lc * math.cos(q[0]) + m * (a * math.cos(q[0])
                                                     + lc * math.cos(q[0] + q[1])))
        g2 = 9.81 * m * lc * math.cos(q[0] + q[1])
        mm, gg = mass_matrix_and_gravity(robot, q)
        np.testing.assert_allclose(mm, [[m11, m12], [m12, m22]], rtol=0, atol=ROUND)
        np.testing.assert_allclose(gg, [g1, g2], rtol=0, atol=1e-11)


# -- the two inertia changes -------------------------------------------------------------------
def test_link1_axis_is_its_own_y_axis():
    # the reason the link-1 change is harmless: omega_1 = qd_1 z_0, and z_0 = y_1 in frame 1,
    # at every q (alpha_1 = +pi/2); the link-1 COM is on that axis.
    robot = load_robot("puma3")
    for q in random_states(robot, 20, seed=1)[0]:
        rot1 = _frames(robot, q)[1][:3, :3]
        np.testing.assert_allclose(rot1.T @ [0.0, 0.0, 1.0], [0.0, 1.0, 0.0], atol=ROUND)
    np.testing.assert_array_equal(robot.joints[0].link.com, [0.0, 0.0, 0.0])


@pytest.mark.parametrize("name", ["puma3", "puma560", "puma3-hd"])
def test_link1_inertia_change_leaves_the_dynamics_unchanged(name):
    robot = load_robot(name)
    toolbox = [np.array(j.link.inertia) for j in robot.joints]
    toolbox[0] = np.diag([0.0, 0.35, 0.0])  # undo only the link-1 change
    q_all, qd_all = random_states(robot, 100, seed=7)
    for q, qd in zip(q_all, qd_all):
        m_cat, g_cat = mass_matrix_and_gravity(robot, q, payload_mass=20.0)
        m_tb, g_tb = mass_matrix_and_gravity(robot, q, payload_mass=20.0, inertias=toolbox)
        np.testing.assert_allclose(m_cat, m_tb, rtol=0, atol=ROUND)
        np.testing.assert_allclose(g_cat, g_tb, rtol=0, atol=ROUND)
        # kinetic energy 0.5 qd' M qd is the same
        assert 0.5 * qd @ m_cat @ qd == pytest.approx(0.5 * qd @ m_tb @ qd, rel=ROUND)
    # Coriolis/centrifugal terms too (finite differences of two pointwise-equal M: the
    # difference is rounding / h ~ 1e-10)
    for q, qd in zip(q_all[:10], qd_all[:10]):
        np.testing.assert_allclose(coriolis(robot, q, qd), coriolis(robot, q, qd, toolbox),
                                   rtol=0, atol=1e-8)


def test_the_unchanged_dynamics_check_can_fail():
    # guard for the test above: the same comparison detects a 0.01 kg m^2 change of I_yy1 and of
    # link 2's I_xx (a link that turns about two non-parallel axes)
    robot = load_robot("puma3")
    q_all, _ = random_states(robot, 100, seed=7)
    for link, axis in [(0, 1), (1, 0)]:
        changed = [np.array(j.link.inertia) for j in robot.joints]
        changed[link][axis, axis] += 0.01
        diffs = [np.abs(mass_matrix_and_gravity(robot, q)[0]
                        - mass_matrix_and_gravity(robot, q, inertias=changed)[0]).max()
                 for q in q_all]
        assert max(diffs) > 1e-3


def test_link3_inertia_change_only_adds_to_m11():
    # I_zz3 0.0125 -> 0.020 adds 0.0075 (z_3 . z_0)^2 to M_11 and nothing else (joints 2 and 3
    # turn about y_3, whose moment I_yy3 is kept)
    robot = load_robot("puma3")
    toolbox = [np.array(j.link.inertia) for j in robot.joints]
    toolbox[2] = np.diag([0.066, 0.086, 0.0125])
    q_all, _ = random_states(robot, 200, seed=11)
    largest_abs, largest_rel = 0.0, 0.0
    for q in q_all:
        z3 = _frames(robot, q)[3][:3, 2]
        expected = np.zeros((3, 3))
        expected[0, 0] = (0.020 - 0.0125) * z3[2] ** 2
        delta = (mass_matrix_and_gravity(robot, q)[0]
                 - mass_matrix_and_gravity(robot, q, inertias=toolbox)[0])
        np.testing.assert_allclose(delta, expected, rtol=0, atol=ROUND)
        largest_abs = max(largest_abs, delta[0, 0])
        largest_rel = max(largest_rel, delta[0, 0] / mass_matrix_and_gravity(robot, q)[0][0, 0])
    # the change is real (reaches its bound 0.0075 where z_3 is vertical) but small: measured
    # 0.45 % of M_11 at most in this sample (M_11 >= 1.54 kg m^2 here)
    assert 0.0074 < largest_abs <= 0.0075 + ROUND
    assert largest_rel < 0.005


# -- the other catalog robots ------------------------------------------------------------------
def test_puma3_hd_is_puma3_with_the_section_13_5_changes():
    base, hd = load_robot("puma3"), load_robot("puma3-hd")
    np.testing.assert_allclose(hd.motor_array("gear_ratio"), 1.5 * base.motor_array("gear_ratio"),
                               rtol=ROUND)
    np.testing.assert_allclose(hd.motor_array("gear_ratio"), [93.92, 161.72, 80.56], atol=5e-3)
    np.testing.assert_array_equal(hd.motor_array("rotor_inertia"), [1.8e-3] * 3)
    assert hd.payload.mass_range == (0.0, 2.5)
    # everything else identical
    d_base, d_hd = robot_to_dict(base), robot_to_dict(hd)
    for d in (d_base, d_hd):
        for key in ("name", "description", "source"):
            d.pop(key)
        d["payload"].pop("mass_range")
        for joint in d["joints"]:
            joint["motor"].pop("gear_ratio")
            joint["motor"].pop("rotor_inertia")
    assert d_base == d_hd


WRIST_PUMA560_PY = [  # d, a, alpha, m, r, I, Jm, |G|, B, qlim deg (Corke's Puma560.py)
    (0.4318, 0.0, math.pi / 2, 0.82, (0, 0.019, 0), (1.8e-3, 1.3e-3, 1.8e-3), 33e-6, 76.0364,
     71.2e-6, (-110, 170)),
    (0.0, 0.0, -math.pi / 2, 0.34, (0, 0, 0), (0.3e-3, 0.4e-3, 0.3e-3), 33e-6, 71.923, 82.6e-6,
     (-100, 100)),
    (0.0, 0.0, 0.0, 0.09, (0, 0, 0.032), (0.15e-3, 0.15e-3, 0.04e-3), 33e-6, 76.686, 36.7e-6,
     (-266, 266)),
]


def test_puma560_first_three_joints_are_puma3_and_wrist_matches_toolbox():
    puma3, puma560 = load_robot("puma3"), load_robot("puma560")
    assert puma560.n == 6
    assert puma560.joints[:3] == puma3.joints
    for joint, row in zip(puma560.joints[3:], WRIST_PUMA560_PY):
        d, a, alpha, mass, com, inertia, jm, gear, bm, (lo, hi) = row
        assert (joint.dh.d, joint.dh.a, joint.dh.alpha, joint.link.mass) == (d, a, alpha, mass)
        np.testing.assert_array_equal(joint.link.com, com)
        np.testing.assert_array_equal(joint.link.inertia, np.diag(inertia))
        assert (joint.motor.rotor_inertia, joint.motor.gear_ratio,
                joint.motor.viscous_friction) == (jm, gear, bm)
        assert joint.q_limits == pytest.approx((lo * DEG, hi * DEG), abs=ROUND)
    assert puma560.payload.mass_range == puma3.payload.mass_range


def test_puma560_payload_is_at_the_same_point_as_puma3s():
    # frame-6 origin == wrist centre == (0, 0, 0.4318) in frame 3, at every posture
    puma3, puma560 = load_robot("puma3"), load_robot("puma560")
    for q in random_states(puma560, 20, seed=5)[0]:
        p6 = _frames(puma560, q)[6] @ np.r_[puma560.payload.com, 1.0]
        p3 = _frames(puma3, q[:3])[3] @ np.r_[puma3.payload.com, 1.0]
        np.testing.assert_allclose(p6, p3, atol=ROUND)


def test_planar2_moves_in_a_vertical_plane():
    robot = load_robot("planar2")
    np.testing.assert_array_equal(robot.gravity, [0.0, -9.81, 0.0])
    assert all(j.dh.alpha == 0.0 and j.dh.d == 0.0 for j in robot.joints)
    assert robot.payload.mass_range == (0.0, 2.0)
    np.testing.assert_array_equal(robot.payload.com, [0.0, 0.0, 0.0])
