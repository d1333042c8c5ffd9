"""Fixtures of the simulation tests. Helpers live in ``support.py``, loaded here under the unique module
name ``simulation_support`` (the suite runs with ``--import-mode=importlib``: no test directory is on
``sys.path``)."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import numpy as np
import pytest

from manipctl.description import load_robot
from manipctl.dynamics.integrated import build_model
from manipctl.trajectory import cycloidal


def load_support():
    name = "simulation_support"
    if name not in sys.modules:
        path = Path(__file__).with_name("support.py")
        spec = importlib.util.spec_from_file_location(name, path)
        module = importlib.util.module_from_spec(spec)
        sys.modules[name] = module
        spec.loader.exec_module(module)
    return sys.modules[name]


S = load_support()


@pytest.fixture(scope="session")
def puma3():
    return build_model(load_robot("puma3"))


@pytest.fixture(scope="session")
def puma_design(puma3):
    """The linear baseline with nominal (a, b) = element midpoints of the decomposition bounds (methods §9.1)."""
    return S.baseline_design(puma3)


@pytest.fixture(scope="session")
def one_joint():
    return build_model(S.one_joint_robot())


@pytest.fixture(scope="session")
def one_joint_traj():
    return cycloidal([0.0], [0.5], 0.4)


@pytest.fixture(scope="session")
def one_joint_design(one_joint):
    # the 1-joint arm's model B is exact and constant: qddd = Psi1 qd + Psi2 qdd + B_theta u
    mb = one_joint.matrices_b(np.zeros(3), 1.0)
    K = S.companion_gain([0.0, mb.Psi1[0, 0], mb.Psi2[0, 0]], mb.B_theta[0, 0])[None, :]
    return S.LinearDesign(K_blocks=K, control_period_s=1e-3)
