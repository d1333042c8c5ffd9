"""Fixtures of the link-dynamics tests (tolerances and helpers live in ``factories.py``).

The suite runs with ``--import-mode=importlib``, which puts no test directory on ``sys.path``;
``factories.py`` is therefore loaded here under the unique module name ``dynamics_factories``.
"""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import numpy as np
import pytest

from manipctl.dynamics.params import rigid_body_params


def _load_factories():
    name = "dynamics_factories"
    if name not in sys.modules:
        path = Path(__file__).with_name("factories.py")
        spec = importlib.util.spec_from_file_location(name, path)
        module = importlib.util.module_from_spec(spec)
        sys.modules[name] = module
        spec.loader.exec_module(module)
    return sys.modules[name]


F = _load_factories()


@pytest.fixture(params=F.RANDOM_ARM_SEEDS, ids=lambda s: f"arm{s}")
def random_arm(request):
    """(robot, params, pinocchio reference, rng) of one seeded random arm with its payload."""
    robot, payload, rng = F.arm_from_seed(request.param)
    return robot, rigid_body_params(robot, payload), F.PinocchioReference(robot, payload), rng


@pytest.fixture(params=[(name, m) for name in F.CATALOG for m in F.PAYLOADS],
                ids=lambda p: f"{p[0]}-{p[1]:g}kg")
def catalog_arm(request):
    """(robot, params, pinocchio reference, rng) of a catalog robot at 0, 10, 20 kg payload."""
    name, m = request.param
    robot = F.catalog_robot(name)
    rng = np.random.default_rng(7 + int(m) + 100 * F.CATALOG.index(name))
    return robot, rigid_body_params(robot, m), F.PinocchioReference(robot, m), rng
