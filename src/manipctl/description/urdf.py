"""Robot files whose kinematics and inertials come from a URDF file.

A robot file in this form names a URDF file and the chain to model instead of listing ``joints``::

    kinematics:
      urdf: arm.urdf            # relative to the robot file
      base_link: base_link
      tip_link: tool0
    drives:                     # one per moving joint of the chain, by URDF joint name
      shoulder_pan_joint: {rotor_inertia: ..., ..., gear_ratio: 101.0}
    limits:                     # optional, per joint: replaces the URDF's <limit>
      shoulder_pan_joint: {q: [-3.1, 3.1], qd: [-3.0, 3.0]}
    payload: {mass_range: [0.0, 5.0], com: [0.0, 0.0, 0.05]}   # com in the tip link's frame

The URDF is parsed with :mod:`yourdfpy` (links, joints, inertials, limits); ``<transmission>`` elements,
which yourdfpy does not keep, are read from the same XML with :mod:`lxml` (a simple transmission's
``mechanicalReduction`` is the joint's gear ratio where the drive gives none). The result is the
*placement form* of the robot-file schema (:class:`manipctl.description.schema.FrameRobotSpec`): one
joint per moving (revolute or continuous) URDF joint between ``base_link`` and ``tip_link``, its placement
the product of the fixed transforms since the previous moving joint, its link the rigid body of every
URDF link attached to it without a moving joint of the chain in between:

* fixed joints are merged into their parent link (inertials added exactly: masses, moments about the
  body's centre of mass);
* links behind a moving joint that is *not* on the chain (gripper fingers, a second branch) are merged
  too, their joints locked at zero, as Pinocchio's ``buildReducedModel`` locks joints;
* links above ``base_link`` or attached to it, and links between ``base_link`` and the first moving joint,
  are the fixed base and carry no dynamics;
* the payload's ``com`` is given in the tip link's frame and converted into the last joint's frame.

Every problem is reported with the URDF file and element, e.g.
``arm.urdf: <joint name="elbow">: continuous joint without position limits: give limits.elbow.q``.
"""

from __future__ import annotations

import difflib
import logging
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from manipctl.description.schema import UrdfRobotSpec, format_value, inertia_problem
from manipctl.errors import RobotFileError

__all__ = ["robot_data_from_urdf", "resolve_urdf", "UrdfChain", "EXAMPLE_ROBOT_DATA"]

#: Prefix of a URDF path inside the installed ``example-robot-data`` package (its ``robots`` folder),
#: e.g. ``example-robot-data:ur_description/urdf/ur5_robot.urdf``.
EXAMPLE_ROBOT_DATA = "example-robot-data:"

_MOVING = ("revolute", "continuous")
_KNOWN_TYPES = ("revolute", "continuous", "prismatic", "fixed", "floating", "planar")
_MOTOR_KEYS = ("rotor_inertia", "viscous_friction", "torque_constant", "back_emf_constant", "resistance",
               "inductance", "gear_ratio", "voltage_limit", "peak_torque", "current_limit", "rated_torque")


@dataclass
class UrdfChain:
    """What a URDF contributes to a robot: per moving joint its placement, axis, limits, merged link."""

    names: list[str] = field(default_factory=list)
    types: list[str] = field(default_factory=list)
    rotations: list[np.ndarray] = field(default_factory=list)
    translations: list[np.ndarray] = field(default_factory=list)
    axes: list[np.ndarray] = field(default_factory=list)
    q_limits: list[tuple[float, float] | None] = field(default_factory=list)
    qd_limits: list[tuple[float, float] | None] = field(default_factory=list)
    masses: list[float] = field(default_factory=list)
    coms: list[np.ndarray] = field(default_factory=list)
    inertias: list[np.ndarray] = field(default_factory=list)
    child_links: list[str] = field(default_factory=list)
    reductions: dict[str, float] = field(default_factory=dict)
    tip_in_last: np.ndarray = field(default_factory=lambda: np.eye(4))  # pose of tip_link in the last frame


def _el(kind: str, name: str) -> str:
    return f'<{kind} name="{name}">'


def _pose(T: np.ndarray | None) -> np.ndarray:
    return np.eye(4) if T is None else np.asarray(T, dtype=float)


def _load_urdf(path: Path, shown: str):
    try:
        import yourdfpy
    except ImportError:  # pragma: no cover - a declared dependency
        raise RobotFileError(shown, ["reading URDF files needs the yourdfpy package (pip install yourdfpy)"]) \
            from None
    from lxml import etree

    try:  # strictly first: yourdfpy would fall back to a recovering parser and read a broken file
        etree.parse(str(path), etree.XMLParser(remove_comments=True))
    except etree.XMLSyntaxError as exc:
        raise RobotFileError(shown, [f"not a readable URDF file: not well-formed XML: {exc}"]) from None
    logger = logging.getLogger("yourdfpy.urdf")
    level, logger.disabled = logger.disabled, True  # its notes go to the log, not to the user
    try:
        urdf = yourdfpy.URDF.load(str(path), build_scene_graph=False, load_meshes=False,
                                  build_collision_scene_graph=False, load_collision_meshes=False)
    except Exception as exc:  # missing attributes, numbers that are not numbers
        text = " ".join(str(exc).split()) or type(exc).__name__
        raise RobotFileError(shown, [f"not a readable URDF file: {text}"]) from None
    finally:
        logger.disabled = level
    return urdf.robot


def _transmissions(path: Path, shown: str, problems: list[str]) -> dict[str, float]:
    """Joint name -> mechanical reduction of the simple transmissions (one joint, one reduction)."""
    from lxml import etree

    try:
        root = etree.parse(str(path)).getroot()
    except Exception as exc:  # already read by yourdfpy; kept for safety
        problems.append(f"{shown}: not readable XML: {exc}")
        return {}
    out: dict[str, float] = {}
    for tr in root.findall("transmission"):
        name = tr.get("name", "?")
        joints = [j.get("name") for j in tr.findall("joint")]
        reductions = [el.text for el in tr.iter("mechanicalReduction")]
        if len(joints) != 1 or len(reductions) != 1:
            continue  # differential and other transmissions: no single joint reduction to take
        try:
            value = float(str(reductions[0]).strip())
        except ValueError:
            problems.append(f"{shown}: {_el('transmission', name)}: mechanicalReduction must be a number "
                            f"(got {format_value(reductions[0])})")
            continue
        out[joints[0]] = value
    return out


def _inertial_problem(link, shown: str) -> str | None:
    inertial = link.inertial
    if inertial is None:
        return None
    where = f"{shown}: {_el('link', link.name)} <inertial>"
    if inertial.mass is None or not np.isfinite(inertial.mass) or inertial.mass < 0.0:
        return f"{where}: mass must be a finite number >= 0 (got {format_value(inertial.mass)})"
    if inertial.inertia is None:
        return f"{where}: missing <inertia>"
    I = np.asarray(inertial.inertia, dtype=float)
    if not np.all(np.isfinite(I)):
        return f"{where}: inertia entries must be finite"
    reason = inertia_problem(I)
    if reason is not None:
        return f"{where}: {reason}"
    return None


def read_chain(path: Path, shown: str, base_link: str, tip_link: str) -> UrdfChain:
    """Read the chain ``base_link`` -> ``tip_link`` of a URDF file (see the module notes).

    Raises
    ------
    RobotFileError
        Naming ``shown`` (the URDF file as the robot file writes it) and the element of every problem.
    """
    if not path.is_file():
        raise RobotFileError(shown, [f"URDF file not found ({path})" if not path.exists()
                                     else f"not a file ({path})"])
    robot = _load_urdf(path, shown)
    problems: list[str] = []
    links = {}
    for lk in robot.links:
        if lk.name in links:
            problems.append(f"{shown}: {_el('link', lk.name)}: link name used twice")
        links[lk.name] = lk
    joints = {}
    parent_joint: dict[str, Any] = {}
    children: dict[str, list] = {}
    for j in robot.joints:
        if j.name in joints:
            problems.append(f"{shown}: {_el('joint', j.name)}: joint name used twice")
        joints[j.name] = j
        if j.type not in _KNOWN_TYPES:
            problems.append(f"{shown}: {_el('joint', j.name)}: unknown joint type {format_value(j.type)}")
        for role, ln in (("parent", j.parent), ("child", j.child)):
            if ln not in links:
                problems.append(f"{shown}: {_el('joint', j.name)}: {role} link {format_value(ln)} is not a "
                                "link of the file")
        if j.child in parent_joint:
            problems.append(f"{shown}: {_el('link', j.child)}: a loop: the link is the child of both "
                            f"{_el('joint', parent_joint[j.child].name)} and {_el('joint', j.name)} "
                            "(a URDF is a tree)")
        else:
            parent_joint[j.child] = j
        children.setdefault(j.parent, []).append(j)
    for role, ln in (("base_link", base_link), ("tip_link", tip_link)):
        if ln not in links:
            close = difflib.get_close_matches(ln, list(links), n=1)
            hint = f"; did you mean {close[0]!r}?" if close else ""
            problems.append(f"kinematics.{role}: no link {ln!r} in {shown}{hint}")
    if problems:
        raise RobotFileError(shown, problems)
    # a cycle of parent links (every link a child: no root)
    for start in links:
        seen = {start}
        ln = start
        while ln in parent_joint:
            ln = parent_joint[ln].parent
            if ln in seen:
                raise RobotFileError(shown, [f"{shown}: {_el('link', start)}: a loop of joints through it "
                                             "(a URDF is a tree)"])
            seen.add(ln)
    # the chain: walk up from the tip to the base
    chain: list = []
    ln = tip_link
    while ln != base_link:
        if ln not in parent_joint:
            raise RobotFileError(shown, [f"kinematics.tip_link: link {tip_link!r} is not below base_link "
                                         f"{base_link!r} in {shown}"])
        chain.append(parent_joint[ln])
        ln = parent_joint[ln].parent
    chain.reverse()
    on_chain = {j.name for j in chain}
    moving = [j for j in chain if j.type != "fixed"]
    for j in chain:
        where = f"{shown}: {_el('joint', j.name)}"
        if j.type == "prismatic":
            problems.append(f"{where}: prismatic joints are not supported (revolute and continuous joints "
                            "are; fixed joints are merged into their parent link)")
        elif j.type in ("floating", "planar"):
            problems.append(f"{where}: {j.type} joints are not supported")
        elif j.type != "fixed" and j.mimic is not None:
            problems.append(f"{where}: mimic joints are not supported on the chain")
        if j.type in _MOVING:
            axis = np.asarray(j.axis if j.axis is not None else (1.0, 0.0, 0.0), dtype=float)
            if not np.all(np.isfinite(axis)) or not np.linalg.norm(axis) > 0.0:
                problems.append(f"{where}: <axis> must be a non-zero vector (got {format_value(axis.tolist())})")
    if not moving and not problems:
        problems.append(f"kinematics: no revolute or continuous joint between {base_link!r} and {tip_link!r} "
                        f"in {shown}")
    # inertials of every link that is modelled (checked before merging)
    out = UrdfChain()
    out.reductions = _transmissions(path, shown, problems)
    body_of: dict[str, tuple[int, np.ndarray]] = {}  # link -> (body index, pose in the body frame)
    stack = [(base_link, -1, np.eye(4))]
    index = {j.name: k for k, j in enumerate(moving)}
    placements: dict[int, np.ndarray] = {}
    while stack:
        ln, body, T = stack.pop()
        body_of[ln] = (body, T)
        for j in children.get(ln, []):
            O = _pose(j.origin)
            if j.name in on_chain and j.type in _MOVING:
                k = index[j.name]
                placements[k] = T @ O
                stack.append((j.child, k, np.eye(4)))
            else:  # fixed, or a joint off the chain locked at zero
                stack.append((j.child, body, T @ O))
    if problems:
        raise RobotFileError(shown, problems)
    n = len(moving)
    acc = [[] for _ in range(n)]  # per body: (mass, com, inertia about the com) in the body frame
    for ln, (body, T) in body_of.items():
        if body < 0:
            continue
        lk = links[ln]
        reason = _inertial_problem(lk, shown)
        if reason is not None:
            problems.append(reason)
            continue
        if lk.inertial is None:
            continue
        Ti = T @ _pose(lk.inertial.origin)
        R = Ti[:3, :3]
        acc[body].append((float(lk.inertial.mass), Ti[:3, 3].copy(),
                          R @ np.asarray(lk.inertial.inertia, float) @ R.T))
    if problems:
        raise RobotFileError(shown, problems)
    for k, j in enumerate(moving):
        P = placements[k]
        axis = np.asarray(j.axis if j.axis is not None else (1.0, 0.0, 0.0), dtype=float)
        out.names.append(j.name)
        out.types.append(j.type)
        out.rotations.append(P[:3, :3].copy())
        out.translations.append(P[:3, 3].copy())
        out.axes.append(axis / np.linalg.norm(axis))
        lim = j.limit
        q = None
        if j.type == "revolute" and lim is not None and lim.lower is not None and lim.upper is not None:
            q = (float(lim.lower), float(lim.upper))
        qd = None
        if lim is not None and lim.velocity is not None and lim.velocity > 0.0:
            qd = (-float(lim.velocity), float(lim.velocity))
        out.q_limits.append(q)
        out.qd_limits.append(qd)
        m, c, I = _merge(acc[k])
        out.masses.append(m)
        out.coms.append(c)
        out.inertias.append(I)
        out.child_links.append(j.child)
    out.tip_in_last = body_of[tip_link][1]
    return out


def _merge(parts: list[tuple[float, np.ndarray, np.ndarray]]) -> tuple[float, np.ndarray, np.ndarray]:
    """One rigid body from several (mass, com, inertia about the com), same frame."""
    if not parts:
        return 0.0, np.zeros(3), np.zeros((3, 3))
    if len(parts) == 1:
        m, c, I = parts[0]
        return m, (c if m > 0.0 else np.zeros(3)), 0.5 * (I + I.T)
    m = sum(p[0] for p in parts)
    c = sum(p[0] * p[1] for p in parts) / m if m > 0.0 else np.zeros(3)
    I = np.zeros((3, 3))
    for mk, ck, Ik in parts:
        d = ck - c
        I += Ik + mk * (np.dot(d, d) * np.eye(3) - np.outer(d, d))
    return m, c, 0.5 * (I + I.T)


def resolve_urdf(urdf: str, base_dir: Path, source: str) -> Path:
    """The file a robot file's ``kinematics.urdf`` names: a path relative to ``base_dir``, or
    ``example-robot-data:PATH`` inside that package's ``robots`` folder.

    Raises
    ------
    RobotFileError
        If the package is not installed.
    """
    if urdf.startswith(EXAMPLE_ROBOT_DATA):
        from importlib import metadata

        try:
            dist = metadata.distribution("example-robot-data")
        except metadata.PackageNotFoundError:
            raise RobotFileError(source, [
                f"kinematics.urdf: {urdf!r} needs the example-robot-data package, which is not installed "
                "(pip install 'manipctl[robots]')"]) from None
        root = Path(str(dist.locate_file("cmeel.prefix/share/example-robot-data/robots")))
        return root / urdf[len(EXAMPLE_ROBOT_DATA):]
    path = Path(urdf)
    return path if path.is_absolute() else base_dir / path


def robot_data_from_urdf(spec: UrdfRobotSpec, source: str, base_dir: Path) -> tuple[dict, dict[str, str]]:
    """The placement-form robot data of a robot file in URDF form.

    Parameters
    ----------
    spec : UrdfRobotSpec
        The validated robot file.
    source : str
        The robot file's name (for messages).
    base_dir : Path
        Directory the URDF path is relative to (the robot file's folder).

    Returns
    -------
    data : dict
        The robot in the placement form of the file schema (validated by the caller).
    paths : dict
        Field-path prefixes of ``data`` -> what the robot file calls them (``joints[2].motor`` ->
        ``drives.elbow``), to report a problem of ``data`` in the user's terms.

    Raises
    ------
    RobotFileError
        For a missing or broken URDF, a chain that cannot be modelled, or drives and limits that do not
        match the chain's joints (every problem listed).
    """
    kin = spec.kinematics
    shown = kin.urdf
    path = resolve_urdf(kin.urdf, base_dir, source)
    try:
        chain = read_chain(path, shown, kin.base_link, kin.tip_link)
    except RobotFileError as exc:
        raise RobotFileError(source, [p if p.startswith((shown, "kinematics")) else f"{shown}: {p}"
                                      for p in exc.problems]) from None
    problems: list[str] = []
    names = chain.names
    listed = ", ".join(names)
    for field_name, mapping in (("drives", spec.drives), ("limits", spec.limits)):
        for key in mapping:
            if key not in names:
                close = difflib.get_close_matches(key, names, n=1)
                hint = f"; did you mean {close[0]!r}?" if close else ""
                problems.append(f"{field_name}.{key}: not a moving joint of the chain from {kin.base_link!r} to "
                                f"{kin.tip_link!r} in {shown} ({listed}){hint}")
    joints = []
    paths: dict[str, str] = {}
    for k, name in enumerate(names):
        where = f"{shown}: {_el('joint', name)}"
        drive = spec.drives.get(name)
        if drive is None:
            problems.append(f"drives: missing the drive of joint {name!r} (every moving joint of the chain "
                            f"needs one: {listed})")
            continue
        motor = {key: getattr(drive, key) for key in _MOTOR_KEYS}
        if motor["gear_ratio"] is None:
            reduction = chain.reductions.get(name)
            if reduction is None:
                problems.append(f"drives.{name}.gear_ratio: missing (give it here, or a <transmission> with a "
                                f"mechanicalReduction for the joint in {shown})")
                continue
            if not reduction > 0.0:
                problems.append(f"{shown}: <transmission> of joint {name!r}: mechanicalReduction must be > 0 "
                                f"to serve as the gear ratio (got {reduction:g}); give drives.{name}.gear_ratio")
                continue
            motor["gear_ratio"] = reduction
        override = spec.limits.get(name)
        q = override.q if override is not None and override.q is not None else chain.q_limits[k]
        qd = override.qd if override is not None and override.qd is not None else chain.qd_limits[k]
        if q is None:
            problems.append(f"{where}: continuous joint without position limits: give limits.{name}.q in the "
                            "robot file" if chain.types[k] == "continuous"
                            else f"{where}: no position limits (<limit lower upper>): give limits.{name}.q")
        if qd is None:
            problems.append(f"{where}: no velocity limit (<limit velocity> > 0): give limits.{name}.qd")
        if q is None or qd is None:
            continue
        I = chain.inertias[k]
        paths[f"joints[{k}].motor"] = f"drives.{name}"
        paths[f"joints[{k}].limits"] = f"limits.{name}"
        paths[f"joints[{k}].link"] = f"{shown}: {_el('link', chain.child_links[k])} and the links fixed to it"
        paths[f"joints[{k}].origin"] = where
        paths[f"joints[{k}].axis"] = f"{where} <axis>"
        joints.append({
            "name": name,
            "type": "revolute",
            "origin": {"xyz": [float(x) for x in chain.translations[k]],
                       "rotation": [[float(x) for x in row] for row in chain.rotations[k]]},
            "axis": [float(x) for x in chain.axes[k]],
            "limits": {"q": [float(x) for x in q], "qd": [float(x) for x in qd]},
            "link": {"mass": float(chain.masses[k]), "com": [float(x) for x in chain.coms[k]],
                     "inertia": {"xx": float(I[0, 0]), "yy": float(I[1, 1]), "zz": float(I[2, 2]),
                                 "xy": float(I[0, 1]), "yz": float(I[1, 2]), "xz": float(I[0, 2])}},
            "motor": motor,
        })
    if problems:
        raise RobotFileError(source, problems)
    T = chain.tip_in_last
    com = T[:3, :3] @ np.asarray(spec.payload.com, float) + T[:3, 3]
    data = {
        "name": spec.name,
        "description": spec.description,
        "source": spec.source,
        "gravity": list(spec.gravity),
        "joints": joints,
        "payload": {"mass_range": list(spec.payload.mass_range), "com": [float(x) for x in com],
                    **({} if spec.payload.rated_mass is None else {"rated_mass": float(spec.payload.rated_mass)})},
    }
    return data, paths

