"""Dynamics of robots read from URDF files (joint placements) against Pinocchio's own URDF model.

The reference is ``pin.buildModelFromUrdf`` on the same file, independently of manipctl's URDF reading:
Pinocchio merges fixed joints itself, the moving side branch is locked at zero with
``pin.buildReducedModel``, and the payload is a point body at the tip link's frame. Gravity is given
to Pinocchio in its root (``world``) frame, manipctl's in ``base_link``'s.

The PUMA 560 in URDF form (``tests/description/data/puma560.urdf``, written from the catalog's D-H
table by ``urdf_factories.dh_robot_to_urdf``) must give the D-H form's dynamics.
"""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

from manipctl.description import load_robot, robot_from_dict
from manipctl.description.robot import Robot
from manipctl.dynamics import codegen, recursive
from manipctl.dynamics.params import rigid_body_params
from manipctl.errors import ConfigError

from dynamics_factories import REL_EXACT, REL_ROUNDOFF, rel_err, torque_floor

pin = pytest.importorskip("pinocchio")


def _load_helpers():
    name = "urdf_factories"
    if name not in sys.modules:
        spec = importlib.util.spec_from_file_location(name, Path(__file__).with_name("urdf_factories.py"))
        module = importlib.util.module_from_spec(spec)
        sys.modules[name] = module
        spec.loader.exec_module(module)
    return sys.modules[name]


UF = _load_helpers()
DATA = Path(__file__).resolve().parents[1] / "description" / "data"
GRAVITY = np.array([0.4, -1.1, -9.81])
PAYLOAD_COM = [0.03, -0.02, 0.08]


class PinocchioUrdf:
    """Pinocchio's model of a URDF file, side joints locked at zero, payload point body at ``tip``."""

    def __init__(self, path: Path, locked: list[str], tip: str, gravity_base: np.ndarray, base: str,
                 payload: float, payload_com):
        full = pin.buildModelFromUrdf(str(path))
        ids = [full.getJointId(name) for name in locked]
        model = pin.buildReducedModel(full, ids, pin.neutral(full)) if ids else full
        data = model.createData()
        pin.framesForwardKinematics(model, data, pin.neutral(model))
        R_wb = data.oMf[model.getFrameId(base)].rotation  # base_link is fixed in the world
        model.gravity.linear = R_wb @ np.asarray(gravity_base, float)
        frame = model.frames[model.getFrameId(tip)]
        model.appendBodyToJoint(frame.parentJoint, pin.Inertia(payload, np.asarray(payload_com, float),
                                                               np.zeros((3, 3))), frame.placement)
        self.model, self.data = model, model.createData()

    def q(self, angles):
        """Pinocchio's configuration of joint angles (continuous joints take (cos, sin))."""
        out = np.empty(self.model.nq)
        for k, jm in enumerate(self.model.joints[1:]):
            if jm.nq == 2:
                out[jm.idx_q:jm.idx_q + 2] = (np.cos(angles[k]), np.sin(angles[k]))
            else:
                out[jm.idx_q] = angles[k]
        return out

    def mass_matrix(self, q):
        M = pin.crba(self.model, self.data, self.q(q))
        return np.triu(M) + np.triu(M, 1).T

    def rnea(self, q, qd, qdd):
        return pin.rnea(self.model, self.data, self.q(q), qd, qdd).copy()

    def gravity(self, q):
        return pin.computeGeneralizedGravity(self.model, self.data, self.q(q)).copy()

    def nonlinear(self, q, qd):
        return pin.nonLinearEffects(self.model, self.data, self.q(q), qd).copy()


def _write_random(tmp_path: Path, seed: int, n: int) -> tuple[Path, Path, list[str]]:
    rng = np.random.default_rng(4000 + seed)
    text, names, side = UF.random_urdf(rng, n)
    urdf = tmp_path / "arm.urdf"
    urdf.write_text(text)
    doc = {"name": f"random{seed}", "description": "random URDF chain", "source": "test",
           "gravity": GRAVITY.tolist(),
           "kinematics": {"urdf": "arm.urdf", "base_link": "base_link", "tip_link": "tool"},
           "drives": {name: dict(UF.MOTOR) for name in names},
           "limits": {name: {"q": [-3.0, 3.0]} for name in names},
           "payload": {"mass_range": [0.0, 5.0], "com": PAYLOAD_COM}}
    path = tmp_path / "arm.yaml"
    path.write_text(yaml.safe_dump(doc))
    return path, urdf, side


def _compare(params, ref, rng, states=3, generated=False):
    """The recursive kernels (and with ``generated`` the generated ones, :mod:`manipctl.dynamics.codegen`) against
    Pinocchio at random states."""
    n = params.n
    worst = 0.0
    if generated:
        kern = codegen.dynamics_kernels(params)
        assert kern.method == "unrolled"
        P = kern.pack(params)
    for _ in range(states):
        q, qd, qdd = rng.uniform(-3, 3, n), rng.normal(size=n), rng.normal(size=n)
        M_ref = ref.mass_matrix(q)
        fg = torque_floor(M_ref, params.gravity, params.mass)
        fc = torque_floor(M_ref, params.gravity, params.mass, qd**2)
        ft = torque_floor(M_ref, params.gravity, params.mass, qd**2, qdd)
        errs = [rel_err(recursive.mass_matrix(params, q), M_ref),
                rel_err(recursive.gravity(params, q), ref.gravity(q), fg),
                rel_err(recursive.coriolis(params, q, qd), ref.nonlinear(q, qd) - ref.gravity(q), fc),
                rel_err(recursive.inverse_dynamics(params, q, qd, qdd), ref.rnea(q, qd, qdd), ft)]
        M, b = recursive.bias(params, q, qd)
        errs += [rel_err(M, M_ref), rel_err(b, ref.nonlinear(q, qd), fc)]
        if generated:
            M, b = kern.mass_and_bias(P, q, qd)
            errs += [rel_err(M, M_ref), rel_err(b, ref.nonlinear(q, qd), fc)]
        assert max(errs) <= REL_EXACT, errs
        worst = max(worst, *errs)
    return worst


@pytest.mark.parametrize("seed,n", [(0, 3), (1, 4), (2, 5), (3, 6), (4, 7), (5, 7)])
def test_random_urdf_chains_against_pinocchio(tmp_path, seed, n):
    path, urdf, side = _write_random(tmp_path, seed, n)
    robot = load_robot(path)
    assert robot.kinematics == "frames" and robot.n == n
    rng = np.random.default_rng(seed)
    for payload in (0.0, 3.5):
        ref = PinocchioUrdf(urdf, side, "tool", GRAVITY, "base_link", payload, PAYLOAD_COM)
        # the generated kernels of one general chain (random rotations and axes, fixed links merged, 5 joints;
        # each new geometry compiles for about 5 s): one kernel, both payloads
        _compare(rigid_body_params(robot, payload), ref, rng, generated=seed == 2)


def test_random_urdf_chain_derivatives_against_pinocchio(tmp_path):
    """The placement-form dual-number RNEA (exact derivatives) against Pinocchio's RNEA derivatives."""
    path, urdf, side = _write_random(tmp_path, 9, 6)
    params = rigid_body_params(load_robot(path), 2.0)
    ref = PinocchioUrdf(urdf, side, "tool", GRAVITY, "base_link", 2.0, PAYLOAD_COM)
    rng = np.random.default_rng(9)
    for _ in range(3):
        q, qd, qdd = rng.uniform(-3, 3, 6), rng.normal(size=6), rng.normal(size=6)
        Jq, Jqd, Jqdd = recursive.rnea_derivatives(params, q, qd, qdd)
        pin.computeRNEADerivatives(ref.model, ref.data, ref.q(q), qd, qdd)
        assert rel_err(Jq, ref.data.dtau_dq) <= REL_EXACT
        assert rel_err(Jqd, ref.data.dtau_dv) <= REL_EXACT
        assert rel_err(Jqdd, ref.mass_matrix(q)) <= REL_EXACT


def test_puma560_urdf_file_is_written_from_the_dh_table():
    assert (DATA / "puma560.urdf").read_text() == UF.dh_robot_to_urdf(load_robot("puma560"))


def _puma_pair(payload_com):
    dh = load_robot("puma560")
    data = yaml.safe_load((DATA / "puma560_urdf.yaml").read_text())
    data["payload"]["com"] = list(payload_com)
    urdf = robot_from_dict(data, "puma560_urdf.yaml", base_dir=DATA)
    from dataclasses import replace

    dh = replace(dh, payload=replace(dh.payload, com=np.array(payload_com, float)))
    return dh, urdf


@pytest.mark.parametrize("payload", [0.0, 20.0])
def test_puma560_urdf_form_equals_dh_form(payload):
    dh, urdf = _puma_pair([0.01, -0.02, 0.1])
    assert urdf.kinematics == "frames" and dh.kinematics == "dh"
    assert urdf.joint_names == dh.joint_names
    assert [j.motor for j in urdf.joints] == [j.motor for j in dh.joints]
    pd, pu = rigid_body_params(dh, payload), rigid_body_params(urdf, payload)
    rng = np.random.default_rng(56)
    for _ in range(4):
        q, qd, qdd = rng.uniform(-3, 3, 6), rng.normal(size=6), rng.normal(size=6)
        M = recursive.mass_matrix(pd, q)
        ft = torque_floor(M, pd.gravity, pd.mass, qd**2, qdd)
        fc = torque_floor(M, pd.gravity, pd.mass, qd**2)
        fg = torque_floor(M, pd.gravity, pd.mass)
        assert rel_err(recursive.mass_matrix(pu, q), M) <= REL_EXACT
        assert rel_err(recursive.gravity(pu, q), recursive.gravity(pd, q), fg) <= REL_EXACT
        assert rel_err(recursive.coriolis(pu, q, qd), recursive.coriolis(pd, q, qd), fc) <= REL_EXACT
        assert rel_err(recursive.inverse_dynamics(pu, q, qd, qdd),
                       recursive.inverse_dynamics(pd, q, qd, qdd), ft) <= REL_EXACT
        for a, b in zip(recursive.rnea_derivatives(pu, q, qd, qdd), recursive.rnea_derivatives(pd, q, qd, qdd)):
            assert rel_err(a, b, ft) <= REL_EXACT


def test_puma560_urdf_against_pinocchio():
    _, urdf = _puma_pair(PAYLOAD_COM)
    ref = PinocchioUrdf(DATA / "puma560.urdf", [], "flange", urdf.gravity, "link0", 12.0, PAYLOAD_COM)
    _compare(rigid_body_params(urdf, 12.0), ref, np.random.default_rng(560), states=4)


def test_placement_robot_round_trips_losslessly():
    _, urdf = _puma_pair(PAYLOAD_COM)
    again = Robot.from_dict(urdf.to_dict())
    assert again == urdf and again.content_hash() == urdf.content_hash()
    np.testing.assert_array_equal(again.joint_geometry(), urdf.joint_geometry())
    with pytest.raises(ConfigError, match="joint placements"):
        urdf.dh_table()


def test_placement_robots_run_the_recursive_kernels_behind_the_c_signatures_on_request():
    """``'recursive'`` on a placement robot is the placement recursion itself (the same bits); ``'auto'``
    picks the generated unrolled kernels (checked against Pinocchio above and in tests/perf_kernels);
    ``'expanded'`` needs a D-H table."""
    _, urdf = _puma_pair(PAYLOAD_COM)
    params = rigid_body_params(urdf, 4.0)
    kern = codegen.dynamics_kernels(params, method="recursive")
    assert kern.method == "recursive"
    P = kern.pack(params)
    q, qd = np.linspace(-1.0, 1.0, 6), np.linspace(0.5, -0.3, 6)
    M, b = kern.mass_and_bias(P, q, qd)
    M_ref, b_ref = recursive.bias(params, q, qd)
    np.testing.assert_array_equal(M, M_ref)
    np.testing.assert_array_equal(b, b_ref)
    with pytest.raises(ConfigError, match="needs a D-H table"):
        codegen.dynamics_kernels(params, method="expanded")
    with pytest.raises(ConfigError, match="needs a D-H table"):
        codegen.generate_source(params.dh, params.gravity, "expanded")
    dh_kern = codegen.dynamics_kernels(rigid_body_params(load_robot("puma560"), 4.0), method="recursive")
    with pytest.raises(ConfigError, match="geometry form"):
        dh_kern.pack(params)


def test_dynamics_terms_of_placements_equal_the_separate_kernels():
    _, urdf = _puma_pair(PAYLOAD_COM)
    params = rigid_body_params(urdf, 4.0)
    rng = np.random.default_rng(1)
    q, qd = rng.uniform(-3, 3, 6), rng.normal(size=6)
    M, b = recursive.bias(params, q, qd)
    assert rel_err(M, recursive.mass_matrix(params, q)) <= REL_ROUNDOFF
    np.testing.assert_array_equal(M, M.T)
    floor = torque_floor(M, params.gravity, params.mass, qd**2)
    assert rel_err(b, recursive.coriolis(params, q, qd) + recursive.gravity(params, q), floor) <= REL_ROUNDOFF


# -- the catalog's URDF robots ---------------------------------------------------------------------------
CATALOG_URDF = {  # name: (URDF under example-robot-data's robots folder, base, tip, joints locked at zero)
    "ur5": ("ur_description/urdf/ur5_robot.urdf", "base_link", "tool0", []),
    "panda": ("panda_description/urdf/panda.urdf", "panda_link0", "panda_hand_tcp",
              ["panda_finger_joint1", "panda_finger_joint2"]),
}


@pytest.mark.parametrize("name", sorted(CATALOG_URDF))
def test_catalog_urdf_robots_against_pinocchio(name):
    """ur5 and panda (example-robot-data's URDFs, installed by the test extra) against Pinocchio's model of
    the same files, at both ends of their payload ranges."""
    from manipctl.description.urdf import resolve_urdf

    rel, base, tip, locked = CATALOG_URDF[name]
    robot = load_robot(name)
    path = resolve_urdf("example-robot-data:" + rel, Path("."), name)
    assert path.is_file() and robot.n == len(robot.joint_names) == (7 if name == "panda" else 6)
    rng = np.random.default_rng(len(name))
    # the payload point is stated in the tip link's frame: the robot file's value, not the converted one
    import manipctl.description

    catalog = Path(manipctl.description.__file__).parent / "catalog"
    com = yaml.safe_load((catalog / f"{name}.yaml").read_text())["payload"]["com"]
    for payload in robot.payload.mass_range:
        ref = PinocchioUrdf(path, locked, tip, robot.gravity, base, payload, com)
        _compare(rigid_body_params(robot, payload), ref, rng, states=3, generated=True)
