"""A proven certificate of a digital controller on puma3 (real gears): the tube form with interval bounds.

One small case keeps the suite fast: a 1 s septic move, the linear law with the inverse-dynamics
feed-forward at a 2 ms control period, 0-2.5 kg, the tube x_d(t) +- (20 mrad, 0.4 rad/s, 60 rad/s^2) in 6
segments (the reproduction's 2 s move at 1 ms needs 64 segments and a few minutes: docs/certificates.md §8).
"""

from __future__ import annotations

import numpy as np
import pytest

from manipctl.decomposition.region import region_for_certificate
from manipctl.design.api import design_for_robot
from manipctl.design.certify import certify_design
from manipctl.design.lmi_check import check_lmi_certificate
from manipctl.design.options import DesignOptions
from manipctl.design.tube import TubeEnclosure
from manipctl.design.tube_interval import interval_tube_enclosure
from manipctl.trajectory import septic

T = 2e-3
MARGINS = (0.02, 0.4, 60.0)
PAYLOAD = (0.0, 2.5)


@pytest.fixture(scope="module")
def case():
    traj = septic([0.0, -0.3, 0.2], [0.4, 0.3, -0.3], 1.0)
    opts = DesignOptions(controller="linear", feedforward=True, feedforward_model="inverse-dynamics",
                         control_period_s=T)
    b = design_for_robot("puma3", opts, traj, payload_range=PAYLOAD, samples=2000)
    reg = region_for_certificate(b.model.robot, traj, margins=MARGINS, payload_range=PAYLOAD)
    tube = interval_tube_enclosure(b.model, b.design, traj, reg, MARGINS, control_period=T, segments=6)
    rep = certify_design(b.model, b.design, reg, traj, enclosure=tube, form="tube", margins=MARGINS,
                         rates=(10.0,), structures=("block",))
    return b, rep


def test_it_holds_and_is_a_proof(case):
    rep = case[1]
    assert rep.holds, rep.failure
    assert rep.bounds_rigorous and rep.enclosure.rigorous and rep.enclosure.method == "interval"
    assert rep.control_period == pytest.approx(T) and rep.detail["hold"] == "functional"
    assert rep.region_contains_ball
    assert np.all(rep.eta < MARGINS[0]) and np.all(rep.eta_velocity < MARGINS[1])
    assert np.all(rep.eta_acceleration < MARGINS[2])
    assert np.all(rep.u_bound < 40.0)  # puma3's 40 V drives
    P = np.asarray(rep.detail["P"], float)
    assert np.all(P * (1 - np.kron(np.eye(3), np.ones((3, 3)))) == 0)  # one block per joint
    assert not any("not a proof" in n for n in rep.notes)


def test_the_checker_verifies_it_and_rejects_tampering(case):
    rep = case[1]
    ok, problems, _ = check_lmi_certificate(rep.detail, rep.enclosure)
    assert ok, problems
    d = rep.enclosure.to_dict()
    d["w"] = (3.0 * np.asarray(d["w"])).tolist()  # a larger residual than the one proven
    assert not check_lmi_certificate(rep.detail, TubeEnclosure.from_dict(d))[0]
    d = rep.enclosure.to_dict()
    A_lo, A_hi = np.asarray(d["A_lo"]), np.asarray(d["A_hi"])
    c, r = 0.5 * (A_lo + A_hi), 0.5 * (A_hi - A_lo)
    d["A_lo"], d["A_hi"] = (c - 3 * r).tolist(), (c + 3 * r).tolist()  # a Jacobian three times as uncertain
    assert not check_lmi_certificate(rep.detail, TubeEnclosure.from_dict(d))[0]
    bad = dict(rep.detail)
    bad["R"] = (0.01 * np.asarray(rep.detail["R"], float)).tolist()  # too weak a functional for the hold
    assert not check_lmi_certificate(bad, rep.enclosure)[0]


def test_the_certificate_round_trips(case):
    rep = case[1]
    back = TubeEnclosure.from_dict(rep.enclosure.to_dict())
    assert back.content_hash() == rep.enclosure.content_hash()
    assert back.rigorous and back.u_feedback.size == 0
    assert check_lmi_certificate(rep.detail, back)[0]


def test_simulated_errors_lie_inside_eta(case):
    from manipctl.simulation import simulate
    from manipctl.simulation.scenario import Scenario

    b, rep = case
    worst = np.zeros(3)
    for m in (0.0, 1.25, 2.5):  # the controller certified: 2 ms, the 40 V supply
        r = simulate(b.model, b.design, Scenario(payload=m, duration=2.0, step=1e-4, voltage_limit=40.0))
        worst = np.maximum(worst, np.asarray(r.metrics()["max_e_q"], float))
    assert np.all(worst <= rep.eta), (worst, rep.eta)
