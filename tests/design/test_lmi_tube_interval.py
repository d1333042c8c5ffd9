"""A proven certificate of a digital controller on puma3 (real gears): the tube form with interval bounds.

One small case keeps the suite fast: a 1 s septic move, the linear law with the inverse-dynamics
feed-forward at a 2 ms control period, 0-2.5 kg, the tube x_d(t) +- (20 mrad, 0.4 rad/s, 60 rad/s^2) in 6
segments (the reproduction's 2 s move at 1 ms needs 64 segments and a few minutes: docs/certificates.md §8).

The local law (sampling-aware layer designed for 3 T, the same feed-forward, so the same tube) is certified
on the same enclosure in the sector form 'layer': the ellipsoid lies inside every joint's boundary layer, so
the robust term is the linear -g s there. (Its layer at the sampling limit, designed for T, is not certified:
the functional's LMIs are infeasible, docs/certificates.md §8; the solver takes minutes to say so, so that
run is not repeated here.)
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


LOCAL = dict(controller="local", feedforward=True, feedforward_model="inverse-dynamics", control_period_s=T,
             bounds="ratio", error_scaling=100.0, boundary_layer="sampled")


@pytest.fixture(scope="module")
def local_case(case):
    b_lin, rep_lin = case
    traj = b_lin.design.trajectory
    b = design_for_robot("puma3", DesignOptions(**LOCAL, layer_period_s=3 * T), traj, payload_range=PAYLOAD,
                         samples=2000)
    tk = np.arange(0.0, 1.5, T)
    # the interval tube encloses the error dynamics at the held feed-forward: the same for both laws
    assert np.array_equal(b.design.schedules(tk, traj)["uff"], b_lin.design.schedules(tk, traj)["uff"])
    reg = region_for_certificate(b.model.robot, traj, margins=MARGINS, payload_range=PAYLOAD)
    rep = certify_design(b.model, b.design, reg, traj, enclosure=rep_lin.enclosure, form="tube",
                         margins=MARGINS, rates=(10.0,), structures=("block",))
    return b, rep


def test_the_local_law_holds_inside_its_layer(local_case):
    b, rep = local_case
    assert rep.holds, rep.failure
    assert rep.bounds_rigorous and rep.detail["sector"] == "layer"
    assert np.array_equal(np.asarray(rep.detail["theta_vertices"]), np.ones((1, 3)))
    ext, hw = np.asarray(rep.detail["s_extent"]), np.asarray(rep.detail["layer_halfwidth"])
    assert np.all(ext <= hw) and np.all(hw > 0)
    assert np.all(rep.eta < MARGINS[0]) and np.all(rep.u_bound < 40.0)
    ok, problems, _ = check_lmi_certificate(rep.detail, rep.enclosure, b.design)
    assert ok, problems


def test_the_checker_rejects_a_tampered_layer_certificate(local_case):
    b, rep = local_case
    cases = {
        "r0_k": lambda d: d.__setitem__("r0_k", (10.0 * np.asarray(d["r0_k"])).tolist()),  # a wider layer
        "sector": lambda d: d.__setitem__("sector", "cube"),  # claims every sector vertex
        "rho_gain": lambda d: d.__setitem__("rho_gain", (-np.asarray(d["rho_gain"])).tolist()),
        "sector_gain": lambda d: d.__setitem__("sector_gain", (0.5 * np.asarray(d["sector_gain"])).tolist()),
    }
    for name, edit in cases.items():
        bad = dict(rep.detail)
        edit(bad)
        ok, problems, _ = check_lmi_certificate(bad, rep.enclosure, b.design)
        assert not ok, name
    # without the design, a larger r0 is caught where it breaks the layer check: shrink it instead
    bad = dict(rep.detail)
    bad["r0_k"] = (0.1 * np.asarray(rep.detail["r0_k"])).tolist()
    ok, problems, _ = check_lmi_certificate(bad, rep.enclosure)
    assert not ok and any("boundary layer" in p for p in problems), problems


def test_the_local_law_stays_in_its_layer_and_inside_eta(local_case):
    from manipctl.simulation import simulate
    from manipctl.simulation.scenario import Scenario

    b, rep = local_case
    for m in (0.0, 1.25, 2.5):
        r = simulate(b.model, b.design, Scenario(payload=m, duration=2.0, step=1e-4, voltage_limit=40.0))
        assert np.all(np.asarray(r.metrics()["max_e_q"], float) <= rep.eta)
        assert not np.any(np.asarray(r["outside_layer"])), m  # the premise of sector 'layer', as simulated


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


def test_the_eta_objective_gives_tighter_radii_than_the_worst_extent(case):
    """The tube form's default objective ``eta`` minimises the certified angle radii (the sum of their
    normalised squares) with every extent kept below the cap; the ``worst`` objective (the largest
    normalised extent) is one point of the same feasible set whenever its worst extent is below the cap, so
    the ``eta`` answer's sum is at most its sum (to the solver's tolerance). Both verify."""
    from manipctl.design.lmi import EXTENT_CAP

    b, rep = case
    assert rep.detail["objective"] == "eta"
    worst = certify_design(b.model, b.design, rep.enclosure.region, b.design.trajectory, enclosure=rep.enclosure,
                           form="tube", margins=MARGINS, rates=(10.0,), structures=("block",), objective="worst")
    assert worst.holds and worst.detail["objective"] == "worst"
    assert check_lmi_certificate(worst.detail, worst.enclosure)[0]
    def norm(r):
        return np.concatenate([r.eta / MARGINS[0], r.eta_velocity / MARGINS[1], r.eta_acceleration / MARGINS[2]])
    assert np.max(norm(worst)) ** 2 <= EXTENT_CAP
    assert np.max(norm(rep)) ** 2 <= EXTENT_CAP * (1 + 1e-6)
    assert np.sum((rep.eta / MARGINS[0]) ** 2) <= np.sum((worst.eta / MARGINS[0]) ** 2) * (1 + 1e-5)
