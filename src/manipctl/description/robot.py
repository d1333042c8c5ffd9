"""Frozen, validated description of a serial revolute arm with DC motor drives.

A :class:`Robot` is what :func:`manipctl.description.load_robot` returns. Every number is in
SI units. A joint's frame is written in one of two forms, the same for every joint of a robot:

* standard D-H (the *distal* convention of Fu, Gonzalez & Lee 1987)::

      A_i^{i-1} = Rot_z(q_i + offset_i) Trans_z(d_i) Trans_x(a_i) Rot_x(alpha_i)

  with link i's centre of mass and inertia in frame i (the frame at the distal end of link i);
* a placement (:class:`JointFrame`, as a URDF joint): ``A_i^{i-1} = [R_i, p_i] Rot(axis_i, q_i)``,
  with link i's inertials in the joint frame i (origin on the joint axis). Robots read from URDF
  files are of this form.

The payload is a point mass at ``payload.com`` in the last link's frame.
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields, replace

import numpy as np

__all__ = ["DH", "JointFrame", "Link", "Motor", "Joint", "Payload", "Robot", "ROBOT_FORMAT"]

#: ``format`` tag of :meth:`Robot.to_dict`.
ROBOT_FORMAT = "manipctl.Robot/1"


def _ro(a) -> np.ndarray:
    arr = np.array(a, dtype=float)
    arr.setflags(write=False)
    return arr


def _fields_equal(a, b):
    """Field-wise ``==`` of two dataclasses that hold arrays (the generated one cannot)."""
    if a.__class__ is not b.__class__:
        return NotImplemented
    for f in fields(a):
        if not f.compare:
            continue
        x, y = getattr(a, f.name), getattr(b, f.name)
        if isinstance(x, np.ndarray) or isinstance(y, np.ndarray):
            if not np.array_equal(x, y):
                return False
        elif x != y:
            return False
    return True


@dataclass(frozen=True)
class DH:
    """Standard D-H row of one joint (m, rad)."""

    a: float
    alpha: float
    d: float
    offset: float = 0.0


@dataclass(frozen=True)
class JointFrame:
    """Placement of a joint in its parent link's frame, and its axis (URDF ``origin`` and ``axis``).

    Attributes
    ----------
    rotation : ndarray, shape (3, 3)
        Orientation of the joint frame in the parent frame (columns: the joint frame's axes), a proper
        rotation.
    translation : ndarray, shape (3,)
        Origin of the joint frame in the parent frame, m.
    axis : ndarray, shape (3,)
        Unit vector of the joint axis in the joint frame.
    """

    rotation: np.ndarray
    translation: np.ndarray
    axis: np.ndarray

    def __post_init__(self):
        object.__setattr__(self, "rotation", _ro(self.rotation))
        object.__setattr__(self, "translation", _ro(self.translation))
        object.__setattr__(self, "axis", _ro(self.axis))

    def __eq__(self, other):  # arrays compared element-wise
        return _fields_equal(self, other)

    def row(self) -> np.ndarray:
        """The kernels' placement block (5, 3): the rotation's rows, the translation, the axis."""
        return np.concatenate([self.rotation, self.translation[None, :], self.axis[None, :]])


@dataclass(frozen=True)
class Link:
    """Rigid-body inertials of one link.

    Attributes
    ----------
    mass : float
        kg.
    com : ndarray, shape (3,)
        Centre of mass in frame i, m.
    inertia : ndarray, shape (3, 3)
        Inertia tensor about the centre of mass, frame-i axes, kg m^2.
    """

    mass: float
    com: np.ndarray
    inertia: np.ndarray

    def __post_init__(self):
        object.__setattr__(self, "com", _ro(self.com))
        object.__setattr__(self, "inertia", _ro(self.inertia))

    def __eq__(self, other):  # arrays compared element-wise
        return _fields_equal(self, other)


@dataclass(frozen=True)
class Motor:
    """Armature-controlled permanent-magnet DC motor and its ideal gear train.

    ``gear_ratio`` is 1/N_i of the thesis (> 1 for a reduction); the joint angle is
    ``q_i = theta_m_i / gear_ratio``. Motor-side quantities are SI.
    """

    rotor_inertia: float  # J_m, kg m^2
    viscous_friction: float  # B_m, N m s / rad
    torque_constant: float  # K_a, N m / A
    back_emf_constant: float  # K_b, V s / rad
    resistance: float  # R_a, ohm
    inductance: float  # L_a, H
    gear_ratio: float  # 1/N_i
    voltage_limit: float | None = None  # V
    peak_torque: float | None = None  # N m at the motor shaft (the motor's peak rating), optional
    current_limit: float | None = None  # A, the drive's armature-current limit, optional
    rated_torque: float | None = None  # N m at the motor shaft: the rating runs are judged against, not enforced

    @property
    def effective_current_limit(self) -> float | None:
        """The drive's armature-current limit, A: ``current_limit`` if given, else
        ``peak_torque / torque_constant`` (the current of the peak torque), else None (no limit)."""
        if self.current_limit is not None:
            return float(self.current_limit)
        if self.peak_torque is not None:
            return float(self.peak_torque) / float(self.torque_constant)
        return None

    @property
    def torque_rating(self) -> float | None:
        """The torque a run's peak ``K_a |i_a|`` is judged against, N m at the motor: ``rated_torque`` if
        given, else ``peak_torque``, else None (no rating)."""
        if self.rated_torque is not None:
            return float(self.rated_torque)
        return None if self.peak_torque is None else float(self.peak_torque)

    @property
    def inv_gear_ratio(self) -> float:
        """The thesis's N_i = 1 / gear_ratio."""
        return 1.0 / self.gear_ratio


@dataclass(frozen=True)
class Joint:
    """One revolute joint: D-H row or placement, limits, the link it moves and its drive.

    Exactly one of ``dh`` and ``frame`` is set.
    """

    name: str
    dh: DH | None
    q_limits: tuple[float, float]
    qd_limits: tuple[float, float]
    link: Link
    motor: Motor
    type: str = "revolute"
    frame: JointFrame | None = None


@dataclass(frozen=True)
class Payload:
    """Unknown payload: a point mass in ``mass_range`` at ``com`` (last link frame, m); ``rated_mass`` (kg,
    optional) is the arm's rated payload (the maker's rating; a heavier payload is beyond the arm's rating)."""

    mass_range: tuple[float, float]
    com: np.ndarray
    rated_mass: float | None = None

    def __post_init__(self):
        object.__setattr__(self, "com", _ro(self.com))

    def __eq__(self, other):  # arrays compared element-wise
        return _fields_equal(self, other)

    @property
    def nominal_mass(self) -> float:
        """Midpoint of the mass range, kg."""
        return 0.5 * (self.mass_range[0] + self.mass_range[1])


@dataclass(frozen=True)
class Robot:
    """A serial revolute arm with DC motors, gears and a payload range (frozen)."""

    name: str
    description: str
    source: str
    gravity: np.ndarray
    joints: tuple[Joint, ...]
    payload: Payload
    origin: str = field(default="", compare=False)  # file or catalog entry it was loaded from

    def __post_init__(self):
        object.__setattr__(self, "gravity", _ro(self.gravity))
        object.__setattr__(self, "joints", tuple(self.joints))

    def __eq__(self, other):  # arrays compared element-wise; ``origin`` is not compared
        return _fields_equal(self, other)

    @property
    def n(self) -> int:
        """Number of joints N."""
        return len(self.joints)

    @property
    def joint_names(self) -> tuple[str, ...]:
        return tuple(j.name for j in self.joints)

    @property
    def kinematics(self) -> str:
        """``"dh"`` (standard D-H rows) or ``"frames"`` (joint placements, as read from URDF)."""
        return "frames" if self.joints[0].frame is not None else "dh"

    # -- flat arrays, one row per joint ------------------------------------------------------
    def dh_table(self) -> np.ndarray:
        """D-H table, shape (N, 4), columns (a, alpha, d, offset).

        Raises
        ------
        ConfigError
            For a robot whose joints are placements (see :meth:`joint_geometry`).
        """
        if self.kinematics != "dh":
            from manipctl.errors import ConfigError

            raise ConfigError(f"robot {self.name!r} has joint placements (URDF form), not a D-H table")
        return np.array([[j.dh.a, j.dh.alpha, j.dh.d, j.dh.offset] for j in self.joints], float)

    def joint_geometry(self) -> np.ndarray:
        """The kernels' geometry table: the D-H table (N, 4), or the placement table (N, 5, 3) of
        :mod:`manipctl.dynamics.frames`."""
        if self.kinematics == "dh":
            return self.dh_table()
        return np.array([j.frame.row() for j in self.joints], float)

    def motor_array(self, attr: str) -> np.ndarray:
        """One motor attribute for every joint, shape (N,)."""
        return np.array([getattr(j.motor, attr) for j in self.joints], float)

    def q_limits(self) -> np.ndarray:
        """Joint-angle limits, shape (N, 2), rad."""
        return np.array([j.q_limits for j in self.joints], float)

    def qd_limits(self) -> np.ndarray:
        """Joint-velocity limits, shape (N, 2), rad/s."""
        return np.array([j.qd_limits for j in self.joints], float)

    # -- lossless form ------------------------------------------------------------------------
    def to_dict(self) -> dict:
        """Lossless JSON data: ``{"format", "robot": <the file schema>, "origin"}``.

        ``robot`` is :func:`manipctl.description.robot_to_dict` (the robot-file schema, floats written
        exactly); :meth:`from_dict` validates it with the same schema and loader as a file and returns an
        equal robot (every number the same bits, the same ``origin``).
        """
        from manipctl.description.loader import robot_to_dict

        return {"format": ROBOT_FORMAT, "robot": robot_to_dict(self), "origin": self.origin}

    @classmethod
    def from_dict(cls, data: dict) -> "Robot":
        """Rebuild a robot from :meth:`to_dict` (through the schema and loader of robot files).

        Raises
        ------
        RobotFileError
            If the description is invalid (every problem listed).
        ConfigError
            If ``data`` is not robot data of this format.
        """
        from manipctl.description.loader import robot_from_dict
        from manipctl.errors import ConfigError

        if not isinstance(data, dict) or data.get("format") != ROBOT_FORMAT or "robot" not in data:
            got = data.get("format") if isinstance(data, dict) else type(data).__name__
            raise ConfigError(f"robot data: format must be {ROBOT_FORMAT!r} (got {got!r})")
        origin = str(data.get("origin") or "")
        robot = robot_from_dict(data["robot"], source=origin or "<robot data>")
        return robot if robot.origin == origin else replace(robot, origin=origin)

    def content_hash(self) -> str:
        """SHA-256 (hex) of the canonical JSON of the robot's description (``to_dict()["robot"]``; the
        ``origin``, where it was loaded from, is not part of the content, as in ``==``)."""
        from manipctl import serialization as ser
        from manipctl.description.loader import robot_to_dict

        return ser.content_hash({"format": ROBOT_FORMAT, "robot": robot_to_dict(self)})

    def with_joint_changes(self, index: int, *, link: Link | None = None,
                           motor: Motor | None = None) -> "Robot":
        """Return a copy with joint ``index``'s link and/or motor replaced."""
        joints = list(self.joints)
        jt = joints[index]
        joints[index] = replace(jt, link=link or jt.link, motor=motor or jt.motor)
        return replace(self, joints=tuple(joints))
