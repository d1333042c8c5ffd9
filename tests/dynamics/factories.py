"""Robot factories, tolerances and independent references for the dynamics tests.

* :func:`random_robot` draws a random serial revolute arm (random D-H rows, physically valid
  inertials, random payload position) as a frozen :class:`Robot`;
* :func:`catalog_robot` loads a catalog robot; a catalog entry that does not load fails the test
  (it is never skipped: loading needs none of the optional dependencies);
* :func:`pinocchio_model` builds an independent :mod:`pinocchio` model of a robot + payload
  directly from the :class:`Robot` fields (not from manipctl's parameter conversion).

The suite runs with ``--import-mode=importlib``, so this module is loaded by ``conftest.py`` under
the name ``dynamics_factories``; test modules import it with ``from dynamics_factories import ...``.

Tolerances (all relative, infinity norm, see :func:`rel_err`):

* ``REL_EXACT = 1e-9``: two exact formulations (Lagrange-Euler, RNEA/CRBA, Pinocchio) of the same
  quantity. Observed differences are ~1e-14 (pure round-off of ~10^3 flops); 1e-9 is the
  accuracy the tests ask for and leaves 10^4-10^5 of margin.
* ``REL_ROUNDOFF = 1e-12``: identities evaluated twice from the *same* kernels (e.g. dynamics_terms
  vs the separate RNEA/CRBA wrappers, skew-symmetry, linearity in the payload): only a few
  roundings apart.
* ``REL_FD = 1e-7``: exact derivatives vs a 5-point central difference with step ``FD_STEP``.
  The stencil's truncation error is h^4/30 |f^(5)| ~ 3e-14 |f| for unit-scale angular
  frequencies and its round-off ~1.5 eps |f| / h ~ 3e-13 |f|; 1e-7 allows derivatives of
  several orders of magnitude larger than unity without masking a wrong derivative (an error
  in a single term is O(1) relative).
"""

from __future__ import annotations

import numpy as np

from manipctl.description.robot import DH, Joint, Link, Motor, Payload, Robot

REL_EXACT = 1e-9
REL_ROUNDOFF = 1e-12
REL_FD = 1e-7
FD_STEP = 1e-3

#: seeds of the random arms: 24 arms with 1..7 joints (>= 20 as required)
RANDOM_ARM_SEEDS = tuple(range(24))
CATALOG = ("puma560", "puma3", "planar2")
PAYLOADS = (0.0, 10.0, 20.0)

_SPECIAL_ALPHAS = (0.0, np.pi / 2, -np.pi / 2, np.pi)


def rel_err(a, b, floor: float = 0.0) -> float:
    """``|a - b|_inf / max(|b|_inf, floor, tiny)``.

    ``floor`` is the natural magnitude of the quantity when ``b`` itself can vanish (Coriolis
    torques of a one-joint arm, gravity about a vertical axis); see :func:`torque_floor`.
    """
    a = np.asarray(a, float)
    b = np.asarray(b, float)
    return float(np.max(np.abs(a - b)) / max(float(np.max(np.abs(b))), floor, 1e-300))


def torque_floor(M: np.ndarray, gravity: np.ndarray, mass: np.ndarray, *rates) -> float:
    """Natural torque scale, N m: ``|M|_inf * sum(|rate|_inf)`` plus the torque of the total mass
    under gravity on a 1 mm lever. ``rates`` are the velocity-squared/acceleration terms in play
    (e.g. ``qd**2`` for Coriolis, ``qdd`` for inertia)."""
    inertial = float(np.max(np.abs(M))) * sum(float(np.max(np.abs(r))) for r in rates)
    return inertial + 1e-3 * float(np.linalg.norm(gravity)) * float(np.sum(mass))


def arm_from_seed(seed: int):
    """(robot, payload_mass, rng) for one seeded random arm; N cycles through 1..7."""
    rng = np.random.default_rng(1000 + seed)
    n = 1 + seed % 7
    robot = random_robot(rng, n)
    payload = float(rng.uniform(0.0, 20.0))
    return robot, payload, rng


def random_rotation(rng: np.random.Generator) -> np.ndarray:
    """Uniformly random rotation matrix (QR of a Gaussian matrix, det +1)."""
    Q, R = np.linalg.qr(rng.normal(size=(3, 3)))
    Q = Q * np.sign(np.diag(R))
    if np.linalg.det(Q) < 0:
        Q[:, 0] = -Q[:, 0]
    return Q


def random_inertial(rng: np.random.Generator) -> Link:
    """A physically valid rigid body: mass > 0, COM inertia PSD with the triangle inequality.

    The principal inertias come from principal second moments s_x, s_y, s_z >= 0 of a mass
    distribution (I_xx = s_y + s_z, ...), so I_xx + I_yy >= I_zz etc. hold by construction; the
    principal axes are rotated randomly, giving non-zero products of inertia.
    """
    mass = rng.uniform(0.5, 15.0)
    s = mass * rng.uniform(1e-3, 4e-2, size=3)
    principal = np.array([s[1] + s[2], s[0] + s[2], s[0] + s[1]])
    Rot = random_rotation(rng)
    inertia = Rot @ np.diag(principal) @ Rot.T
    com = rng.uniform(-0.3, 0.3, size=3)
    return Link(mass=mass, com=com, inertia=0.5 * (inertia + inertia.T))


def random_dh(rng: np.random.Generator) -> DH:
    """Random standard D-H row; half of the twists are the special values 0, +-pi/2, pi."""
    alpha = (float(rng.choice(_SPECIAL_ALPHAS)) if rng.random() < 0.5
             else rng.uniform(-np.pi, np.pi))
    offset = rng.uniform(-np.pi, np.pi) if rng.random() < 0.5 else 0.0
    return DH(a=rng.uniform(-0.6, 0.6), alpha=alpha, d=rng.uniform(-0.4, 0.4), offset=offset)


def _motor(rng: np.random.Generator) -> Motor:
    return Motor(rotor_inertia=rng.uniform(1e-4, 5e-4), viscous_friction=rng.uniform(5e-4, 2e-3),
                 torque_constant=0.228, back_emf_constant=0.228, resistance=1.6,
                 inductance=4.8e-3, gear_ratio=rng.uniform(20.0, 120.0))


def random_robot(rng: np.random.Generator, n: int, *, random_gravity: bool | None = None) -> Robot:
    """A random N-joint revolute arm with a 0-20 kg payload at a random point of the last frame.

    Parameters
    ----------
    rng : numpy.random.Generator
    n : int
        Number of joints, >= 1.
    random_gravity : bool, optional
        Gravity of 9.81 m/s^2 along a random base direction (default: a coin flip) instead of
        ``(0, 0, -9.81)``.
    """
    if random_gravity is None:
        random_gravity = bool(rng.random() < 0.5)
    if random_gravity:
        u = rng.normal(size=3)
        gravity = 9.81 * u / np.linalg.norm(u)
    else:
        gravity = np.array([0.0, 0.0, -9.81])
    joints = tuple(
        Joint(name=f"j{i + 1}", dh=random_dh(rng), q_limits=(-np.pi, np.pi), qd_limits=(-3.0, 3.0),
              link=random_inertial(rng), motor=_motor(rng))
        for i in range(n)
    )
    payload = Payload(mass_range=(0.0, 20.0), com=rng.uniform(-0.2, 0.2, size=3))
    return Robot(name=f"random{n}", description="random test arm", source="tests/dynamics",
                 gravity=gravity, joints=joints, payload=payload)


def random_state(rng: np.random.Generator, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Random (q, qd, qdd): angles U(-pi, pi), velocities N(0, 1.5^2), accelerations N(0, 4^2)."""
    return rng.uniform(-np.pi, np.pi, n), rng.normal(0.0, 1.5, n), rng.normal(0.0, 4.0, n)


def catalog_robot(name: str) -> Robot:
    """Catalog robot ``name``, loaded as users load it.

    Any error propagates and fails the calling test: a broken catalog file (or loader) must not turn
    the Pinocchio cross-check into a skip. There is no optional dependency to skip for here: the
    loader needs only manipctl's required dependencies (pydantic, PyYAML, numpy); Pinocchio, the
    optional one, is imported by :func:`pinocchio_model`, a test extra that ``make test`` installs.
    """
    from manipctl.description.loader import load_robot

    return load_robot(name)


# -- Pinocchio reference ------------------------------------------------------------------------
def _rz(t: float) -> np.ndarray:
    c, s = np.cos(t), np.sin(t)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _rx(t: float) -> np.ndarray:
    c, s = np.cos(t), np.sin(t)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def dh_fixed_placement(dh: DH):
    """``pinocchio.SE3`` of ``Rot_z(offset) Trans_z(d) Trans_x(a) Rot_x(alpha)`` (frame i in the
    frame of joint i after its rotation by q_i)."""
    import pinocchio as pin

    return (pin.SE3(_rz(dh.offset), np.zeros(3)) * pin.SE3(np.eye(3), np.array([0.0, 0.0, dh.d]))
            * pin.SE3(np.eye(3), np.array([dh.a, 0.0, 0.0])) * pin.SE3(_rx(dh.alpha), np.zeros(3)))


def pinocchio_model(robot: Robot, payload_mass: float = 0.0):
    """Independent Pinocchio model of ``robot`` carrying ``payload_mass`` kg.

    Joint i is a revolute-Z joint placed at D-H frame i-1 (so its motion is ``Rot_z(q_i)`` about
    z_{i-1}); body i's inertia (mass, COM, COM inertia, all in frame i) is attached to joint i
    through the fixed part ``Rot_z(offset_i) Trans_z(d_i) Trans_x(a_i) Rot_x(alpha_i)``, which is
    also the placement of joint i+1. The payload is a second body (point mass at ``payload.com``
    in frame N) on the last joint. ``model.gravity`` is the robot's gravity vector.

    Returns
    -------
    (pinocchio.Model, pinocchio.Data)
    """
    import pinocchio as pin

    model = pin.Model()
    parent = 0
    placement = pin.SE3.Identity()
    for k, jt in enumerate(robot.joints):
        jid = model.addJoint(parent, pin.JointModelRZ(), placement, jt.name)
        X = dh_fixed_placement(jt.dh)
        lk = jt.link
        model.appendBodyToJoint(jid, pin.Inertia(float(lk.mass), np.array(lk.com, float),
                                                 np.array(lk.inertia, float)), X)
        if k == robot.n - 1 and payload_mass != 0.0:
            model.appendBodyToJoint(jid, pin.Inertia(float(payload_mass),
                                                     np.array(robot.payload.com, float),
                                                     np.zeros((3, 3))), X)
        parent = jid
        placement = X
    model.gravity = pin.Motion(np.array(robot.gravity, float), np.zeros(3))
    return model, model.createData()


class PinocchioReference:
    """Thin wrapper giving M, coriolis, gravity, inverse dynamics and derivatives from Pinocchio."""

    def __init__(self, robot: Robot, payload_mass: float = 0.0):
        import pinocchio as pin

        self.pin = pin
        self.model, self.data = pinocchio_model(robot, payload_mass)
        zero = self.model.copy()
        zero.gravity = pin.Motion(np.zeros(3), np.zeros(3))
        self.model0, self.data0 = zero, zero.createData()

    def mass_matrix(self, q):
        M = np.array(self.pin.crba(self.model, self.data, np.asarray(q, float)))
        return np.triu(M) + np.triu(M, 1).T

    def gravity(self, q):
        q = np.asarray(q, float)
        return np.array(self.pin.computeGeneralizedGravity(self.model, self.data, q))

    def nonlinear(self, q, qd):
        return np.array(self.pin.nonLinearEffects(self.model, self.data, np.asarray(q, float),
                                                  np.asarray(qd, float)))

    def coriolis(self, q, qd):
        return self.nonlinear(q, qd) - self.gravity(q)

    def rnea(self, q, qd, qdd):
        return np.array(self.pin.rnea(self.model, self.data, np.asarray(q, float),
                                      np.asarray(qd, float), np.asarray(qdd, float)))

    def rnea_derivatives(self, q, qd, qdd, gravity: bool = True):
        model, data = (self.model, self.data) if gravity else (self.model0, self.data0)
        dq, dv, da = self.pin.computeRNEADerivatives(model, data, np.asarray(q, float),
                                                     np.asarray(qd, float), np.asarray(qdd, float))
        da = np.array(da)
        return np.array(dq), np.array(dv), np.triu(da) + np.triu(da, 1).T

    def gravity_jacobian(self, q):
        return np.array(self.pin.computeGeneralizedGravityDerivatives(self.model, self.data,
                                                                      np.asarray(q, float)))

    def joint_frames(self, q):
        """Base poses (4x4) of the joint frames after motion, oMi for i = 1..N."""
        self.pin.forwardKinematics(self.model, self.data, np.asarray(q, float))
        return [self.data.oMi[i].homogeneous for i in range(1, self.model.njoints)]
