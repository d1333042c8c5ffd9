"""Strict schema of a robot description file, and its one-line-per-problem error report.

The file format (SI units only, standard D-H, one entry per joint from base to tip)::

    name: puma3
    description: text
    source: provenance of every number
    gravity: [0.0, 0.0, -9.81]            # m/s^2, base frame
    joints:
      - name: waist
        type: revolute                    # the only joint type supported
        dh: {a: 0.0, alpha: 1.5707963267948966, d: 0.0, offset: 0.0}   # m, rad
        limits: {q: [-2.79, 2.79], qd: [-3.0, 3.0]}                     # rad, rad/s
        link:
          mass: 0.0                       # kg
          com: [0.0, 0.0, 0.0]            # m, frame i
          inertia: {xx: 0.175, yy: 0.35, zz: 0.175, xy: 0.0, yz: 0.0, xz: 0.0}  # kg m^2, COM
        motor:
          rotor_inertia: 2.0e-4           # J_m, kg m^2 (> 0: the motor model divides by it)
          viscous_friction: 1.48e-3       # B_m, N m s/rad (>= 0)
          torque_constant: 0.228          # K_a, N m/A (> 0)
          back_emf_constant: 0.228        # K_b, V s/rad (>= 0)
          resistance: 1.6                 # R_a, ohm (> 0)
          inductance: 4.8e-3              # L_a, H (> 0)
          gear_ratio: 62.6111             # 1/N_i (> 0)
          voltage_limit: 40.0             # V, optional (null or > 0)
          peak_torque: 0.9                # N m at the motor shaft, optional: the drive's current limit is
                                          #   peak_torque / torque_constant unless current_limit is given
          current_limit: 3.9              # A, optional (null or > 0): the drive's armature-current limit
          rated_torque: 0.9               # N m at the motor shaft, optional: the rating a run's peak torque
                                          #   is judged against (reported and flagged, not enforced)
    payload:
      mass_range: [0.0, 20.0]             # kg, 0 <= lower <= upper
      com: [0.0, 0.0, 0.4318]             # m, point mass in the last link's frame
      rated_mass: 2.5                     # kg, optional: the arm's rated payload (heavier is beyond it)

Every number has a physical range (lengths |x| <= 100 m, link masses <= 1e4 kg, inertias |I| <= 1e4 kg m^2,
rotor inertia <= 10 kg m^2, torque and back-emf constants <= 100, resistance in (0, 1e4] ohm, inductance in
(0, 10] H, gear ratio in (0, 1e4], voltage limit <= 1e5 V, peak and rated torque in (0, 1e4] N m, current
limit in (0, 1e5] A, payload and rated payload <= 1e4 kg, |gravity| <= 100 m/s^2)
and a robot has at most :data:`manipctl.limits.MAX_JOINTS` (12) joints: the design's cost grows steeply with
N (and nothing beyond these ranges is a manipulator; outside them the dynamics overflow).

Every key is required except ``motor.voltage_limit``, ``motor.peak_torque`` and ``motor.current_limit``
(the drive's current limit: ``current_limit`` in A, else ``peak_torque / torque_constant``, else none; see
:attr:`manipctl.description.robot.Motor.effective_current_limit`), ``motor.rated_torque`` (the torque rating
runs are judged against, else ``peak_torque``: :attr:`manipctl.description.robot.Motor.torque_rating`) and
``payload.rated_mass``; unknown keys are errors (there are no
``*_deg`` fields: degrees are not accepted anywhere). Numbers must be finite; an int is accepted
where a float is expected, a bool or a string is not.

Inertia convention: ``xy``, ``yz``, ``xz`` are the off-diagonal entries of the inertia tensor
(``I_xy = -integral(x y dm)``), so the tensor is ``[[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]]``
(as in Corke's Robotics Toolbox and URDF). A physical tensor is positive semi-definite and its
principal moments I1 <= I2 <= I3 satisfy the triangle inequality I1 + I2 >= I3. Both are checked
with the tolerance ``INERTIA_REL_TOL * trace`` (:data:`INERTIA_REL_TOL` = 1e-9), which absorbs
the rounding of the eigenvalue solver and of decimal input, e.g. a thin rod (0, I, I) or a
tensor on the boundary such as (0.066, 0.086, 0.020), while rejecting any violation larger than
one part in 10^9 of the trace.

Two other forms describe the joints differently (the rest of the file is the same):

* the *placement form*: each joint has ``origin: {xyz: [..], rpy: [..]}`` (or ``rotation``, a 3x3 proper
  rotation) and ``axis: [..]`` (a unit vector) instead of ``dh``, as a URDF joint, and its link's
  inertials are in the joint frame (:class:`FrameRobotSpec`); every joint of a file uses one form;
* the *URDF form*: ``kinematics: {urdf, base_link, tip_link}``, ``drives: {<joint>: <motor>}`` and an
  optional ``limits: {<joint>: {q, qd}}`` instead of ``joints`` (:class:`UrdfRobotSpec`; read by
  :mod:`manipctl.description.urdf` into the placement form).

Validation never stops at the first problem: :func:`validate_robot_data` returns every problem of
the data, one line each, ``<field path>: <rule> (got <value>)``, e.g.
``joints[1].motor.resistance: must be > 0 (got -1.6)``. The loader prefixes each line with the
file name (see :class:`manipctl.errors.RobotFileError`).
"""

from __future__ import annotations

import difflib
import typing
from collections import Counter
from typing import Annotated, Any

import numpy as np
from pydantic import (
    AfterValidator,
    BaseModel,
    BeforeValidator,
    ConfigDict,
    Field,
    ValidationError,
    model_validator,
)
from pydantic_core import PydanticCustomError

from manipctl.limits import MAX_JOINTS

__all__ = [
    "INERTIA_REL_TOL",
    "FRAME_REL_TOL",
    "DHSpec",
    "OriginSpec",
    "FrameJointSpec",
    "FrameRobotSpec",
    "KinematicsSpec",
    "DriveSpec",
    "LimitsOverrideSpec",
    "UrdfRobotSpec",
    "robot_form",
    "LimitsSpec",
    "InertiaSpec",
    "LinkSpec",
    "MotorSpec",
    "JointSpec",
    "PayloadSpec",
    "RobotSpec",
    "inertia_problem",
    "validate_robot_data",
    "format_value",
]

INERTIA_REL_TOL: float = 1e-9
"""Relative tolerance (times the trace) of the positive-semi-definite and triangle checks."""

FRAME_REL_TOL: float = 1e-9
"""Tolerance of the orthonormality of a joint rotation and of the unit length of a joint axis."""

_CUSTOM = "manipctl"  # pydantic error type of the checks defined here


def _fail(text: str, show_input: bool = True) -> PydanticCustomError:
    # The template is a bare placeholder so that braces in ``text`` are never interpreted.
    return PydanticCustomError(_CUSTOM, "{text}", {"text": text, "show_input": show_input})


# -- field types -------------------------------------------------------------------------------
def _list_of(n: int, what: str):
    def check(value: Any) -> Any:
        if not isinstance(value, list) or len(value) != n:
            raise _fail(f"must be a list of {n} {what}")
        return value

    return BeforeValidator(check)


def _ordered(value: list[float]) -> list[float]:
    if value[0] > value[1]:
        raise _fail("lower end exceeds upper end")
    return value


def _revolute(value: str) -> str:
    if value != "revolute":
        raise _fail("only revolute joints are supported")
    return value


def _rotor_inertia(value: float) -> float:
    if not value > 0.0:
        raise _fail("must be > 0, since the motor model divides by the rotor inertia J_m")
    return value


NonNegative = Annotated[float, Field(ge=0.0)]
Positive = Annotated[float, Field(gt=0.0)]


def _bounded(lo: float, hi: float, *, lo_open: bool = False) -> Any:
    """A float in [lo, hi] ((lo, hi] with ``lo_open``): the physical range of a field (see ``RANGES``)."""
    return Annotated[float, Field(gt=lo, le=hi) if lo_open else Field(ge=lo, le=hi)]


#: Lengths (m), masses (kg), inertias (kg m^2) of links: within what any manipulator has, so nothing in the
#: dynamics overflows (a gear ratio of 1e300 squared is inf; the compiled kernels then fail).
Length = _bounded(-100.0, 100.0)
Angle = _bounded(-100.0, 100.0)
Vector3 = Annotated[list[Length], _list_of(3, "numbers")]
Interval = Annotated[list[float], _list_of(2, "numbers [lower, upper]"), AfterValidator(_ordered)]
MassRange = Annotated[
    list[_bounded(0.0, 1.0e4)], _list_of(2, "numbers [lower, upper]"), AfterValidator(_ordered)
]
AngleInterval = Annotated[list[Angle], _list_of(2, "numbers [lower, upper]"), AfterValidator(_ordered)]
SpeedInterval = Annotated[list[_bounded(-1.0e4, 1.0e4)], _list_of(2, "numbers [lower, upper]"),
                          AfterValidator(_ordered)]
Inertia = _bounded(-1.0e4, 1.0e4)
Name = Annotated[str, Field(min_length=1)]


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", strict=True, allow_inf_nan=False, frozen=True)


# -- models ------------------------------------------------------------------------------------
class DHSpec(_Strict):
    """Standard D-H row: a, d in m; alpha, offset in rad."""

    a: Length
    alpha: Angle
    d: Length
    offset: Angle


class LimitsSpec(_Strict):
    """Joint-angle (rad) and joint-velocity (rad/s) limits, each [lower, upper]."""

    q: AngleInterval
    qd: SpeedInterval


def inertia_problem(inertia: np.ndarray, rel_tol: float = INERTIA_REL_TOL) -> str | None:
    """Say why a 3x3 inertia tensor is not physical, or return None if it is.

    Parameters
    ----------
    inertia : ndarray, shape (3, 3)
        Symmetric inertia tensor about the centre of mass, kg m^2.
    rel_tol : float
        Tolerance relative to ``|trace|``.

    Returns
    -------
    str or None
        ``None`` when the tensor is positive semi-definite and its principal moments satisfy
        I1 + I2 >= I3 (within ``rel_tol * |trace|``), else a one-line reason.
    """
    tensor = np.asarray(inertia, dtype=float)
    moments = np.linalg.eigvalsh(tensor)  # ascending
    tol = rel_tol * abs(float(np.trace(tensor)))
    shown = "(" + ", ".join(f"{m:.6g}" for m in moments) + ")"
    if moments[0] < -tol:
        return f"inertia tensor is not positive semi-definite: principal moments {shown}"
    if moments[0] + moments[1] < moments[2] - tol:
        return (f"principal moments {shown} violate the triangle inequality I1 + I2 >= I3 "
                "of a rigid body")
    return None


class InertiaSpec(_Strict):
    """Inertia tensor entries about the COM, frame-i axes, kg m^2 (see the module notes)."""

    xx: Inertia
    yy: Inertia
    zz: Inertia
    xy: Inertia
    yz: Inertia
    xz: Inertia

    def matrix(self) -> np.ndarray:
        """The tensor, shape (3, 3), kg m^2."""
        return np.array([[self.xx, self.xy, self.xz],
                         [self.xy, self.yy, self.yz],
                         [self.xz, self.yz, self.zz]], dtype=float)

    @model_validator(mode="after")
    def _physical(self) -> "InertiaSpec":
        reason = inertia_problem(self.matrix())
        if reason is not None:
            entries = ", ".join(f"{k}={getattr(self, k):g}" for k in type(self).model_fields)
            raise _fail(f"{reason} (got {entries})", show_input=False)
        return self


class LinkSpec(_Strict):
    """Link inertials: mass (kg), COM in frame i (m), inertia about the COM."""

    mass: _bounded(0.0, 1.0e4)
    com: Vector3
    inertia: InertiaSpec


class MotorSpec(_Strict):
    """DC motor and gear of one joint, motor-side SI quantities."""

    rotor_inertia: Annotated[float, AfterValidator(_rotor_inertia), Field(le=10.0)]
    viscous_friction: _bounded(0.0, 1.0e3)
    torque_constant: _bounded(0.0, 100.0, lo_open=True)
    back_emf_constant: _bounded(0.0, 100.0)
    resistance: _bounded(0.0, 1.0e4, lo_open=True)
    inductance: _bounded(0.0, 10.0, lo_open=True)
    gear_ratio: _bounded(0.0, 1.0e4, lo_open=True)
    voltage_limit: _bounded(0.0, 1.0e5, lo_open=True) | None = None
    peak_torque: _bounded(0.0, 1.0e4, lo_open=True) | None = None  # N m at the motor shaft (rating)
    current_limit: _bounded(0.0, 1.0e5, lo_open=True) | None = None  # A, the drive's current limit
    rated_torque: _bounded(0.0, 1.0e4, lo_open=True) | None = None  # N m at the motor: judged against, not enforced


class JointSpec(_Strict):
    """One revolute joint."""

    name: Name
    type: Annotated[str, AfterValidator(_revolute)]
    dh: DHSpec
    limits: LimitsSpec
    link: LinkSpec
    motor: MotorSpec


class PayloadSpec(_Strict):
    """Payload point mass: mass range (kg) and position in the last link's frame (m)."""

    mass_range: MassRange
    com: Vector3
    rated_mass: _bounded(0.0, 1.0e4) | None = None  # kg, the arm's rated payload (optional)


class RobotSpec(_Strict):
    """A whole robot description file."""

    name: Name
    description: str
    source: Name
    gravity: Annotated[list[_bounded(-100.0, 100.0)], _list_of(3, "numbers")]
    joints: Annotated[list[JointSpec], Field(min_length=1, max_length=MAX_JOINTS)]
    payload: PayloadSpec


def _unit_axis(value: list[float]) -> list[float]:
    norm = float(np.linalg.norm(np.asarray(value, float)))
    if not abs(norm - 1.0) <= FRAME_REL_TOL:
        raise _fail(f"must be a unit vector (|axis| = {norm:.12g})")
    return value


Matrix3 = Annotated[list[Vector3], _list_of(3, "rows of 3 numbers")]


class OriginSpec(_Strict):
    """Placement of a joint frame in its parent link's frame: ``xyz`` (m) and either ``rpy`` (rad, URDF's
    fixed-axis roll, pitch, yaw: R = Rot_z(yaw) Rot_y(pitch) Rot_x(roll)) or ``rotation`` (3x3)."""

    xyz: Vector3
    rpy: Annotated[list[Angle], _list_of(3, "numbers")] | None = None
    rotation: Matrix3 | None = None

    def matrix(self) -> np.ndarray:
        """The rotation (3, 3)."""
        if self.rotation is not None:
            return np.array(self.rotation, dtype=float)
        return rpy_matrix(self.rpy)

    @model_validator(mode="after")
    def _one_rotation(self) -> "OriginSpec":
        if (self.rpy is None) == (self.rotation is None):
            raise _fail("give exactly one of rpy and rotation", show_input=False)
        if self.rotation is not None:
            R = np.array(self.rotation, dtype=float)
            err = float(np.max(np.abs(R.T @ R - np.eye(3))))
            if not err <= FRAME_REL_TOL or not np.linalg.det(R) > 0.0:
                raise _fail("rotation must be a proper rotation matrix (orthonormal within "
                            f"{FRAME_REL_TOL:g}, determinant +1; got max |R^T R - I| = {err:.3g}, "
                            f"det = {np.linalg.det(R):.6g}); give rpy for hand-written values",
                            show_input=False)
        return self


def rpy_matrix(rpy) -> np.ndarray:
    """URDF's ``rpy``: ``Rot_z(yaw) Rot_y(pitch) Rot_x(roll)``, shape (3, 3)."""
    r, p, y = (float(v) for v in rpy)
    cr, sr, cp, sp, cy, sy = np.cos(r), np.sin(r), np.cos(p), np.sin(p), np.cos(y), np.sin(y)
    return np.array([[cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
                     [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
                     [-sp, cp * sr, cp * cr]])


class FrameJointSpec(_Strict):
    """One revolute joint in placement form: ``origin`` in the parent link's frame, ``axis`` in the joint
    frame; the link's inertials in the joint frame."""

    name: Name
    type: Annotated[str, AfterValidator(_revolute)]
    origin: OriginSpec
    axis: Annotated[Vector3, AfterValidator(_unit_axis)]
    limits: LimitsSpec
    link: LinkSpec
    motor: MotorSpec


class FrameRobotSpec(RobotSpec):
    """A robot description whose joints are placements."""

    joints: Annotated[list[FrameJointSpec], Field(min_length=1, max_length=MAX_JOINTS)]


class KinematicsSpec(_Strict):
    """The URDF file (relative to the robot file) and the chain from ``base_link`` to ``tip_link``."""

    urdf: Name
    base_link: Name
    tip_link: Name


class DriveSpec(MotorSpec):
    """A joint's drive; ``gear_ratio`` may come from the URDF's ``<transmission>`` instead."""

    gear_ratio: _bounded(0.0, 1.0e4, lo_open=True) | None = None


class LimitsOverrideSpec(_Strict):
    """Limits replacing the URDF's, either or both."""

    q: AngleInterval | None = None
    qd: SpeedInterval | None = None


class UrdfRobotSpec(_Strict):
    """A robot description whose kinematics and inertials come from a URDF file."""

    name: Name
    description: str
    source: Name
    gravity: Annotated[list[_bounded(-100.0, 100.0)], _list_of(3, "numbers")]
    kinematics: KinematicsSpec
    drives: dict[Name, DriveSpec]
    limits: dict[Name, LimitsOverrideSpec] = Field(default_factory=dict)
    payload: PayloadSpec


def robot_form(data: Any) -> str:
    """``"urdf"`` (a ``kinematics`` key), ``"frames"`` (joints with ``origin``/``axis``) or ``"dh"``."""
    if isinstance(data, dict) and "kinematics" in data:
        return "urdf"
    joints = data.get("joints") if isinstance(data, dict) else None
    if isinstance(joints, list) and any(isinstance(j, dict) and ("origin" in j or "axis" in j)
                                        for j in joints):
        return "frames"
    return "dh"


# -- problem report ----------------------------------------------------------------------------
_VALUE_WIDTH = 80


def format_value(value: Any) -> str:
    """Short ``repr`` of an offending value for a problem line (at most 80 characters)."""
    text = repr(value)
    if len(text) > _VALUE_WIDTH:
        text = text[: _VALUE_WIDTH - 3] + "..."
    return text


def _format_path(loc: tuple) -> str:
    out = ""
    for part in loc:
        if isinstance(part, int):
            out += f"[{part}]"
        else:
            out += ("." if out else "") + str(part)
    return out or "(top level)"


def _model_at(loc: tuple, root: type[BaseModel] = RobotSpec) -> type[BaseModel] | None:
    """The schema model holding the last element of ``loc`` (for key suggestions)."""
    model: type[BaseModel] = root
    for part in loc[:-1]:
        if isinstance(part, int):
            continue
        field = model.model_fields.get(str(part))
        if field is None:
            return None
        inner = _find_model(field.annotation)
        if inner is None:
            return None
        model = inner
    return model


def _find_model(annotation: Any) -> type[BaseModel] | None:
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return annotation
    for arg in typing.get_args(annotation):
        found = _find_model(arg)
        if found is not None:
            return found
    return None


def _number_text(x: float) -> str:
    return f"{x:g}"


def _describe(error: dict, root: type[BaseModel] = RobotSpec) -> str:
    kind = error["type"]
    loc = tuple(error["loc"])
    value = error.get("input")
    ctx = error.get("ctx") or {}
    got = f" (got {format_value(value)})"
    if kind == _CUSTOM:
        return error["msg"] + (got if ctx.get("show_input", True) else "")
    if kind == "missing":
        return "missing required key"
    if kind == "extra_forbidden":
        key = str(loc[-1]) if loc else ""
        hint = ""
        if key.endswith("_deg"):
            hint = "; degrees are not accepted, give SI values (rad)"
        else:
            model = _model_at(loc, root)
            if model is not None:
                close = difflib.get_close_matches(key, list(model.model_fields), n=1)
                if close:
                    hint = f"; did you mean {close[0]!r}?"
        return f"unknown key{hint}{got}"
    if kind in ("float_type", "int_type", "float_parsing"):
        if isinstance(value, bool):
            return f"must be a number, not a boolean{got}"
        if isinstance(value, str):
            return f"must be a number, not a string{got}"
        return f"must be a finite number{got}"
    if kind == "finite_number":
        return f"must be a finite number{got}"
    if kind == "greater_than":
        return f"must be > {_number_text(ctx['gt'])}{got}"
    if kind == "greater_than_equal":
        return f"must be >= {_number_text(ctx['ge'])}{got}"
    if kind == "less_than_equal":
        return f"must be <= {_number_text(ctx['le'])} (the physical range of the field){got}"
    if kind == "less_than":
        return f"must be < {_number_text(ctx['lt'])} (the physical range of the field){got}"
    if kind == "too_long" and loc == ("joints",):
        n = len(value) if isinstance(value, list) else "?"
        return (f"at most {MAX_JOINTS} joints are supported (got {n}): the design's cost grows steeply with "
                "the number of joints")
    if kind == "string_type":
        return f"must be a string{got}"
    if kind == "string_too_short":
        return f"must not be empty{got}"
    if kind == "list_type":
        return f"must be a list{got}"
    if kind == "too_short" and loc == ("joints",):
        return f"must list at least one joint{got}"
    if kind in ("model_type", "model_attributes_type", "dict_type"):
        return f"must be a mapping{got}"
    return f"{error['msg']}{got}"  # not expected; still one line, no pydantic dump


def _duplicate_names(data: dict) -> list[str]:
    joints = data.get("joints")
    if not isinstance(joints, list):
        return []
    names = [(i, j.get("name")) for i, j in enumerate(joints) if isinstance(j, dict)]
    counts = Counter(name for _, name in names if isinstance(name, str))
    problems = []
    first: dict[str, int] = {}
    for i, name in names:
        if not isinstance(name, str) or counts[name] < 2:
            continue
        if name in first:
            problems.append(f"joints[{i}].name: duplicate joint name, also used by "
                            f"joints[{first[name]}] (got {format_value(name)})")
        else:
            first[name] = i
    return problems


def validate_robot_data(data: Any) -> tuple[BaseModel | None, list[str]]:
    """Validate parsed robot data against the schema.

    Parameters
    ----------
    data
        The parsed file (normally a dict).

    Returns
    -------
    spec : RobotSpec, FrameRobotSpec, UrdfRobotSpec or None
        The validated model (by the form of the data, :func:`robot_form`), or None when there is any
        problem. A :class:`UrdfRobotSpec` still needs its URDF file read
        (:func:`manipctl.description.urdf.robot_data_from_urdf`).
    problems : list of str
        Every problem found, one line each (``<field path>: <rule> (got <value>)``); empty when
        ``spec`` is not None.
    """
    if not isinstance(data, dict):
        return None, [f"(top level): must be a mapping of robot fields (got "
                      f"{type(data).__name__} {format_value(data)})"]
    root = {"dh": RobotSpec, "frames": FrameRobotSpec, "urdf": UrdfRobotSpec}[robot_form(data)]
    problems: list[str] = []
    spec: BaseModel | None = None
    try:
        spec = root.model_validate(data)
    except ValidationError as exc:
        problems += [f"{_format_path(tuple(e['loc']))}: {_describe(e, root)}" for e in exc.errors()]
    if root is UrdfRobotSpec and "joints" in data:
        problems.append("joints: give either joints or kinematics (a URDF file), not both")
    if root is FrameRobotSpec:
        mixed = [i for i, j in enumerate(data["joints"]) if isinstance(j, dict) and "dh" in j]
        if mixed:
            problems.append(f"joints[{mixed[0]}]: every joint must use the same form (origin and axis, "
                            "or dh)")
    problems += _duplicate_names(data)
    return (spec if not problems else None), problems
