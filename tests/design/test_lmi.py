"""LMI certificates (manipctl.design.lmi): the invariant ellipsoid against the true model, the solver-free
checker against tampering, the hold error, and the simulated errors against eta.

One certificate is computed per module (puma3-hd, linear law with feed-forward, 0-2.5 kg, sampled enclosure
on the certificate region with an acceleration margin of 30 rad/s^2, continuous time, no supply limit): the
case where every inequality verifies (docs/certificates.md, "What holds").
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from manipctl.decomposition.enclosure import sampled_enclosure
from manipctl.decomposition.region import region_for_certificate
from manipctl.description import load_robot
from manipctl.design.api import design_for_robot
from manipctl.design.lmi import LmiCertificate, certify_lmi
from manipctl.design.lmi_check import EIG_MARGIN, check_lmi_certificate

MARGINS = (0.1, 0.5, 30.0)
PAYLOAD = (0.0, 2.5)


def _no_supply_limit(robot):
    joints = tuple(replace(j, motor=replace(j.motor, voltage_limit=None)) for j in robot.joints)
    return replace(robot, joints=joints)


@pytest.fixture(scope="module")
def case():
    robot = _no_supply_limit(load_robot("puma3-hd"))
    b = design_for_robot(robot, "linear", payload_range=PAYLOAD, samples=2000, feedforward=True)
    reg = region_for_certificate(robot, b.design.trajectory, margins=MARGINS, payload_range=PAYLOAD)
    enc = sampled_enclosure(b.model, reg, samples_per_box=48, seed=3)
    cert = certify_lmi(b.model, b.design, enc, control_period=0.0, rates=(20.0,))
    return b, reg, enc, cert


def test_the_continuous_time_certificate_holds_and_verifies(case):
    _, _, enc, cert = case
    assert cert.holds, cert.failure
    assert cert.structure == "block"
    # decentralized: P has one 3x3 block per joint
    P = cert.P
    mask = np.kron(np.eye(3), np.ones((3, 3)))
    assert np.all(P * (1 - mask) == 0)
    ok, problems, margin = check_lmi_certificate(cert.to_dict(), enc)
    assert ok, problems
    assert margin >= EIG_MARGIN
    assert cert.region_contains_ball
    assert np.all(cert.eta > 0) and np.all(cert.eta <= MARGINS[0])


def test_round_trip_is_lossless(case):
    cert = case[3]
    back = LmiCertificate.from_dict(cert.to_dict())
    assert back.to_dict() == cert.to_dict()


def test_true_model_decreases_v_on_the_ellipsoid_boundary(case):
    """Random states and payloads inside the region, random time on the move: on V = 1 the true model's
    dV/dt is negative (the invariance the certificate claims), for the design's own law."""
    b, reg, _, cert = case
    model, d = b.model, b.design
    rng = np.random.default_rng(7)
    P = cert.P
    L = np.linalg.cholesky(np.linalg.inv(P))
    traj = d.trajectory
    worst = -np.inf
    n_checked = 0
    for _ in range(400):
        t = rng.uniform(0.0, traj.duration + 0.5)
        ev = traj.evaluate(np.array([t]))
        xd = np.stack([ev.q[0], ev.qd[0], ev.qdd[0]], axis=1).reshape(-1)
        xd_dot = np.stack([ev.qd[0], ev.qdd[0], ev.qddd[0]], axis=1).reshape(-1)
        z = rng.standard_normal(9)
        xt = L @ (z / np.linalg.norm(z))  # x~^T P x~ = 1
        assert abs(xt @ P @ xt - 1.0) < 1e-9
        x = xd + xt
        m = rng.uniform(*PAYLOAD)
        mb = model.matrices_b(x, m)
        u = np.asarray(d.schedules(np.array([t]))["uff"])[0] - np.asarray(d.K_full) @ xt
        xdot = mb.A @ x + mb.B @ u + mb.c
        vdot = 2.0 * xt @ P @ (xdot - xd_dot)
        worst = max(worst, vdot)
        n_checked += 1
    assert n_checked == 400
    assert worst < 0.0, f"dV/dt = {worst} >= 0 on the boundary"


def test_checker_rejects_altered_certificates(case):
    b, _, enc, cert = case
    good = cert.to_dict()
    # a smaller P (a larger ellipsoid) contradicts the saved radii
    bad = dict(good, P=(np.asarray(good["P"]) * 0.5).tolist())
    assert not check_lmi_certificate(bad, enc)[0]
    # a radius edited smaller than the ellipsoid gives
    bad = dict(good, eta=(np.asarray(good["eta"]) * 0.5).tolist())
    ok, problems, _ = check_lmi_certificate(bad, enc)
    assert not ok and any("eta" in p for p in problems)
    # a faster decay than the LMIs allow
    bad = dict(good, decay_rate=good["decay_rate"] * 50)
    ok, problems, _ = check_lmi_certificate(bad, enc)
    assert not ok and any("LMI" in p for p in problems)
    # a multiplier changed
    mu = np.asarray(good["mu"])
    mu[0, 0, 0] *= 1e6
    ok, _, _ = check_lmi_certificate(dict(good, mu=mu.tolist()), enc)
    assert not ok
    # the gains of another design
    other = design_for_robot(b.model.robot, "linear", payload_range=PAYLOAD, samples=2000, feedforward=True,
                             poles=(-10.0, -150.0, -250.0)).design
    ok, problems, _ = check_lmi_certificate(good, enc, other)
    assert not ok and any("K_full" in p for p in problems)
    # an enclosure narrowed by hand is not the one certified
    boxes = list(enc.boxes)
    b0 = boxes[0]
    mid = 0.5 * (b0.A_lo + b0.A_hi)
    boxes[0] = replace(b0, A_lo=mid, A_hi=mid)
    ok, problems, _ = check_lmi_certificate(good, replace(enc, boxes=tuple(boxes)))
    assert not ok and any("lmi_boxes" in p for p in problems)


def test_the_small_gain_hold_changes_the_answer(case):
    """At 1 ms with the hold error as a bounded input (hold='small-gain') the hold-error bound has no fixed
    point for this design (the argument is conservative), so that digital certificate does not hold while the
    continuous one does. (The default, the input-delay functional, is tested in test_lmi_tube.py.)"""
    b, _, enc, cert = case
    digital = certify_lmi(b.model, b.design, enc, control_period=1e-3, rates=(20.0,), max_iterations=2,
                          hold="small-gain")
    assert cert.holds and not digital.holds
    assert digital.hold == "small-gain" and cert.hold == "none"
    assert "hold-error" in digital.failure or "no solution at any decay rate" in digital.failure


def test_simulated_errors_stay_inside_eta(case):
    from manipctl.simulation import Scenario, simulate

    b, _, _, cert = case
    d = b.design
    for m in PAYLOAD:
        # a 0.1 ms controller: the continuous-time certificate's hold error is negligible there
        res = simulate(b.model, d, Scenario(payload=m, duration=3.0, step=1e-4, control_period=1e-4), d.trajectory)
        assert res.status == "ok"
        e = np.abs(res.dataset["e_q"].values).max(axis=0)
        assert np.all(e <= cert.eta), (e, cert.eta)
        print(f"payload {m} kg: max|e| / eta = {np.round(e / cert.eta, 4).tolist()}")


def test_rates_solved_in_worker_processes_give_the_same_certificate(case):
    """The SDPs of two decay rates solved side by side in two spawned workers (design/sdp_pool.py) give the
    certificate of the serial solve, bit for bit (only the timing differs)."""
    from manipctl.design.sdp_pool import sdp_pool

    b, _, enc, _ = case
    serial = certify_lmi(b.model, b.design, enc, control_period=0.0, rates=(20.0, 10.0)).to_dict()
    with sdp_pool(2, 2) as pool:
        assert pool is not None
        pooled = certify_lmi(b.model, b.design, enc, control_period=0.0, rates=(20.0, 10.0), pool=pool).to_dict()
    for d in (serial, pooled):
        d.pop("time_s")
    assert serial["holds"]
    assert pooled == serial


def test_worker_counts_are_checked():
    from manipctl.design.sdp_pool import check_workers, sdp_pool
    from manipctl.errors import ConfigError

    for bad in (0, -2, 1.5, True, "2"):
        with pytest.raises(ConfigError, match="--workers"):
            check_workers(bad)
    assert check_workers(None) >= 1
    with sdp_pool(4, 1) as pool:  # a single task is solved in the calling process
        assert pool is None


def test_an_sdp_beyond_the_size_limit_is_refused_with_its_size(case, monkeypatch):
    """Before building the SDP its size is counted (LMIs, dimension, entries: sdp_entries); beyond
    MAX_SDP_ENTRIES the certificate does not hold and says how large the problem was (a six-joint region
    certificate, 335k entries, was killed for memory at over 10 GB before this guard)."""
    import manipctl.design.lmi as lmi

    b, _, enc, cert = case
    n = 3
    data = {"n": n, "boxes": [(np.zeros((9, 9)), np.zeros((9, 3)), np.ones((3, 9)), np.ones((3, 3)))],
            "Kv_s": [np.ones((3, 9))]}
    count, d, entries = lmi.sdp_entries(data, 0.0)
    assert (count, d) == (1, 9 + 27 + 9 + 3) and entries == d * (d + 1) // 2  # 27 A entries, 9 B entries
    count, d, _ = lmi.sdp_entries(data, 1.0)
    assert d == 27 + 27 + 9 + 3  # the functional's (x, zeta, p, w) plus the R block
    monkeypatch.setattr(lmi, "MAX_SDP_ENTRIES", 10)
    big = certify_lmi(b.model, b.design, enc, control_period=0.0, rates=(20.0,))
    assert not big.holds and "the SDP is too large" in big.failure and "matrix entries" in big.failure


def test_a_certificate_without_solution_names_each_rates_solver_status(case, monkeypatch):
    """Where no decay rate gives an optimal solution, the failure gives the solver's status at each rate: a
    solver error or an inaccurate solution is "no solution found", not "infeasible"."""
    import manipctl.design.lmi as lmi_mod

    b, _, enc, _ = case
    said = ("CLARABEL: infeasible", "CLARABEL: solver error (it ran and did not converge)")
    monkeypatch.setattr(lmi_mod, "solve_all", lambda fn, tasks, pool, task_bytes=0: list(said[:len(tasks)]))
    cert = certify_lmi(b.model, b.design, enc, rates=(20.0, 10.0), max_iterations=1)
    assert not cert.holds
    assert "no solution at any decay rate tried" in cert.failure
    assert "20 1/s: CLARABEL: infeasible; 10 1/s: CLARABEL: solver error" in cert.failure


def _reported_as_inaccurate(monkeypatch, perturb=None):
    """Make every SDP report 'optimal_inaccurate' (after a real solve), optionally perturbing its solution."""
    import manipctl.design.lmi as lmi_mod

    real = lmi_mod._solve
    rng = np.random.default_rng(20261224)

    def solve(prob, solvers):
        name, status = real(prob, solvers)
        if perturb is not None:
            for v in prob.variables():
                v.value = perturb(np.asarray(v.value, float), rng)
        return name, "optimal_inaccurate"

    monkeypatch.setattr(lmi_mod, "_solve", solve)


def test_an_inaccurate_solution_is_a_proposal_that_the_check_decides(case, monkeypatch):
    """A solution at reduced accuracy is taken as a proposal: it is a certificate when the solver-free check
    passes (here the solution is in fact accurate), and the report names the solver's status."""
    b, _, enc, cert = case
    _reported_as_inaccurate(monkeypatch)
    again = certify_lmi(b.model, b.design, enc, control_period=0.0, rates=(20.0,))
    assert again.holds, again.failure
    assert "optimal_inaccurate" in again.solver
    assert np.array_equal(again.P, cert.P)  # the same solution as the optimal run
    ok, problems, _ = check_lmi_certificate(again.to_dict(), enc)
    assert ok, problems


def test_an_inaccurate_solution_that_fails_the_check_is_not_a_certificate(case, monkeypatch):
    b, _, enc, _ = case
    # a proposal 30 % off in every number: its LMIs no longer verify with the margin
    def off(v, rng):
        w = v * (1.0 + 0.3 * rng.standard_normal(v.shape))
        return 0.5 * (w + w.T) if w.ndim == 2 and w.shape[0] == w.shape[1] else w  # P stays symmetric

    _reported_as_inaccurate(monkeypatch, off)
    bad = certify_lmi(b.model, b.design, enc, control_period=0.0, rates=(20.0,), max_iterations=1)
    assert not bad.holds
    assert bad.failure.startswith("solver-free check")
