"""Tests of manipctl.trajectory: closed-form derivatives, boundary conditions, peaks (spec
section 8), via-point chains, splines, jerk flags and warnings, config validation and the
simulator grid.

Tolerances are derived next to each check. EPS is float64 machine epsilon.
"""

from __future__ import annotations

import dataclasses
import json
import math
import re
import warnings

import numpy as np
import pytest

from manipctl.errors import ConfigError
from manipctl.trajectory import (
    PROFILES,
    REST_TO_REST_PROFILES,
    SPLINE_PROFILES,
    Trajectory,
    TrajectorySample,
    TrajectoryWarning,
    check_jerk,
    cycloidal,
    from_config,
    quintic,
    sample_grid,
    septic,
    thesis_move,
    via_points,
)

EPS = np.finfo(np.float64).eps
SEED = 20240611
CONSTRUCTORS = {"cycloidal": cycloidal, "quintic": quintic, "septic": septic}

# Rounding of one closed-form evaluation: a handful of flops on O(1) numbers; 32 ulp of the
# magnitude involved is a generous bound (the shape functions are short Horner/trig expressions).
ROUND_ULPS = 32.0
# Interpolating splines come from a banded linear solve; their values at the data sites are
# exact up to cond * eps. For the few well-spaced points used here, 1e-12 absolute (about 5000 ulp
# of O(1) positions) bounds it with a wide margin (measured: < 1e-15).
SPLINE_INTERP_ATOL = 1e-12


# ----------------------------------------------------------------------------------------------
# helpers
# ----------------------------------------------------------------------------------------------


def _rng_move(seed: int, n: int = 3):
    rng = np.random.default_rng(seed)
    q0 = rng.uniform(-1.0, 1.0, n)
    delta = rng.uniform(-1.5, 1.5, n)
    return q0, delta


def _shape_derivative_bound(profile: str, m: int) -> float:
    """max over s in [0,1] of |f^(m)(s)| (an upper bound), in s-units."""
    if profile == "cycloidal":
        # f' = 1 - cos(2 pi s) <= 2; f^(m) = (2 pi)^(m-1) * (+-sin or +-cos) for m >= 2.
        return 2.0 if m == 1 else (2 * math.pi) ** (m - 1)
    coeffs = {
        "quintic": [0, 0, 0, 10, -15, 6],
        "septic": [0, 0, 0, 0, 35, -84, 70, -20],
    }[profile]
    p = np.polynomial.Polynomial(coeffs).deriv(m)
    # |p(s)| <= sum |c_j| for s in [0, 1]
    return float(np.sum(np.abs(p.coef)))


def _fd5(g, t: np.ndarray, h: float) -> np.ndarray:
    """4th-order central difference of g (callable returning (n_t, N)) at t."""
    return (g(t - 2 * h) - 8 * g(t - h) + 8 * g(t + h) - g(t + 2 * h)) / (12 * h)


def _fd_tolerance(h: float, m5: float, mg: float) -> float:
    """Bound on |FD5(g) - g'|: truncation h^4/30 max|g^(5)| plus rounding (1+8+8+1)/12 * e_g / h.

    e_g = ROUND_ULPS * eps * mg is the absolute evaluation error of g; a safety factor 2 covers
    the crude constants.
    """
    truncation = h**4 / 30.0 * m5
    rounding = 1.5 * ROUND_ULPS * EPS * mg / h
    return 2.0 * (truncation + rounding)


def _derivs(sample: TrajectorySample) -> list[np.ndarray]:
    return [sample.q, sample.qd, sample.qdd, sample.qddd]


def _getter(traj: Trajectory, order: int):
    return lambda t: _derivs(traj.evaluate(t))[order]


# ----------------------------------------------------------------------------------------------
# rest-to-rest profiles
# ----------------------------------------------------------------------------------------------


@pytest.mark.parametrize("profile", REST_TO_REST_PROFILES)
@pytest.mark.parametrize("order", [0, 1, 2])
def test_derivative_equals_finite_difference_of_the_one_below(profile, order):
    q0, delta = _rng_move(SEED + order)
    tau = 1.7
    traj = CONSTRUCTORS[profile](q0, delta, tau)
    h = 1e-3 * tau
    rng = np.random.default_rng(SEED)
    t = np.sort(rng.uniform(2 * h, tau - 2 * h, 200))
    fd = _fd5(_getter(traj, order), t, h)
    exact = _derivs(traj.evaluate(t))[order + 1]
    amax = np.max(np.abs(delta))
    # |q^(m)| = |delta| |f^(m)| / tau^m; g = q^(order), so g^(5) = q^(order+5).
    m5 = amax * _shape_derivative_bound(profile, order + 5) / tau ** (order + 5)
    mg = (np.max(np.abs(q0)) + amax) if order == 0 else (
        amax * _shape_derivative_bound(profile, order) / tau**order)
    tol = _fd_tolerance(h, m5, mg)
    err = np.max(np.abs(fd - exact))
    assert err <= tol, f"{profile} order {order}: FD error {err:.3e} > bound {tol:.3e}"
    # the check is not vacuous: the derivative being checked is O(1), far above the tolerance
    assert np.max(np.abs(exact)) > 1e3 * tol


@pytest.mark.parametrize("profile", REST_TO_REST_PROFILES)
def test_boundary_conditions_and_holds(profile):
    q0, delta = _rng_move(SEED + 7)
    tau = 1.3
    traj = CONSTRUCTORS[profile](q0, delta, tau)
    start = traj.evaluate(0.0)
    np.testing.assert_array_equal(start.q[0], q0)
    np.testing.assert_array_equal(start.qd[0], 0.0)
    np.testing.assert_array_equal(start.qdd[0], 0.0)
    # arrival: the end is q0 + delta (1 ulp: f(1) rounds to 1 and one addition)
    end = traj.evaluate(tau)
    np.testing.assert_allclose(end.q[0], q0 + delta, rtol=0, atol=4 * EPS * 2.5)
    # left limits at tau - dlt: qdd(tau) = 0 and qd(tau) = 0, so by Taylor
    # |qdd(tau-dlt)| <= dlt max|qddd| and |qd(tau-dlt)| <= dlt^2/2 max|qddd|.
    dlt = 1e-6
    near = traj.evaluate(tau - dlt)
    jmax = np.abs(delta) * _shape_derivative_bound(profile, 3) / tau**3
    smax = np.abs(delta) * _shape_derivative_bound(profile, 4) / tau**4
    rnd = ROUND_ULPS * EPS * 10
    assert np.all(np.abs(near.qd[0]) <= 0.5 * dlt**2 * jmax + rnd)
    assert np.all(np.abs(near.qdd[0]) <= dlt * jmax + rnd)
    np.testing.assert_allclose(near.q[0], q0 + delta, rtol=0,
                               atol=float(dlt**3 * np.max(jmax) + rnd))
    if profile == "septic":
        # zero jerk at both ends: jerk(0) exactly 0, |jerk(tau-dlt)| <= dlt max|snap|
        np.testing.assert_array_equal(start.qddd[0], 0.0)
        assert np.all(np.abs(near.qddd[0]) <= dlt * smax + rnd)
    # holds: before 0 the start, after tau the end, all derivatives zero
    outside = traj.evaluate([-5.0, -1e-3, tau + 1e-3, tau + 10.0])
    np.testing.assert_array_equal(outside.q[:2], np.tile(q0, (2, 1)))
    np.testing.assert_array_equal(outside.q[2:], np.tile(traj.q_end, (2, 1)))
    for arr in (outside.qd, outside.qdd, outside.qddd):
        np.testing.assert_array_equal(arr, 0.0)


@pytest.mark.parametrize("profile, factor", [("cycloidal", 4 * math.pi**2), ("quintic", 60.0)])
def test_end_jerk_values(profile, factor):
    """Spec section 8: cycloidal jerk 4 pi^2 delta/tau^3 at 0+ and tau-; quintic 60 delta/tau^3."""
    q0, delta = _rng_move(SEED + 3)
    tau = 2.0
    traj = CONSTRUCTORS[profile](q0, delta, tau)
    expected = factor * delta / tau**3
    np.testing.assert_allclose(traj.evaluate(0.0).qddd[0], expected, rtol=4 * EPS)
    dlt = 1e-7
    # |qddd(tau-dlt) - qddd(tau-)| <= dlt max|snap|
    smax = np.abs(delta) * _shape_derivative_bound(profile, 4) / tau**4
    np.testing.assert_allclose(traj.evaluate(tau - dlt).qddd[0], expected, rtol=0,
                               atol=np.max(dlt * smax) + 1e-12)
    # right-continuous at the jumps: at t = tau the hold (jerk 0) is returned
    np.testing.assert_array_equal(traj.evaluate(tau).qddd[0], 0.0)


def test_cycloidal_peaks_match_spec():
    """Spec section 8: peak qd = 2 delta/tau at tau/2, peak qdd = 2 pi delta/tau^2 at tau/4."""
    q0, delta = _rng_move(SEED + 11)
    tau = 2.5
    traj = cycloidal(q0, delta, tau)
    at = traj.evaluate([tau / 2, tau / 4, 0.0])
    rtol = 8 * EPS
    np.testing.assert_allclose(at.qd[0], 2 * delta / tau, rtol=rtol)
    np.testing.assert_allclose(at.qdd[1], 2 * math.pi * delta / tau**2, rtol=rtol)
    np.testing.assert_allclose(at.qddd[2], 4 * math.pi**2 * delta / tau**3, rtol=rtol)
    # and they are the maxima: a dense grid never exceeds them (beyond rounding)
    grid = traj.evaluate(np.linspace(-0.5, tau + 0.5, 100_001))
    for arr, peak in ((grid.qd, 2 / tau), (grid.qdd, 2 * math.pi / tau**2),
                      (grid.qddd, 4 * math.pi**2 / tau**3)):
        assert np.all(np.max(np.abs(arr), axis=0) <= peak * np.abs(delta) * (1 + 8 * EPS))


def test_thesis_move_is_spec_default():
    traj = thesis_move()
    assert traj.profile == "cycloidal" and traj.n == 3 and traj.duration == 2.0
    cfg = traj.to_config()
    assert cfg == {"profile": "cycloidal", "q0": [0.0, 0.0, 0.0], "delta": [1.0, 0.8, -0.8],
                   "tau": 2.0}
    env = traj.envelope()
    # spec: peaks qd <= 1 rad/s, qdd "<= 1.57" rad/s^2 -- exactly 1 and pi/2 = 1.5708 on joint 1
    assert env["qd_abs_max"][0] == pytest.approx(1.0, rel=4 * EPS)
    assert env["qdd_abs_max"][0] == pytest.approx(math.pi / 2, rel=4 * EPS)
    np.testing.assert_allclose(traj.evaluate(3.0).q[0], [1.0, 0.8, -0.8], rtol=0, atol=4 * EPS)
    assert thesis_move(profile="quintic").profile == "quintic"
    with pytest.raises(ConfigError, match="'n'"):
        thesis_move(n=6)
    with pytest.raises(ConfigError, match="'profile'"):
        thesis_move(profile="quintic_spline")


@pytest.mark.parametrize("profile", PROFILES)
def test_envelope_matches_dense_sampling(profile):
    pts = np.array([[0.0, 0.3, -0.2], [1.0, -0.5, 0.4], [0.2, 0.1, 1.1], [0.9, 0.9, 0.0]])
    traj = via_points(pts, [0.8, 1.5, 1.1], profile)
    env = traj.envelope()
    # a dense grid plus the knots and their left neighbours, where endpoint extrema (e.g. the
    # quintic's jerk 60 delta/tau^3 at 0+ and tau-) sit
    t = np.concatenate([np.linspace(-0.1, traj.duration + 0.1, 400_001), traj.knots,
                        traj.knots - 1e-12])
    s = traj.evaluate(t)
    dense = {
        "q_min": s.q.min(axis=0), "q_max": s.q.max(axis=0),
        "qd_abs_max": np.abs(s.qd).max(axis=0), "qdd_abs_max": np.abs(s.qdd).max(axis=0),
        "qddd_abs_max": np.abs(s.qddd).max(axis=0),
    }
    # The grid step is ~9e-6 s. Near an interior extremum the sampled value is within
    # (step/2)^2/2 * |g''| ~ 1e-11 * O(100) of the true one; endpoint extrema are sampled at the
    # knots (right limits) and 1e-12 s before them (left limits, off by 1e-12 * max|next
    # derivative|). 1e-6 relative is a wide, safe margin, and
    # far below any error that matters (a wrong peak factor is wrong by > 1 %).
    for key, val in env.items():
        assert val.shape == (3,)
        np.testing.assert_allclose(dense[key], val, rtol=1e-6, atol=1e-9, err_msg=key)
    # the envelope is an upper bound of every sample (up to rounding)
    assert np.all(dense["q_max"] <= env["q_max"] + 1e-12)
    assert np.all(dense["q_min"] >= env["q_min"] - 1e-12)
    for key in ("qd_abs_max", "qdd_abs_max", "qddd_abs_max"):
        assert np.all(dense[key] <= env[key] * (1 + 1e-10) + 1e-12), key


# ----------------------------------------------------------------------------------------------
# via-point chains (rest-to-rest per segment)
# ----------------------------------------------------------------------------------------------


def _chain_points(seed: int, k: int = 4, n: int = 3):
    rng = np.random.default_rng(seed)
    pts = rng.uniform(-1.2, 1.2, (k + 1, n))
    durs = rng.uniform(0.4, 1.6, k)
    return pts, durs


@pytest.mark.parametrize("profile", REST_TO_REST_PROFILES)
def test_chain_passes_through_every_point_and_rests_there(profile):
    pts, durs = _chain_points(SEED + 1)
    traj = via_points(pts, durs, profile)
    knots = np.concatenate([[0.0], np.cumsum(durs)])
    np.testing.assert_array_equal(traj.knots, knots)
    at = traj.evaluate(knots)
    # exact: q = points[k] + delta_k * f(0) with f(0) = 0, and the final hold is points[-1]
    np.testing.assert_array_equal(at.q, pts)
    np.testing.assert_array_equal(at.qd, 0.0)
    np.testing.assert_array_equal(at.qdd, 0.0)


@pytest.mark.parametrize("profile", REST_TO_REST_PROFILES)
def test_chain_segments_equal_single_moves(profile):
    """Segment k of a chain is the single move from points[k] by points[k+1]-points[k], shifted."""
    pts, durs = _chain_points(SEED + 2)
    traj = via_points(pts, durs, profile)
    rng = np.random.default_rng(SEED)
    for k in range(len(durs)):
        single = CONSTRUCTORS[profile](pts[k], pts[k + 1] - pts[k], durs[k])
        ts = np.sort(rng.uniform(0.0, durs[k], 50))
        a, b = traj.evaluate(traj.knots[k] + ts), single.evaluate(ts)
        # the only difference is rounding of knots[k] + ts - knots[k] (a few ulp of t)
        for x, y, p in zip(_derivs(a), _derivs(b), range(4)):
            scale = np.max(np.abs(_derivs(single.evaluate(np.linspace(0, durs[k], 101)))[p])) + 1
            np.testing.assert_allclose(x, y, rtol=0, atol=1e-12 * scale / durs[k] ** 1)


@pytest.mark.parametrize("profile", PROFILES)
def test_continuity_at_segment_joints(profile):
    pts, durs = _chain_points(SEED + 3)
    traj = via_points(pts, durs, profile)
    env = traj.envelope()
    bounds = [env["qd_abs_max"], env["qdd_abs_max"], env["qddd_abs_max"]]
    dlt = 1e-7
    for knot in traj.knots[1:-1]:
        left, at, right = (_derivs(traj.evaluate(knot + x)) for x in (-dlt, 0.0, dlt))
        # mean value theorem: |g(knot +- dlt) - g(knot)| <= dlt * max|g'|; plus rounding
        for order in range(3):
            tol = dlt * bounds[order] + 1e-12
            assert np.all(np.abs(left[order][0] - at[order][0]) <= tol), (knot, order)
            assert np.all(np.abs(right[order][0] - at[order][0]) <= tol), (knot, order)


@pytest.mark.parametrize("profile", REST_TO_REST_PROFILES)
def test_chain_derivatives_equal_finite_differences(profile):
    pts, durs = _chain_points(SEED + 4)
    traj = via_points(pts, durs, profile)
    rng = np.random.default_rng(SEED + 4)
    h = 1e-4
    for k, tau in enumerate(durs):
        t = traj.knots[k] + rng.uniform(2 * h, tau - 2 * h, 40)
        amax = np.max(np.abs(pts[k + 1] - pts[k]))
        for order in range(3):
            fd = _fd5(_getter(traj, order), t, h)
            exact = _derivs(traj.evaluate(t))[order + 1]
            m5 = amax * _shape_derivative_bound(profile, order + 5) / tau ** (order + 5)
            mg = 2.4 if order == 0 else amax * _shape_derivative_bound(profile, order) / tau**order
            tol = _fd_tolerance(h, m5, mg)
            assert np.max(np.abs(fd - exact)) <= tol, (k, order)


# ----------------------------------------------------------------------------------------------
# smooth splines through via points
# ----------------------------------------------------------------------------------------------

SPLINE_PTS = np.array([[0.0, 0.0], [0.6, -0.4], [1.0, 0.3], [0.5, 0.8]])
SPLINE_DURS = np.array([1.0, 0.7, 1.3])


def _markov_bound(degree: int, length: float, vmax: float, times: int) -> float:
    """Markov's inequality for polynomials: max|p'| <= 2 deg^2 / L * max|p| on an interval of
    length L, applied `times` times (degree drops by one each time)."""
    b = vmax
    for j in range(times):
        b *= 2.0 * (degree - j) ** 2 / length
    return b


@pytest.mark.parametrize("profile", SPLINE_PROFILES)
def test_spline_passes_through_points_without_stopping(profile):
    traj = via_points(SPLINE_PTS, SPLINE_DURS, profile)
    at = traj.evaluate(traj.knots)
    np.testing.assert_allclose(at.q, SPLINE_PTS, rtol=0, atol=SPLINE_INTERP_ATOL)
    # at rest at both ends (qd, qdd imposed = 0; for septic also qddd)
    rest = traj.evaluate([0.0, np.nextafter(traj.duration, 0.0) - 1e-12])
    ends = [rest.qd, rest.qdd] + ([rest.qddd] if profile == "septic_spline" else [])
    snap_max = _markov_bound(5 if profile == "quintic_spline" else 7, SPLINE_DURS.min(),
                             float(np.max(traj.envelope()["q_max"] - traj.envelope()["q_min"]))
                             + 1.0, 4)
    for arr in ends:
        # atol: rounding of the banded solve, plus the 1e-12 s offset at the end times max|q^(m+1)|
        np.testing.assert_allclose(arr, 0.0, rtol=0, atol=1e-9 + 1e-12 * snap_max)
    # it does not stop at the interior via points (the point of a spline)
    speed = np.abs(at.qd[1:-1])
    assert np.all(np.max(speed, axis=1) > 0.1), speed


@pytest.mark.parametrize("profile, single", [("quintic_spline", quintic),
                                             ("septic_spline", septic)])
def test_two_point_spline_equals_polynomial_profile(profile, single):
    """With two points the spline's end conditions fix the unique rest-to-rest polynomial."""
    q0, delta = _rng_move(SEED + 5)
    tau = 1.9
    a = via_points(np.stack([q0, q0 + delta]), [tau], profile)
    b = single(q0, delta, tau)
    t = np.linspace(-0.2, tau + 0.2, 2001)
    for x, y in zip(_derivs(a.evaluate(t)), _derivs(b.evaluate(t))):
        # both are O(10) at most (jerk 60*1.5/1.9^3 ~ 13); the spline's B-spline evaluation and
        # linear solve add rounding of ~1e-14 relative
        np.testing.assert_allclose(x, y, rtol=0, atol=1e-11)


@pytest.mark.parametrize("profile", SPLINE_PROFILES)
def test_spline_derivatives_equal_finite_differences(profile):
    traj = via_points(SPLINE_PTS, SPLINE_DURS, profile)
    degree = 5 if profile == "quintic_spline" else 7
    env = traj.envelope()
    jmax = float(np.max(env["qddd_abs_max"]))
    h = 1e-4
    rng = np.random.default_rng(SEED + 6)
    for k, tau in enumerate(SPLINE_DURS):
        t = traj.knots[k] + rng.uniform(2 * h, tau - 2 * h, 40)
        for order in range(3):
            # g^(5) = q^(order+5) = (order+2)-th derivative of the jerk, a polynomial of degree
            # degree-3 on each piece: bounded by Markov's inequality from max|jerk|.
            m5 = _markov_bound(degree - 3, tau, jmax, order + 2) if order + 5 <= degree else 0.0
            mg = [1.5, env["qd_abs_max"].max(), env["qdd_abs_max"].max()][order]
            tol = _fd_tolerance(h, m5, mg)
            fd = _fd5(_getter(traj, order), t, h)
            exact = _derivs(traj.evaluate(t))[order + 1]
            assert np.max(np.abs(fd - exact)) <= tol, (profile, k, order)


@pytest.mark.parametrize("profile", SPLINE_PROFILES)
def test_spline_jerk_continuous_at_interior_knots(profile):
    traj = via_points(SPLINE_PTS, SPLINE_DURS, profile)
    degree = 5 if profile == "quintic_spline" else 7
    jmax = float(np.max(traj.envelope()["qddd_abs_max"]))
    snap_max = _markov_bound(degree - 3, SPLINE_DURS.min(), jmax, 1)
    dlt = 1e-8
    for knot in traj.knots[1:-1]:
        left, right = (traj.evaluate(knot + x).qddd[0] for x in (-dlt, dlt))
        assert np.all(np.abs(left - right) <= 2 * dlt * snap_max + 1e-10), knot


# ----------------------------------------------------------------------------------------------
# jerk continuity flags and the warning
# ----------------------------------------------------------------------------------------------


@pytest.mark.parametrize("profile, continuous", [("cycloidal", False), ("quintic", False),
                                                 ("septic", True)])
def test_jerk_flags_single_move(profile, continuous):
    traj = CONSTRUCTORS[profile]([0.1, 0.2], [0.5, -0.3], 1.5)
    assert traj.jerk_continuous is continuous
    assert traj.jerk_discontinuities() == ([] if continuous else [0.0, 1.5])


def test_jerk_flags_chains_and_splines():
    pts = [[0.0], [1.0], [2.0], [1.5]]
    durs = [1.0, 1.0, 0.5]
    # segments 0 and 1 have the same delta and tau: the end jerk of one equals the start jerk of
    # the next (both +4 pi^2 delta/tau^3), so t = 1 is NOT a jump; t = 2 is (delta and tau change)
    cyc = via_points(pts, durs, "cycloidal")
    assert cyc.jerk_discontinuities() == [0.0, 2.0, 2.5]
    assert not cyc.jerk_continuous
    # confirm by evaluation: the jump at t = 2 is right - left = 4pi^2 (-0.5/0.5^3 - 1/1)
    left, right = cyc.evaluate(2.0 - 1e-9).qddd[0, 0], cyc.evaluate(2.0).qddd[0, 0]
    assert right - left == pytest.approx(4 * math.pi**2 * (-0.5 / 0.125 - 1.0), rel=1e-6)
    assert abs(cyc.evaluate(1.0 - 1e-9).qddd[0, 0] - cyc.evaluate(1.0).qddd[0, 0]) < 1e-6
    assert via_points(pts, durs, "quintic").jerk_discontinuities() == [0.0, 2.0, 2.5]
    sep = via_points(pts, durs, "septic")
    assert sep.jerk_continuous and sep.jerk_discontinuities() == []
    qs = via_points(pts, durs, "quintic_spline")
    assert qs.jerk_discontinuities() == [0.0, 2.5]
    assert abs(qs.evaluate(0.0).qddd[0, 0]) > 0.1  # the jump at 0 is real
    assert via_points(pts, durs, "septic_spline").jerk_continuous


def test_zero_move_has_continuous_jerk():
    traj = cycloidal([0.3, -0.2], [0.0, 0.0], 1.0)
    assert traj.jerk_continuous and traj.jerk_discontinuities() == []
    np.testing.assert_array_equal(traj.evaluate(np.linspace(-1, 2, 31)).q, [[0.3, -0.2]] * 31)


def test_check_jerk_warns_only_when_needed():
    cyc = thesis_move()
    with pytest.warns(TrajectoryWarning, match=r"discontinuous desired jerk at t = 0, 2 s") as rec:
        msgs = check_jerk(cyc, needs_jerk=True)
    assert len(msgs) == 1 and "\n" not in msgs[0] and "cycloidal" in msgs[0]
    assert len(rec) == 1 and rec[0].filename == __file__  # stacklevel points at the caller
    assert issubclass(TrajectoryWarning, UserWarning)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # any warning would fail the test
        assert check_jerk(cyc, needs_jerk=False) == []
        assert check_jerk(septic([0.0], [1.0], 2.0), needs_jerk=True) == []
        assert check_jerk(via_points([[0.0], [1.0], [0.0]], [1.0, 1.0], "septic_spline"),
                          needs_jerk=True) == []
        # warn=False returns the message without emitting it
        assert len(check_jerk(quintic([0.0], [1.0], 2.0), needs_jerk=True, warn=False)) == 1


# ----------------------------------------------------------------------------------------------
# configs and bad input
# ----------------------------------------------------------------------------------------------

GOOD_P2P = {"profile": "cycloidal", "q0": [0.0, 0.0, 0.0], "delta": [1.0, 0.8, -0.8], "tau": 2.0}
GOOD_VIA = {"profile": "quintic", "points": [[0, 0], [1, 2], [0.5, 1]], "durations": [1.0, 2]}


def _with(base, **changes):
    cfg = dict(base)
    for key, val in changes.items():
        if val is _DROP:
            cfg.pop(key)
        else:
            cfg[key] = val
    return cfg


_DROP = object()

BAD_CONFIGS = [
    ("tau_zero", _with(GOOD_P2P, tau=0.0), "'tau'", "> 0"),
    ("tau_negative", _with(GOOD_P2P, tau=-2), "'tau'", "> 0"),
    ("tau_nan", _with(GOOD_P2P, tau=float("nan")), "'tau'", "finite"),
    ("tau_inf", _with(GOOD_P2P, tau=float("inf")), "'tau'", "finite"),
    ("tau_string", _with(GOOD_P2P, tau="2.0"), "'tau'", "real number"),
    ("tau_bool", _with(GOOD_P2P, tau=True), "'tau'", "real number"),
    ("tau_missing", _with(GOOD_P2P, tau=_DROP), "'tau'", "missing"),
    ("q0_short", _with(GOOD_P2P, q0=[0.0, 0.0]), "'delta'", "must have 2 entries"),
    ("delta_long", _with(GOOD_P2P, delta=[1, 2, 3, 4]), "'delta'", "must have 3 entries"),
    ("delta_nan", _with(GOOD_P2P, delta=[1.0, float("nan"), 0.0]), "'delta[1]'", "finite"),
    ("q0_inf", _with(GOOD_P2P, q0=[0.0, 0.0, float("-inf")]), "'q0[2]'", "finite"),
    ("q0_scalar", _with(GOOD_P2P, q0=0.0), "'q0'", "list of joint values"),
    ("q0_empty", _with(GOOD_P2P, q0=[], delta=[]), "'q0'", "at least one joint"),
    ("delta_text", _with(GOOD_P2P, delta=[1.0, "a", 0.0]), "'delta[1]'", "real number"),
    ("profile_unknown", _with(GOOD_P2P, profile="trapezoidal"), "'profile'", "must be one of"),
    ("profile_not_str", _with(GOOD_P2P, profile=3), "'profile'", "must be one of"),
    ("unknown_key", _with(GOOD_P2P, t_final=3.0), "'t_final'", "unknown key"),
    ("mixed_forms", _with(GOOD_P2P, durations=[1.0]), "'durations'", "cannot be combined"),
    ("points_ragged", _with(GOOD_VIA, points=[[0, 0], [1, 2, 3], [0, 1]]), "'points[1]'",
     "must have 2 entries"),
    ("points_one", _with(GOOD_VIA, points=[[0, 0]], durations=[]), "'points'", "at least 2"),
    ("points_nan", _with(GOOD_VIA, points=[[0, 0], [1, float("nan")], [0, 1]]),
     "'points[1][1]'", "finite"),
    ("durations_short", _with(GOOD_VIA, durations=[1.0]), "'durations'", "must have 2 entries"),
    ("durations_zero", _with(GOOD_VIA, durations=[1.0, 0.0]), "'durations[1]'", "> 0"),
    ("durations_missing", _with(GOOD_VIA, durations=_DROP), "'durations'", "missing"),
    ("spline_p2p_form", _with(GOOD_P2P, profile="septic_spline"), "'points'", "missing"),
]


@pytest.mark.parametrize("name, cfg, field_name, problem", BAD_CONFIGS,
                         ids=[c[0] for c in BAD_CONFIGS])
def test_bad_config_raises_config_error_naming_field(name, cfg, field_name, problem):
    with pytest.raises(ConfigError) as exc:
        from_config(cfg)
    msg = str(exc.value)
    assert field_name in msg and problem in msg, msg
    assert "\n" not in msg


def test_config_not_a_mapping():
    with pytest.raises(ConfigError, match="mapping"):
        from_config([1, 2, 3])


def test_good_configs():
    a = from_config(GOOD_P2P)
    b = thesis_move()
    t = np.linspace(-0.5, 3.0, 301)
    for x, y in zip(_derivs(a.evaluate(t)), _derivs(b.evaluate(t))):
        np.testing.assert_array_equal(x, y)
    # profile defaults to the cycloidal of methods §8
    assert from_config(_with(GOOD_P2P, profile=_DROP)).profile == "cycloidal"
    v = from_config(GOOD_VIA)
    assert v.profile == "quintic" and v.n_segments == 2 and v.duration == 3.0
    np.testing.assert_array_equal(v.evaluate([0.0, 1.0, 3.0]).q, [[0, 0], [1, 2], [0.5, 1]])


@pytest.mark.parametrize("call, field_name", [
    (lambda: cycloidal([0, 0], [1, 1], 0.0), "'tau'"),
    (lambda: quintic([0, 0], [1], 1.0), "'delta'"),
    (lambda: septic(np.zeros((2, 2)), [1, 1], 1.0), "'q0'"),
    (lambda: via_points([[0], [1]], [1.0], "linear"), "'profile'"),
    (lambda: via_points([[0], [1]], [-1.0], "cycloidal"), "'durations[0]'"),
    (lambda: via_points(np.zeros(3), [1.0, 1.0], "cycloidal"), "'points'"),
])
def test_constructors_validate(call, field_name):
    with pytest.raises(ConfigError, match=re.escape(field_name)):
        call()


def test_describe_is_json_and_to_config_round_trips():
    cases = [thesis_move(), septic([0.1], [-0.4], 0.7),
             via_points(SPLINE_PTS, SPLINE_DURS, "cycloidal"),
             via_points(SPLINE_PTS, SPLINE_DURS, "quintic_spline")]
    t = np.linspace(-0.3, 4.0, 500)
    for traj in cases:
        desc = json.loads(json.dumps(traj.describe()))
        assert desc["profile"] == traj.profile and desc["n"] == traj.n
        assert desc["duration"] == traj.duration
        assert desc["jerk_continuous"] == traj.jerk_continuous
        assert desc["jerk_discontinuities"] == traj.jerk_discontinuities()
        assert set(desc["envelope"]) == {"q_min", "q_max", "qd_abs_max", "qdd_abs_max",
                                         "qddd_abs_max"}
        again = from_config(json.loads(json.dumps(traj.to_config())))
        for x, y in zip(_derivs(traj.evaluate(t)), _derivs(again.evaluate(t))):
            np.testing.assert_array_equal(x, y)
    assert set(cases[0].describe()) >= {"q0", "delta", "tau"}
    assert set(cases[2].describe()) >= {"points", "durations"}


# ----------------------------------------------------------------------------------------------
# samples, immutability, the simulator grid
# ----------------------------------------------------------------------------------------------


def test_sample_shapes_are_time_major_and_never_squeezed():
    traj = cycloidal([0.0], [1.0], 1.0)  # N = 1
    s = traj.evaluate(0.25)
    assert s.t.shape == (1,) and all(a.shape == (1, 1) for a in _derivs(s))
    s = thesis_move().evaluate([0.0, 0.5, 1.0, 1.5])
    assert s.t.shape == (4,) and all(a.shape == (4, 3) for a in _derivs(s)) and s.n == 3
    for bad in (np.zeros((2, 2)), [0.0, float("nan")], "abc"):
        with pytest.raises(ConfigError, match="time t"):
            traj.evaluate(bad)


def test_sample_x_is_subsystem_major():
    s = thesis_move().evaluate(np.linspace(0, 2, 7))
    x = s.x
    assert x.shape == (7, 9)
    for i in range(3):
        np.testing.assert_array_equal(x[:, 3 * i], s.q[:, i])
        np.testing.assert_array_equal(x[:, 3 * i + 1], s.qd[:, i])
        np.testing.assert_array_equal(x[:, 3 * i + 2], s.qdd[:, i])


def test_frozen_and_read_only():
    traj = thesis_move()
    with pytest.raises(dataclasses.FrozenInstanceError):
        traj.profile = "quintic"
    with pytest.raises(ValueError):
        traj.points[0, 0] = 1.0
    s = traj.evaluate([0.1, 0.2])
    with pytest.raises(dataclasses.FrozenInstanceError):
        s.q = s.qd
    with pytest.raises(ValueError):
        s.qddd[0, 0] = 0.0


@pytest.mark.parametrize("profile", PROFILES)
def test_sample_grid_equals_evaluate(profile):
    traj = via_points(SPLINE_PTS, SPLINE_DURS, profile)
    dt, n_ticks = 2.5e-4, 14_001  # to t = 3.5 s, past the end (3.0 s)
    grid = sample_grid(traj, dt, n_ticks)
    assert grid.shape == (n_ticks, 4, 2) and grid.dtype == np.float64
    assert grid.flags["C_CONTIGUOUS"]
    s = traj.evaluate(np.arange(n_ticks) * dt)
    for order, arr in enumerate(_derivs(s)):
        np.testing.assert_array_equal(grid[:, order, :], arr)


def test_sample_grid_hits_boundaries_with_right_limits():
    """On t_k = k dt the tick at tau gets the hold (jerk 0), tick 0 the start jerk 4 pi^2 D/tau^3,
    even when k*dt misses tau by rounding (documented boundary snapping)."""
    traj = thesis_move()
    n_end = 1002
    dt = 2.0 / n_end
    assert n_end * dt < 2.0  # this grid misses tau = 2 s by one ulp, from below
    grid = sample_grid(traj, dt, n_end + 1)
    np.testing.assert_allclose(grid[0, 3], 4 * math.pi**2 * np.array([1.0, 0.8, -0.8]) / 8,
                               rtol=4 * EPS)
    np.testing.assert_array_equal(grid[n_end, 3], 0.0)
    np.testing.assert_array_equal(grid[n_end, 0], [1.0, 0.8, -0.8])
    # one ulp below the end is on the boundary; 1e-9 s below is not
    assert np.all(traj.evaluate(np.nextafter(2.0, 0.0)).qddd == 0.0)
    assert traj.evaluate(2.0 - 1e-9).qddd[0, 0] == pytest.approx(4 * math.pi**2 / 8, rel=1e-6)


@pytest.mark.parametrize("dt, n_ticks, field_name", [(0.0, 10, "'dt'"), (-1e-3, 10, "'dt'"),
                                                     (float("nan"), 10, "'dt'"),
                                                     (1e-3, 0, "'n_ticks'"),
                                                     (1e-3, 2.5, "'n_ticks'")])
def test_sample_grid_bad_arguments(dt, n_ticks, field_name):
    with pytest.raises(ConfigError, match=field_name):
        sample_grid(thesis_move(), dt, n_ticks)
