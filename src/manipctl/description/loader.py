"""Load robot descriptions from the catalog, from YAML files and from dicts.

Every entry point validates with the strict schema of :mod:`manipctl.description.schema` and
raises one :class:`manipctl.errors.RobotFileError` that lists *all* problems, one line each:
``<source>: <field path>: <rule> (got <value>)``, for example
``puma3.yaml: joints[1].motor.resistance: must be > 0 (got -1.6)``.

YAML is read with a safe loader that differs from PyYAML's ``safe_load`` in two ways, both to
make the strict schema usable:

* floats in exponent form without a dot or without an exponent sign (``2e-4``, ``1.0e5``) are
  numbers, as in YAML 1.2 (PyYAML's YAML 1.1 rules would read them as strings, which the schema
  then rejects); a *quoted* ``'2e-4'`` is still a string and still rejected;
* a key repeated in one mapping is reported as a problem instead of silently keeping the last
  value.
"""

from __future__ import annotations

import importlib.resources
import os
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from manipctl.description.robot import DH, Joint, JointFrame, Link, Motor, Payload, Robot
from manipctl.description.schema import UrdfRobotSpec, validate_robot_data
from manipctl.errors import RobotFileError
from manipctl.serialization import plain
from manipctl.yamlio import InputFileError, YamlSyntaxError, parse_strict_yaml, read_input_text

__all__ = ["CatalogEntry", "load_robot", "list_robots", "robot_from_dict", "robot_to_dict"]

_CATALOG_PACKAGE = "manipctl.description"
_CATALOG_DIR = "catalog"
_SUFFIXES = (".yaml", ".yml")


# -- YAML --------------------------------------------------------------------------------------
def _parse_yaml(text: str, source: str) -> tuple[Any, list[str]]:
    try:
        return parse_strict_yaml(text)
    except YamlSyntaxError as exc:
        raise RobotFileError(source, [str(exc)]) from None


def _robot_from_spec(spec, origin: str) -> Robot:
    joints = []
    for js in spec.joints:
        m = js.motor
        frames = hasattr(js, "origin")
        joints.append(Joint(
            name=js.name,
            dh=None if frames else DH(a=js.dh.a, alpha=js.dh.alpha, d=js.dh.d, offset=js.dh.offset),
            frame=JointFrame(js.origin.matrix(), js.origin.xyz, js.axis) if frames else None,
            q_limits=(js.limits.q[0], js.limits.q[1]),
            qd_limits=(js.limits.qd[0], js.limits.qd[1]),
            link=Link(mass=js.link.mass, com=js.link.com, inertia=js.link.inertia.matrix()),
            motor=Motor(rotor_inertia=m.rotor_inertia, viscous_friction=m.viscous_friction,
                        torque_constant=m.torque_constant, back_emf_constant=m.back_emf_constant,
                        resistance=m.resistance, inductance=m.inductance,
                        gear_ratio=m.gear_ratio, voltage_limit=m.voltage_limit, peak_torque=m.peak_torque,
                        current_limit=m.current_limit, rated_torque=m.rated_torque),
            type=js.type,
        ))
    return Robot(
        name=spec.name,
        description=spec.description,
        source=spec.source,
        gravity=spec.gravity,
        joints=tuple(joints),
        payload=Payload(mass_range=(spec.payload.mass_range[0], spec.payload.mass_range[1]),
                        com=spec.payload.com, rated_mass=spec.payload.rated_mass),
        origin=origin,
    )


def _build(data: Any, source: str, origin: str, extra_problems: list[str] = (),
           base_dir: Path | None = None) -> Robot:
    spec, problems = validate_robot_data(data)
    problems = list(extra_problems) + problems
    if problems:
        raise RobotFileError(source, problems)
    assert spec is not None
    if isinstance(spec, UrdfRobotSpec):
        from manipctl.description.urdf import robot_data_from_urdf

        frames, paths = robot_data_from_urdf(spec, source, base_dir if base_dir is not None else Path.cwd())
        spec, problems = validate_robot_data(frames)
        if problems:
            raise RobotFileError(source, [_user_path(p, paths) for p in problems])
    return _robot_from_spec(spec, origin)


def _user_path(problem: str, paths: dict[str, str]) -> str:
    """A problem of the placement form derived from a URDF, in the robot file's terms."""
    for prefix in sorted(paths, key=len, reverse=True):
        if problem.startswith(prefix):
            rest = problem[len(prefix):]
            target = paths[prefix]
            if rest.startswith(".") and " " in target:  # a URDF element, not a field path
                rest = ", " + rest[1:]
            return target + rest
    return problem


def robot_from_dict(data: Mapping[str, Any], source: str = "<dict>", base_dir: str | os.PathLike | None = None) -> Robot:
    """Build a :class:`Robot` from a dict with the file schema (same validation as a file).

    Parameters
    ----------
    data : mapping
        Parsed description. Tuples and numpy arrays / scalars are accepted where the file has
        lists and numbers.
    source : str
        Name used in error messages and stored as ``Robot.origin``.
    base_dir : path-like, optional
        Folder a URDF path of ``kinematics.urdf`` is relative to (default: the working directory).

    Raises
    ------
    RobotFileError
        Listing every problem of ``data``.
    """
    return _build(plain(data, nonfinite="keep", str_keys=False), source, source,
                  base_dir=None if base_dir is None else Path(base_dir))


def robot_to_dict(robot: Robot) -> dict[str, Any]:
    """Plain-Python dict of a :class:`Robot` in the file schema (JSON/YAML serialisable).

    ``robot_from_dict(robot_to_dict(r)) == r`` for every valid robot ``r`` (``origin`` aside).
    ``voltage_limit`` is always present (``None`` when absent); ``peak_torque``, ``current_limit``,
    ``rated_torque`` and the payload's ``rated_mass`` only when set (so the content hash of a robot without
    them is what it was before they existed).
    """
    joints = []
    for j in robot.joints:
        inertia = np.asarray(j.link.inertia, dtype=float)
        m = j.motor
        if j.frame is not None:
            geometry = {"origin": {"xyz": [float(x) for x in j.frame.translation],
                                   "rotation": [[float(x) for x in row] for row in j.frame.rotation]},
                        "axis": [float(x) for x in j.frame.axis]}
        else:
            geometry = {"dh": {"a": float(j.dh.a), "alpha": float(j.dh.alpha), "d": float(j.dh.d),
                               "offset": float(j.dh.offset)}}
        joints.append({
            "name": j.name,
            "type": j.type,
            **geometry,
            "limits": {"q": [float(x) for x in j.q_limits],
                       "qd": [float(x) for x in j.qd_limits]},
            "link": {
                "mass": float(j.link.mass),
                "com": [float(x) for x in j.link.com],
                "inertia": {"xx": float(inertia[0, 0]), "yy": float(inertia[1, 1]),
                            "zz": float(inertia[2, 2]), "xy": float(inertia[0, 1]),
                            "yz": float(inertia[1, 2]), "xz": float(inertia[0, 2])},
            },
            "motor": {
                "rotor_inertia": float(m.rotor_inertia),
                "viscous_friction": float(m.viscous_friction),
                "torque_constant": float(m.torque_constant),
                "back_emf_constant": float(m.back_emf_constant),
                "resistance": float(m.resistance),
                "inductance": float(m.inductance),
                "gear_ratio": float(m.gear_ratio),
                "voltage_limit": None if m.voltage_limit is None else float(m.voltage_limit),
                **({} if m.peak_torque is None else {"peak_torque": float(m.peak_torque)}),
                **({} if m.current_limit is None else {"current_limit": float(m.current_limit)}),
                **({} if m.rated_torque is None else {"rated_torque": float(m.rated_torque)}),
            },
        })
    return {
        "name": robot.name,
        "description": robot.description,
        "source": robot.source,
        "gravity": [float(x) for x in robot.gravity],
        "joints": joints,
        "payload": {"mass_range": [float(x) for x in robot.payload.mass_range],
                    "com": [float(x) for x in robot.payload.com],
                    **({} if robot.payload.rated_mass is None else {"rated_mass": float(robot.payload.rated_mass)})},
    }


# -- files and catalog -------------------------------------------------------------------------
def _load_text(text: str, source: str, origin: str, base_dir: Path | None = None) -> Robot:
    data, duplicates = _parse_yaml(text, source)
    if data is None:
        raise RobotFileError(source, duplicates + ["file is empty (expected a mapping of "
                                                   "robot fields)"])
    return _build(data, source, origin, duplicates, base_dir)


def _load_path(path: Path, source: str) -> Robot:
    try:
        text = read_input_text(path)
    except InputFileError as exc:
        reason = "is a directory, not a robot file" if exc.reason.startswith("is a directory") else exc.reason
        raise RobotFileError(source, [reason]) from None
    return _load_text(text, source, os.path.abspath(path), Path(os.path.abspath(path)).parent)


def _catalog_files() -> dict[str, Any]:
    folder = importlib.resources.files(_CATALOG_PACKAGE).joinpath(_CATALOG_DIR)
    return {f.name[: -len(".yaml")]: f for f in folder.iterdir() if f.name.endswith(".yaml")}


def _looks_like_path(text: str) -> bool:
    seps = [s for s in (os.sep, os.altsep, "/") if s]
    return any(s in text for s in seps) or text.lower().endswith(_SUFFIXES)


def load_robot(robot: str | os.PathLike | Robot) -> Robot:
    """Load and validate a robot description.

    Parameters
    ----------
    robot : str, path-like or Robot
        A catalog name (``"puma3"``, ``"puma3-hd"``, ``"puma560"``, ``"planar2"``, ``"ur5"``, ``"panda"``;
        see :func:`list_robots`), or a path to a YAML file (any path-like, or a string that contains
        a path separator or ends in ``.yaml`` / ``.yml``). A :class:`Robot` is returned as is.

    Returns
    -------
    Robot
        With ``origin`` set to ``"catalog:NAME"`` or to the file's absolute path.

    Raises
    ------
    RobotFileError
        If the file is missing, not YAML, or breaks the schema (all problems listed at once),
        or if a name is not in the catalog (the message lists the catalog names).
    """
    if isinstance(robot, Robot):
        return robot
    if isinstance(robot, os.PathLike):
        return _load_path(Path(robot), os.fspath(robot))
    if not isinstance(robot, str):
        raise TypeError(f"load_robot expects a catalog name, a path or a Robot, "
                        f"not {type(robot).__name__}")
    if _looks_like_path(robot):
        return _load_path(Path(robot), robot)
    files = _catalog_files()
    if robot not in files:
        raise RobotFileError(robot, [
            f"unknown robot {robot!r}: not in the catalog ({', '.join(sorted(files))}); "
            "to load a file give a path ending in .yaml"])
    name = f"catalog:{robot}"
    return _load_text(files[robot].read_text(encoding="utf-8"), name, name, Path(str(files[robot])).parent)


@dataclass(frozen=True)
class CatalogEntry:
    """One robot of the built-in catalog.

    Attributes
    ----------
    name : str
        Catalog name, accepted by :func:`load_robot`.
    n_joints : int
        Number of joints N.
    description : str
        The file's ``description``.
    path : str
        Location of the YAML file.
    """

    name: str
    n_joints: int
    description: str
    path: str


def list_robots() -> list[CatalogEntry]:
    """The catalog's robots, sorted by name (each file is loaded and validated; a URDF robot whose package
    is not installed is listed with ``n_joints`` 0 and a description saying what to install)."""
    entries = []
    for name, file in sorted(_catalog_files().items()):
        try:
            robot = load_robot(name)
        except RobotFileError as exc:  # a URDF robot whose optional package is not installed
            if not any("needs the example-robot-data package" in p for p in exc.problems):
                raise
            entries.append(CatalogEntry(name=name, n_joints=0, path=str(file),
                                        description="not available: needs the example-robot-data package "
                                                    "(pip install 'manipctl[robots]')"))
            continue
        entries.append(CatalogEntry(name=name, n_joints=robot.n,
                                    description=robot.description, path=str(file)))
    return entries
