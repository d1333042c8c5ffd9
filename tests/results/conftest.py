"""Fixtures of the results tests: one short simulated run (helpers shared with tests/simulation)."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import pytest

from manipctl.description import load_robot
from manipctl.dynamics.integrated import build_model


def _support():
    name = "simulation_support"
    if name not in sys.modules:
        path = Path(__file__).parents[1] / "simulation" / "support.py"
        spec = importlib.util.spec_from_file_location(name, path)
        module = importlib.util.module_from_spec(spec)
        sys.modules[name] = module
        spec.loader.exec_module(module)
    return sys.modules[name]


S = _support()


@pytest.fixture(scope="session")
def puma3_model():
    return build_model(load_robot("puma3"))


@pytest.fixture(scope="session")
def quick_design(puma3_model):
    from manipctl.trajectory import thesis_move

    return S.linear_design_for(puma3_model, thesis_move(), n_points=300)
