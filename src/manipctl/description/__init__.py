"""Robot description: strict YAML schema, loader and catalog.

>>> from manipctl.description import load_robot
>>> robot = load_robot("puma3")          # or a path to a YAML file
>>> robot.n
3

See :mod:`manipctl.description.schema` for the file format and the validation rules.
"""

from __future__ import annotations

from manipctl.description.loader import (
    CatalogEntry,
    list_robots,
    load_robot,
    robot_from_dict,
    robot_to_dict,
)
from manipctl.description.robot import DH, Joint, JointFrame, Link, Motor, Payload, Robot
from manipctl.description.schema import INERTIA_REL_TOL

__all__ = [
    "load_robot",
    "list_robots",
    "robot_from_dict",
    "robot_to_dict",
    "CatalogEntry",
    "Robot",
    "Joint",
    "JointFrame",
    "Link",
    "Motor",
    "DH",
    "Payload",
    "INERTIA_REL_TOL",
]
