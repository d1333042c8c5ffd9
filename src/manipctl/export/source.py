"""What to export: a saved design (``design.json``, or a run or certificate folder holding one) and its grid.

A run folder also records the scenario it ran (control and coordinator periods, duration, supply limit,
delay): the export uses it, so the exported law is exactly the one that ran. For a bare design file the
grid is the design's own periods over its trajectory, and the supply limit that of the robot file.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from manipctl.errors import ConfigError

__all__ = ["ExportSource", "export_source"]


@dataclass(frozen=True)
class ExportSource:
    model: object  # IntegratedModel
    design: object  # ControllerDesign
    scenario: object  # Scenario
    origin: str  # "run" or "design"
    path: Path


def _robot_for(saved, robot_arg: str | None):
    from manipctl.description import load_robot

    name = robot_arg or saved.robot_name or saved.design.robot_name
    robot = load_robot(name)
    where = str(saved.path)
    if robot_arg is None and saved.robot_hash is not None and saved.robot_hash != robot.content_hash():
        raise ConfigError(f"{where}: was saved for a robot {name!r} with other parameters (content "
                          f"{saved.robot_hash[:12]}) than the catalog's (content {robot.content_hash()[:12]}); "
                          "give its robot file with --robot")
    if robot_arg is not None:
        if saved.robot_hash is not None and saved.robot_hash != robot.content_hash():
            raise ConfigError(f"--robot: {robot_arg} (content {robot.content_hash()[:12]}) is not the robot {where} "
                              f"was saved for (content {saved.robot_hash[:12]})")
        if robot.name != saved.design.robot_name:
            raise ConfigError(f"--robot: {robot_arg} is robot {robot.name!r}; {where} is a design for "
                              f"{saved.design.robot_name!r}")
    return robot


def export_source(path: str | os.PathLike, robot: str | None = None, duration: float | None = None) -> ExportSource:
    """The model, design and scenario of ``path`` (a run folder, a folder holding ``design.json``, or the file).

    Raises
    ------
    ConfigError
        One line naming the file: not a design, robot mismatch, bad duration.
    """
    from manipctl.dynamics.integrated import build_model
    from manipctl.results.folders import read_manifest
    from manipctl.results.store import read_design_file
    from manipctl.simulation import Scenario

    p = Path(path)
    if not p.exists():
        raise ConfigError(f"{p}: no such run folder or design file")
    saved = read_design_file(p)
    rob = _robot_for(saved, robot)
    model = build_model(rob)
    d = saved.design
    manifest = read_manifest(saved.path.parent) if saved.path.parent.is_dir() else None
    if isinstance(manifest, dict) and manifest.get("kind") == "run" and isinstance(manifest.get("scenario"), dict):
        scenario = Scenario.from_dict(manifest["scenario"])
        origin = "run"
    else:
        traj = d.trajectory
        T = d.options.control_period_s
        span = float(traj.duration) if traj is not None else 3.0
        n_periods = max(1, math.ceil(span / T - 1e-9))
        vlim = model.motors.voltage_limit
        scenario = Scenario(duration=n_periods * T, control_period=T,
                            coordinator_period=d.options.coordinator_period_s,
                            voltage_limit=tuple(float(v) for v in vlim) if np.all(np.isfinite(vlim)) else None)
        origin = "design"
    if duration is not None:
        if not (duration > 0 and math.isfinite(duration)):
            raise ConfigError(f"--duration: must be a positive number of seconds (got {duration!r})")
        scenario = scenario.with_(duration=duration)
    return ExportSource(model=model, design=d, scenario=scenario, origin=origin, path=saved.path)
