"""Robot description: strict YAML schema, loader and catalog.

>>> from manipctl.description import load_robot
>>> robot = load_robot("puma3")          # or a path to a YAML file
>>> robot.n
3

See :mod:`manipctl.description.schema` for the file format and the validation rules. The names below load on
first use (:mod:`manipctl._lazy`): the :class:`Robot` dataclasses (:mod:`.robot`) import without the loader's
pydantic schema, so a process that only unpickles robots (a campaign's Dask worker) never loads pydantic.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from manipctl._lazy import lazy_attributes

#: public name -> module, imported on first access
_LAZY = {
    "CatalogEntry": "manipctl.description.loader",
    "list_robots": "manipctl.description.loader",
    "load_robot": "manipctl.description.loader",
    "robot_from_dict": "manipctl.description.loader",
    "robot_to_dict": "manipctl.description.loader",
    "DH": "manipctl.description.robot",
    "Joint": "manipctl.description.robot",
    "JointFrame": "manipctl.description.robot",
    "Link": "manipctl.description.robot",
    "Motor": "manipctl.description.robot",
    "Payload": "manipctl.description.robot",
    "Robot": "manipctl.description.robot",
    "INERTIA_REL_TOL": "manipctl.description.schema",
}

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

if TYPE_CHECKING:  # for type checkers and IDEs; at run time the names come from __getattr__
    from manipctl.description.loader import CatalogEntry, list_robots, load_robot, robot_from_dict, robot_to_dict
    from manipctl.description.robot import DH, Joint, JointFrame, Link, Motor, Payload, Robot
    from manipctl.description.schema import INERTIA_REL_TOL

__getattr__, __dir__ = lazy_attributes(__name__, globals(), _LAZY)
