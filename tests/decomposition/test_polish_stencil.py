"""The polish's reduced finite-difference stencil (decomposition/bounds.py: a coefficient's gradient is formed
only along the coordinates it depends on) gives the same bits as the full stencil, and the dependency classes
it relies on are true of the compiled coefficients."""

from __future__ import annotations

import numpy as np
import pytest

from manipctl.decomposition import bounds as B
from manipctl.decomposition.region import region_from_trajectory
from manipctl.description import load_robot
from manipctl.trajectory import robot_default_trajectory
from manipctl.dynamics.integrated import build_model
from manipctl.dynamics.modelb import coefficients_batch


def _setup(name):
    robot = load_robot(name)
    model = build_model(robot)
    return model, region_from_trajectory(robot, robot_default_trajectory(robot))


def _with_h(model, Z):
    """Every column of :func:`bounds._flat` plus the ratio residual H at made-up nominal values."""
    n = model.n
    rng = np.random.default_rng(3)
    rbar, bbar, abar = rng.uniform(0.5, 2.0, (n, 3)), rng.uniform(0.5, 2.0, n), rng.uniform(-2.0, 2.0, (n, 3))
    return B._flat(model, Z, rbar, bbar, abar), (rbar, bbar, abar)


@pytest.mark.parametrize("name", ["puma3", "panda"])
def test_dependency_classes_of_the_compiled_coefficients(name):
    model, region = _setup(name)
    n = model.n
    Z = region.sample(np.random.default_rng(0), 40)
    V, nominal = _with_h(model, Z)
    kinds = B._column_kinds(n)
    assert len(kinds) == V.shape[1]
    moved = {}
    for c, sl in (("q", slice(0, n)), ("qd", slice(n, 2 * n)), ("qdd", slice(2 * n, 3 * n))):
        Zp = Z.copy()
        Zp[:, sl] += np.random.default_rng(1).uniform(-0.3, 0.3, (len(Z), n))
        Vp, _ = _with_h(model, Zp)
        moved[c] = np.any(Vp != V, axis=0)  # the column changed somewhere
    for e, (part, index, cls) in enumerate(kinds):
        dq, dqd, dqdd = B._DEPENDS[cls]
        # exactly unchanged (same bits) along a coordinate the class leaves out ...
        if not dqd:
            assert not moved["qd"][e], (part, index)
        if not dqdd:
            assert not moved["qdd"][e], (part, index)
    # ... and the classes are not wider than needed: Psi_1 moves with qdd, Psi_2 with qd, B with q
    psi1 = [e for e, (p, i, c) in enumerate(kinds) if p == "A3" and i[-1] == 1]
    psi2 = [e for e, (p, i, c) in enumerate(kinds) if p == "A3" and i[-1] == 2]
    bth = [e for e, (p, i, c) in enumerate(kinds) if p == "B"]
    assert moved["qdd"][psi1].all() and moved["qd"][psi2].all() and moved["q"][bth].all()
    # _column is the same bits as _flat's column
    A3, Bt, g = coefficients_batch(model, Z)
    for e, (part, index, _) in enumerate(kinds):
        np.testing.assert_array_equal(B._column(part, index, A3, Bt, g, *nominal), V[:, e])


@pytest.mark.parametrize("name", ["puma3", "ur5"])
def test_reduced_stencil_gives_the_same_extremes_as_the_full_one(name):
    model, region = _setup(name)
    n = model.n
    Z = region.sample(np.random.default_rng(0), 300)
    V, (rbar, bbar, abar) = _with_h(model, Z)
    kinds = B._column_kinds(n)
    # a few columns of every class: Psi_1, Psi_2, B_theta, gamma and their ratios, H
    pick = {}
    for e, (part, index, cls) in enumerate(kinds):
        pick.setdefault((part, cls), []).append(e)
    idx = np.array(sorted(e for es in pick.values() for e in es[:2]))
    lo_r, hi_r = B._polish(model, region, V, Z, rbar, bbar, abar, idx=idx, maxiter=15)
    lo_f, hi_f = B._polish(model, region, V, Z, rbar, bbar, abar, idx=idx, maxiter=15, reduced=False)
    np.testing.assert_array_equal(lo_r, lo_f)
    np.testing.assert_array_equal(hi_r, hi_f)
    # and the polish did refine them (the comparison is not between two copies of the samples' extremes)
    assert np.any(lo_r[idx] < V[:, idx].min(axis=0)) and np.any(hi_r[idx] > V[:, idx].max(axis=0))
