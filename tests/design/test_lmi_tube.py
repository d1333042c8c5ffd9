"""The tube form of the LMI certificate (manipctl.design.tube) with the inverse-dynamics feed-forward
(manipctl.design.feedforward) on puma3, the PUMA 560's links 1-3 with their real gears, 0-2.5 kg.

One certificate per module: the linear law with the inverse-dynamics feed-forward, continuous time, the tube
x_d(t) +- (10 mrad, 0.3 rad/s, 15 rad/s^2), sampled enclosures (an estimate). It is checked against the true
model (the Lyapunov function decreases at random error states outside the ellipsoid), against the
simulated errors, and against tampering.
"""

from __future__ import annotations

import numpy as np
import pytest

from manipctl.decomposition.region import region_for_certificate
from manipctl.design.api import design_for_robot
from manipctl.design.certify import certify_design
from manipctl.design.lmi_check import check_lmi_certificate
from manipctl.design.options import DesignOptions
from manipctl.errors import ConfigError

MARGINS = (0.01, 0.3, 15.0)
PAYLOAD = (0.0, 2.5)
OPTS = DesignOptions(controller="linear", feedforward=True, feedforward_model="inverse-dynamics")


@pytest.fixture(scope="module")
def digital(case):
    """The same design and tube at its 1 ms control period, the hold covered by the input-delay functional."""
    b = case[0]
    traj = b.design.trajectory
    reg = region_for_certificate(b.model.robot, traj, margins=MARGINS, payload_range=PAYLOAD)
    return certify_design(b.model, b.design, reg, traj, bounds_method="sampled", form="tube", margins=MARGINS,
                          rates=(10.0,))


@pytest.fixture(scope="module")
def case():
    b = design_for_robot("puma3", OPTS, payload_range=PAYLOAD, samples=4000)
    traj = b.design.trajectory
    reg = region_for_certificate(b.model.robot, traj, margins=MARGINS, payload_range=PAYLOAD)
    rep = certify_design(b.model, b.design, reg, traj, bounds_method="sampled", form="tube", margins=MARGINS,
                         rates=(10.0,), control_period=0.0)
    return b, rep


def test_inverse_dynamics_feedforward_is_exact_at_the_nominal_payload(case):
    b = case[0]
    d, model, traj = b.design, b.model, b.design.trajectory
    iff = d.schedule.inverse_ff
    assert iff.payload == pytest.approx(1.25)
    times = np.linspace(0.0, traj.duration, 41)
    uff = d.schedules(times, traj)["uff"]
    ev = traj.evaluate(times)
    worst = 0.0
    for k, t in enumerate(times):
        x = np.stack([ev.q[k], ev.qd[k], ev.qdd[k]], axis=1).reshape(-1)
        # the numpy model (recursive Newton-Euler and a linear solve), not the compiled batch kernel
        jerk = model.rhs_b(x, uff[k], iff.payload)[2::3]
        worst = max(worst, float(np.abs(jerk - ev.qddd[k]).max() / max(1.0, np.abs(ev.qddd[k]).max())))
    assert worst < 1e-9
    # at another payload the residual is the payload mismatch, not zero
    k = len(times) // 2
    x = np.stack([ev.q[k], ev.qd[k], ev.qdd[k]], axis=1).reshape(-1)
    assert np.abs(model.rhs_b(x, uff[k], 2.5)[2::3] - ev.qddd[k]).max() > 1.0


def test_the_option_round_trips_and_leaves_older_designs_alone(case):
    from manipctl.design.types import ControllerDesign

    d = case[0].design
    back = ControllerDesign.from_data(d.to_data())
    assert back.content_hash() == d.content_hash()
    times = np.linspace(0.0, 2.0, 7)
    assert np.array_equal(back.schedules(times, d.trajectory)["uff"], d.schedules(times, d.trajectory)["uff"])
    assert "feedforward_model" not in DesignOptions(controller="linear", feedforward=True).to_dict()
    with pytest.raises(ConfigError, match="feedforward_model"):
        DesignOptions(controller="linear", feedforward_model="inverse-dynamics")


def test_the_continuous_time_tube_certificate_holds_on_puma3(case):
    rep = case[1]
    assert rep.holds, rep.failure
    assert not rep.bounds_rigorous  # sampled: an estimate, and it says so
    assert any("not a proof" in n for n in rep.notes)
    assert rep.control_period == 0.0
    assert np.all(rep.eta < MARGINS[0]) and np.all(rep.eta_velocity < MARGINS[1])
    assert np.all(rep.eta_acceleration < MARGINS[2])
    assert np.all(rep.u_bound < 40.0)  # puma3's drives: 40 V
    P = np.asarray(rep.detail["P"], float)
    assert np.all(P * (1 - np.kron(np.eye(3), np.ones((3, 3)))) == 0)  # one block per joint


def test_the_checker_verifies_it_and_rejects_tampering(case):
    rep = case[1]
    ok, problems, _ = check_lmi_certificate(rep.detail, rep.enclosure)
    assert ok, problems
    bad = dict(rep.detail)
    bad["P"] = (0.5 * np.asarray(rep.detail["P"], float)).tolist()
    assert not check_lmi_certificate(bad, rep.enclosure)[0]
    from manipctl.design.tube import TubeEnclosure

    d = rep.enclosure.to_dict()
    d["w"] = (2.0 * np.asarray(d["w"])).tolist()  # a larger residual than the one the SDP was given
    ok2, problems2, _ = check_lmi_certificate(rep.detail, TubeEnclosure.from_dict(d))
    assert not ok2 and any("invariance LMI" in p for p in problems2), problems2
    d2 = rep.enclosure.to_dict()
    d2["margins"] = (0.1 * np.asarray(d2["margins"])).tolist()  # a tube the ellipsoid does not fit in
    assert not check_lmi_certificate(rep.detail, TubeEnclosure.from_dict(d2))[0]
    d3 = rep.enclosure.to_dict()
    d3["u_feedback"] = []  # dropping the sampled tube's voltage assumption does not pass as the interval form's
    assert not check_lmi_certificate(rep.detail, TubeEnclosure.from_dict(d3))[0]


def test_the_lyapunov_function_decreases_on_the_true_model(case):
    """x~' from the true model B (numpy) at random errors inside the tube and outside the ellipsoid, random
    times and payloads: dV/dt <= -alpha (V - 1)."""
    b, rep = case
    d, model, traj = b.design, b.model, b.design.trajectory
    P = np.asarray(rep.detail["P"], float)
    alpha = float(rep.decay_rate)
    K = np.asarray(d.K_full, float)
    T = d.options.control_period_s
    marg = np.tile(MARGINS, 3)
    rng = np.random.default_rng(11)
    checked, worst = 0, -np.inf
    while checked < 300:
        t = rng.uniform(0.0, traj.duration)
        tk = np.floor(t / T) * T  # the certificate's feed-forward is held from the last sample
        e = rng.uniform(-1, 1, 9) * marg
        V = float(e @ P @ e)
        if V <= 1.0:
            continue
        if V > 6.0:  # scale into the band just outside the ellipsoid (still in the tube)
            e = e * np.sqrt(rng.uniform(1.0, 6.0) / V)
            V = float(e @ P @ e)
        m = rng.uniform(*PAYLOAD)
        ev = traj.evaluate(np.array([t]))
        xd = np.stack([ev.q[0], ev.qd[0], ev.qdd[0]], axis=1).reshape(-1)
        xdot_d = np.stack([ev.qd[0], ev.qdd[0], ev.qddd[0]], axis=1).reshape(-1)
        uff = d.schedules(np.array([tk]), traj)["uff"][0]
        u = uff - K @ e
        edot = model.rhs_b(xd + e, u, m) - xdot_d
        worst = max(worst, 2 * float(e @ P @ edot) + alpha * (V - 1.0))
        checked += 1
    assert worst <= 0.0, worst


def test_simulated_errors_lie_inside_eta(case):
    from manipctl.simulation import simulate
    from manipctl.simulation.scenario import Scenario

    b, rep = case
    worst = np.zeros(3)
    for m in (0.0, 2.5):  # the fine controller period stands in for the continuous-time loop certified
        r = simulate(b.model, b.design, Scenario(payload=m, duration=2.5, step=1e-4, control_period=1e-4))
        worst = np.maximum(worst, np.asarray(r.metrics()["max_e_q"], float))
    assert np.all(worst <= rep.eta), (worst, rep.eta)
    assert np.max(worst / rep.eta) > 0.05  # and not vacuously: the bound is within 20x on some joint


def test_bad_combinations_are_refused(case):
    b = case[0]
    reg = region_for_certificate(b.model.robot, b.design.trajectory, margins=MARGINS, payload_range=PAYLOAD)
    with pytest.raises(ConfigError, match="continuous-time"):  # the proven tube encloses the held feed-forward
        certify_design(b.model, b.design, reg, b.design.trajectory, bounds_method="interval", form="tube",
                       control_period=0.0)
    with pytest.raises(ConfigError, match="lmi-form"):
        certify_design(b.model, b.design, reg, b.design.trajectory, form="pipe")
    with pytest.raises(ConfigError, match="centralized"):
        design_for_robot("puma3", DesignOptions(controller="centralized", feedforward=True,
                                                feedforward_model="inverse-dynamics"), samples=500)


def test_the_1ms_digital_controller_is_certified(digital, case):
    rep = digital
    assert rep.holds, rep.failure
    assert rep.control_period == pytest.approx(1e-3)
    assert rep.detail["hold"] == "functional"
    R = np.asarray(rep.detail["R"], float)
    mask = np.kron(np.eye(3), np.ones((3, 3)))
    assert np.all(R * (1 - mask) == 0) and np.linalg.eigvalsh(R).min() > 0
    assert np.all(rep.eta < MARGINS[0]) and np.all(rep.u_bound < 40.0)
    # the hold costs little here: within 10 % of the continuous-time radii; and it cannot gain anything: the
    # functional's LMIs at zeta = 0 contain the continuous-time ones, so at the same decay rate the SDP's
    # objective (the largest extent over the tube's half-width) is no smaller
    assert np.all(rep.eta <= 1.1 * case[1].eta)

    def worst(r):
        ext = np.concatenate([r.eta, r.eta_velocity, r.eta_acceleration])
        return float(np.max(ext / np.repeat(MARGINS, 3)))

    assert worst(rep) >= worst(case[1]) * (1 - 1e-6)
    ok, problems, _ = check_lmi_certificate(rep.detail, rep.enclosure)
    assert ok, problems
    bad = dict(rep.detail)
    bad["R"] = (0.01 * R).tolist()  # a functional too weak to pay for the held feedback
    ok2, problems2, _ = check_lmi_certificate(bad, rep.enclosure)
    assert not ok2 and any("invariance LMI" in p for p in problems2), problems2
    bad2 = dict(rep.detail)
    bad2["hold"] = "none"  # claiming no hold at a 1 ms period
    assert not check_lmi_certificate(bad2, rep.enclosure)[0]


def test_simulated_digital_errors_lie_inside_eta(digital, case):
    from manipctl.simulation import simulate
    from manipctl.simulation.scenario import Scenario

    b = case[0]
    worst = np.zeros(3)
    for m in (0.0, 1.25, 2.5):  # the controller certified: 1 ms, the 40 V supply
        r = simulate(b.model, b.design, Scenario(payload=m, duration=2.5, step=1e-4, voltage_limit=40.0))
        worst = np.maximum(worst, np.asarray(r.metrics()["max_e_q"], float))
    assert np.all(worst <= digital.eta), (worst, digital.eta)
