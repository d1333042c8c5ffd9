"""Interval enclosures of model B's jerk rows, their Jacobian and the desired trajectory.

The references are independent of the interval code: the float kernel of model B
(:func:`manipctl.dynamics.modelb.jerk_parts`, compiled from the recursive Newton-Euler closed forms), its
central differences, and the float evaluation of :class:`manipctl.trajectory.Trajectory`.
"""

from __future__ import annotations

import numpy as np
import pytest

from manipctl.decomposition import trajectory_interval as ti
from manipctl.decomposition.interval import _lo_hi, interval_kernel
from manipctl.decomposition.jerk_interval import jerk_interval
from manipctl.description import load_robot
from manipctl.dynamics.integrated import build_model
from manipctl.dynamics.modelb import jerk_parts
from manipctl.errors import ConfigError
from manipctl.trajectory import cycloidal, quintic, septic, via_points

N = 3


@pytest.fixture(scope="module")
def puma():
    model = build_model(load_robot("puma3"))
    return model, jerk_interval(interval_kernel(model))


def f_float(model, Z, U):
    """Jerk rows at kernel-layout points Z (S, 3N + 1) and inputs U (S, N)."""
    rest, B = jerk_parts(model, np.atleast_2d(Z))
    return rest + np.einsum("sij,sj->si", B, np.atleast_2d(U))


def jac_float(model, Z, U):
    """Central differences of the jerk rows by the model-B state components (layout 3 j + order)."""
    Z = np.atleast_2d(Z)
    out = np.empty((Z.shape[0], N, 3 * N))
    for c in range(3 * N):
        j, order = divmod(c, 3)
        col = order * N + j
        h = 1e-6 * np.maximum(1.0, np.abs(Z[:, col]))
        e = np.zeros_like(Z)
        e[:, col] = h
        out[:, :, c] = (f_float(model, Z + e, U) - f_float(model, Z - e, U)) / (2 * h[:, None])
    return out


def bounds(balls):
    lh = np.array([[_lo_hi(x) for x in row] for row in balls]) if isinstance(balls[0], list) else \
        np.array([_lo_hi(x) for x in balls])
    return lh[..., 0], lh[..., 1]


Z0 = np.array([0.1, -0.4, 0.3, 0.5, -0.4, 0.3, 2.0, -3.0, 1.0, 1.0])
U0 = np.array([5.0, -3.0, 2.0])


def test_point_values_match_the_float_kernel(puma):
    model, JI = puma
    ev = JI.evaluate(Z0, Z0, U0, U0)
    lo, hi = bounds(ev["f"])
    f = f_float(model, Z0, U0)[0]
    assert np.all(hi - lo <= 1e-9 * np.abs(f))  # a point gives a tight ball
    np.testing.assert_allclose(0.5 * (lo + hi), f, rtol=1e-11)
    jlo, jhi = bounds(ev["J"])
    Jn = jac_float(model, Z0, U0)[0]
    np.testing.assert_allclose(0.5 * (jlo + jhi), Jn, rtol=1e-7, atol=1e-7 * np.abs(Jn).max())
    mlo, mhi = bounds(ev["dfdm"])
    zp, zm = Z0.copy(), Z0.copy()
    zp[-1] += 1e-5
    zm[-1] -= 1e-5
    dfdm = (f_float(model, zp, U0) - f_float(model, zm, U0))[0] / 2e-5
    np.testing.assert_allclose(0.5 * (mlo + mhi), dfdm, rtol=1e-6)
    # the waist angle enters nothing: its column is zero (up to the outward rounding of 0)
    assert np.all(np.abs(jlo[:, 0]) < 1e-300) and np.all(np.abs(jhi[:, 0]) < 1e-300)


def test_box_enclosures_contain_every_sample(puma):
    model, JI = puma
    rng = np.random.default_rng(3)
    hw = np.array([0.01, 0.01, 0.01, 0.3, 0.3, 0.3, 15.0, 15.0, 15.0, 1.0])
    lo, hi = Z0 - hw, Z0 + hw
    ulo, uhi = U0 - 10, U0 + 10
    ev = JI.evaluate(lo, hi, ulo, uhi)
    flo, fhi = bounds(ev["f"])
    jlo, jhi = bounds(ev["J"])
    Z = lo + (hi - lo) * rng.uniform(size=(400, 10))
    Z[:50] = np.where(rng.uniform(size=(50, 10)) < 0.5, lo, hi)  # corners
    U = ulo + (uhi - ulo) * rng.uniform(size=(400, 3))
    f = f_float(model, Z, U)
    assert np.all(f >= flo) and np.all(f <= fhi)
    J = jac_float(model, Z, U)
    slack = 1e-6 * np.abs(J).max(axis=0)  # the central differences' own error
    assert np.all(J >= jlo - slack) and np.all(J <= jhi + slack)
    # and it is an enclosure of this box, not of everything: narrower than 20x the sampled spread
    spread = J.max(axis=0) - J.min(axis=0)
    assert np.all((jhi - jlo)[spread > 0] <= 20 * spread[spread > 0])
    # the centred form: also an enclosure, and inside the direct one (it is intersected with it)
    clo, chi = bounds(JI.jacobian_centred(lo, hi, ulo, uhi))
    assert np.all(J >= clo - slack) and np.all(J <= chi + slack)
    # (up to the ball form's 30-bit radius: arb stores [lo, hi] as a midpoint and a radius rounded outward,
    # about 1e-9 of the width)
    rad = 1e-8 * (jhi - jlo) + 1e-300
    assert np.all(clo >= jlo - rad) and np.all(chi <= jhi + rad)
    # on a small box it is tighter than the direct form (its overestimation falls with the width squared;
    # measured: median width ratio 1.0 on this box, 0.62 at 1/5 of it, 0.45 at 1/20, deterministic)
    small = 0.05 * hw
    d_lo, d_hi = bounds(JI.evaluate(Z0 - small, Z0 + small, U0, U0)["J"])
    c_lo, c_hi = bounds(JI.jacobian_centred(Z0 - small, Z0 + small, U0, U0))
    live = (d_hi - d_lo) > 0
    assert np.median((c_hi - c_lo)[live] / (d_hi - d_lo)[live]) < 0.5


def test_payload_form_contains_the_payload_range_and_keeps_the_cancellation(puma):
    model, JI = puma
    x = Z0[:-1]
    f_lo, f_hi = bounds(JI.f_over_payload(x, x, U0, 0.0, 2.5))
    ms = np.linspace(0.0, 2.5, 101)
    f = f_float(model, np.c_[np.tile(x, (101, 1)), ms], np.tile(U0, (101, 1)))
    assert np.all(f >= f_lo) and np.all(f <= f_hi)
    spread = f.max(axis=0) - f.min(axis=0)
    # the second-order form on 8 pieces is within 2 % of the exact range (the direct form is 3x wider)
    assert np.all(f_hi - f_lo <= 1.02 * spread)
    d_lo, d_hi = bounds(JI.evaluate(np.r_[x, 0.0], np.r_[x, 2.5], U0, U0, jacobian=False)["f"])
    assert np.all(d_hi - d_lo > 2 * spread)


def test_a_wrong_kernel_is_caught(puma):
    """A deliberately wrong closed form (one inertial coefficient of N off by 1 %) leaves a sample outside."""
    model, JI = puma
    from manipctl.decomposition.jerk_interval import JerkInterval

    bad_N0 = [dict(p) for p in JI.N0]
    e, (a, b) = max(bad_N0[1].items(), key=lambda kv: abs(float(kv[1][0].mid())))
    bad_N0[1][e] = (a * 1.01, b)
    bad = JerkInterval(kernel=JI.kernel, N0=bad_N0, dN0=JI.dN0)
    lo, hi = bounds(bad.evaluate(Z0, Z0, U0, U0, jacobian=False)["f"])
    f = f_float(model, Z0, U0)[0]
    assert not np.all((f >= lo) & (f <= hi))


@pytest.mark.parametrize("make", [
    lambda: cycloidal([0.1, -0.2, 0.3], [1.0, -0.5, 0.8], 2.0),
    lambda: quintic([0.1, -0.2, 0.3], [1.0, -0.5, 0.8], 1.5),
    lambda: septic([0.1, -0.2, 0.3], [1.0, -0.5, 0.8], 1.5),
    lambda: via_points([[0, 0, 0], [0.5, -0.3, 0.2], [1.0, 0.1, -0.4]], [0.7, 0.9], profile="cycloidal"),
], ids=["cycloidal", "quintic", "septic", "via"])
def test_trajectory_enclosures_contain_the_float_trajectory(make):
    traj = make()
    rng = np.random.default_rng(5)
    T = 1e-3 * 7
    t_end = traj.duration + 0.1
    for t in np.arange(0.0, t_end, T):
        for a, b in ti.pieces(traj, float(t), float(t + T)):
            E = ti.enclose(traj, a, b)
            b_in = b - 1e-6 * (b - a)  # the float trajectory snaps times within a few ulps of a knot to it
            ts = np.r_[a, b_in, rng.uniform(a, b_in, 4)]
            ev = traj.evaluate(ts)
            for order, vals in enumerate((ev.q, ev.qd, ev.qdd, ev.qddd)):
                lo, hi = bounds(list(E[order]))
                tol = 1e-12 * (1 + np.abs(vals))
                assert np.all(vals >= lo - tol) and np.all(vals <= hi + tol), (order, a, b)
            # the jerk's derivative: difference quotient of the float jerk inside the piece
            if b - a > 1e-6:
                h = 1e-7
                tm = 0.5 * (a + b)
                d4 = (traj.evaluate(tm + h).qddd - traj.evaluate(tm - h).qddd)[0] / (2 * h)
                lo, hi = bounds(list(E[4]))
                assert np.all(d4 >= lo - 1e-5 * (1 + abs(d4))) and np.all(d4 <= hi + 1e-5 * (1 + abs(d4)))


def test_spline_profiles_are_refused():
    traj = via_points([[0, 0, 0], [0.5, -0.3, 0.2], [1.0, 0.1, -0.4]], [0.7, 0.9], profile="quintic_spline")
    with pytest.raises(ConfigError, match="quintic_spline"):
        ti.pieces(traj, 0.0, 0.001)


def test_interval_tube_contains_the_true_error_dynamics():
    """The proven tube enclosure of a short move at 5 ms: the residual w(t, m) at times between the samples
    and payloads across the range, the Jacobian at states inside the tube and the held feed-forward, and B at
    states inside the tube all lie inside the enclosure (float kernel and central differences as the
    reference)."""
    from manipctl.decomposition.region import region_for_certificate
    from manipctl.design.api import design_for_robot
    from manipctl.design.options import DesignOptions
    from manipctl.design.tube_interval import interval_tube_enclosure

    T, margins, payload = 5e-3, (0.01, 0.3, 15.0), (0.0, 2.5)
    traj = septic([0.0, -0.3, 0.2], [0.4, 0.3, -0.3], 0.3)
    opts = DesignOptions(controller="linear", feedforward=True, feedforward_model="inverse-dynamics",
                         control_period_s=T)
    b = design_for_robot("puma3", opts, traj, payload_range=payload, samples=2000)
    model = b.model
    reg = region_for_certificate(model.robot, traj, margins=margins, payload_range=payload)
    tube = interval_tube_enclosure(model, b.design, traj, reg, margins, control_period=T, segments=4)
    assert tube.rigorous and tube.method == "interval" and tube.stats["covers_all_time"]
    rng = np.random.default_rng(11)
    tk = np.arange(0.0, tube.stats["covers_t"][1] - 0.5 * T, T)
    uff_k = b.design.schedules(tk, traj)["uff"]
    w_seen = np.zeros(N)
    for s in range(tube.n_boxes):
        k = np.flatnonzero((tk >= tube.t_lo[s]) & (tk < tube.t_hi[s]))
        t = tk[k] + rng.uniform(0.0, T, k.size)
        ev = traj.evaluate(t)
        xd = np.stack([ev.q, ev.qd, ev.qdd], axis=2).reshape(len(t), 3 * N)  # model-B layout
        for m in np.linspace(*payload, 5):
            Z = np.c_[ev.q, ev.qd, ev.qdd, np.full(len(t), m)]
            w = f_float(model, Z, uff_k[k]) - ev.qddd
            assert np.all(np.abs(w) <= tube.w[s] * (1 + 1e-9)), s
            w_seen = np.maximum(w_seen, np.abs(w).max(axis=0))
        X = xd + np.tile(margins, N) * rng.uniform(-1, 1, xd.shape)
        m = rng.uniform(*payload, len(t))
        Zt = np.c_[X[:, 0::3], X[:, 1::3], X[:, 2::3], m]
        _, B = jerk_parts(model, Zt)
        assert np.all(B >= tube.B_lo[s][2::3] - 1e-12) and np.all(B <= tube.B_hi[s][2::3] + 1e-12)
        J = jac_float(model, Zt, uff_k[k])
        slack = 1e-6 * np.abs(J).max(axis=0)
        assert np.all(J >= tube.A_lo[s][2::3] - slack) and np.all(J <= tube.A_hi[s][2::3] + slack), s
    assert tube.u_feedback.size == 0  # the feedback voltage never enters J here: nothing is assumed about it
    # the sample-time part of the bound keeps the feed-forward's cancellation: within 5 % of the largest
    # residual at the control samples over a dense payload grid (the payload form is within 2 % of the exact
    # range, test above); the drift between samples is bounded with the Jacobian's enclosure (looser)
    ev = traj.evaluate(tk)
    w_k = np.zeros(N)
    for m in np.linspace(*payload, 21):
        Z = np.c_[ev.q, ev.qd, ev.qdd, np.full(len(tk), m)]
        w_k = np.maximum(w_k, np.abs(f_float(model, Z, uff_k) - ev.qddd).max(axis=0))
    assert np.all(np.asarray(tube.stats["w_start_max"]) <= 1.05 * w_k)
    assert np.all(np.asarray(tube.stats["w_max"]) >= w_seen)
