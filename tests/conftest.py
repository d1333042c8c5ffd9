"""Shared fixtures: catalog models and their decompositions (built once per test session)."""

from __future__ import annotations

import numpy as np
import pytest

from manipctl.decomposition import decompose, region_from_trajectory
from manipctl.description import load_robot
from manipctl.dynamics.integrated import build_model
from manipctl.trajectory import thesis_move

#: Samples of the test decompositions: fewer than the 20 000 default, but polished (local optimisation of
#: every extreme), so the containment tests stay meaningful.
TEST_SAMPLES = 3000


def _decomp(name: str):
    robot = load_robot(name)
    model = build_model(robot)
    traj = thesis_move()
    region = region_from_trajectory(robot, traj)
    dec = decompose(model, region, samples=TEST_SAMPLES, seed=1, polish=True, trajectory=traj)
    return model, dec, traj


@pytest.fixture(scope="session")
def puma3_decomposition():
    """(model, decomposition, trajectory) of puma3 over the thesis move x [0, 20] kg."""
    return _decomp("puma3")


@pytest.fixture(scope="session")
def puma3hd_decomposition():
    """(model, decomposition, trajectory) of puma3-hd over the thesis move x [0, 2.5] kg."""
    return _decomp("puma3-hd")


@pytest.fixture
def rng():
    return np.random.default_rng(20261212)
