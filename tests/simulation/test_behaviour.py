"""Behaviour that must hold (manipctl behaviour targets), measured on puma3: cycloidal thesis move, 1 ms ZOH control,
RK4 at 0.1 ms, 3 s, designs made once for 0-20 kg and never told the true payload.

"tuned" are the options of methods §13.3: ratio bounds, error scaling omega_c = 100, sampling-aware boundary
layer, with a +-40 V supply. Thresholds are the issue's; nothing here is tuned to pass.
"""

from __future__ import annotations

import numpy as np
import pytest

from manipctl.decomposition import decompose, region_from_trajectory
from manipctl.design import THESIS_EPS, design
from manipctl.simulation import Scenario, simulate_batch
from manipctl.trajectory import thesis_move

LOADS = np.array([0.0, 10.0, 20.0])
TUNED = dict(bounds="ratio", error_scaling=100.0, boundary_layer="sampled")
BASE = Scenario(duration=3.0, step=1e-4, control_period=1e-3, voltage_limit=40.0)


@pytest.fixture(scope="module")
def setup(puma3):
    traj = thesis_move()
    region = region_from_trajectory(puma3.robot, traj)
    dec = decompose(puma3, region, samples=20000, seed=0, trajectory=traj)
    return puma3, dec, traj


def _max_err(model, d, traj, loads=LOADS, **sc):
    rows = simulate_batch(model, d, loads, traj, base_scenario=BASE.with_(**sc) if sc else BASE)
    assert all(r["status"] == "ok" for r in rows), [r["message"] for r in rows]
    return np.array([r["max_e_q"] for r in rows]), rows


@pytest.fixture(scope="module")
def linear(setup):
    model, dec, traj = setup
    return {ff: _max_err(model, design(dec, "linear", traj, feedforward=ff), traj) for ff in (False, True)}


@pytest.mark.parametrize("controller", ["local", "global"])
@pytest.mark.parametrize("ff", [False, True])
def test_tuned_robust_laws_beat_linear_tenfold(setup, linear, controller, ff):
    model, dec, traj = setup
    err, rows = _max_err(model, design(dec, controller, traj, feedforward=ff, **TUNED), traj)
    lin = linear[ff][0]
    assert np.all(err <= 0.1 * lin), err / lin
    spread = np.abs(err[2] - err[0])
    assert np.all(spread <= 1e-3), spread  # |err(20 kg) - err(0 kg)| <= 1 mrad per joint
    for r in rows:
        assert np.all(np.array(r["tv_u_per_s"]) <= 50.0), r["tv_u_per_s"]  # no chattering


def test_global_never_worse_than_local(setup):
    model, dec, traj = setup
    for opts in (TUNED, dict(bounds="ratio", error_scaling=100.0, feedforward=True,
                             eps=tuple(0.01 * e for e in THESIS_EPS))):
        el, _ = _max_err(model, design(dec, "local", traj, **opts), traj)
        eg, _ = _max_err(model, design(dec, "global", traj, **opts), traj)
        assert np.all(eg <= 1.02 * el), eg / el


def test_constant_eps_error_falls_as_eps_shrinks_and_q2_beats_q1(setup):
    model, dec, traj = setup
    opts = dict(bounds="ratio", error_scaling=100.0, feedforward=True)
    errs = []
    for f in (1.0, 0.1, 0.01, 0.001):
        e, _ = _max_err(model, design(dec, "local", traj, eps=tuple(f * x for x in THESIS_EPS), **opts), traj,
                        loads=np.array([20.0]))
        errs.append(e[0])
    errs = np.array(errs)
    assert np.all(np.diff(errs, axis=0) < 0), errs  # monotone on every joint
    e1, _ = _max_err(model, design(dec, "local", traj, q_scale=1.0, **opts), traj, loads=np.array([10.0]))
    e2, _ = _max_err(model, design(dec, "local", traj, q_scale=2.0, **opts), traj, loads=np.array([10.0]))
    assert np.all(e2 < e1)


def test_coordinator_sampling_hier1_degrades_hier2_does_not(setup):
    model, dec, traj = setup
    opts = dict(feedforward=True, **TUNED)
    err = {}
    for c in ("hier1", "hier2"):
        for Tc in (0.01, 0.05, 0.1):
            e, _ = _max_err(model, design(dec, c, traj, coordinator_period_s=Tc, **opts), traj, loads=np.array([20.0]))
            err[c, Tc] = e[0].max()
    assert err["hier1", 0.1] >= 1.5 * err["hier1", 0.01]
    assert err["hier2", 0.1] <= 1.2 * err["hier2", 0.01]
    for Tc in (0.05, 0.1):
        assert err["hier2", Tc] <= 0.5 * err["hier1", Tc]


def test_centralized_kappa_and_decentralized_within_3x(setup):
    model, dec, traj = setup
    opts = dict(feedforward=True, **TUNED)
    dc = design(dec, "centralized", traj, **opts)
    assert dc.certificate.input_gain_kappa < 1.0
    ec, _ = _max_err(model, dc, traj)
    el, _ = _max_err(model, design(dec, "local", traj, **opts), traj)
    assert np.all(el.max(axis=1) <= 3.0 * ec.max(axis=1))


def test_puma3hd_error_inside_certified_ball():
    from manipctl.description import load_robot
    from manipctl.dynamics.integrated import build_model

    model = build_model(load_robot("puma3-hd"))
    traj = thesis_move()
    dec = decompose(model, region_from_trajectory(model.robot, traj), samples=20000, seed=0, trajectory=traj)
    for c in ("local", "hier2"):
        d = design(dec, c, traj, **TUNED)
        assert d.certificate.holds
        err, _ = _max_err(model, d, traj, loads=np.array([0.0, 1.25, 2.5]))
        assert err.max() <= d.certificate.eta, (err.max(), d.certificate.eta)
