"""Proven (interval-arithmetic) enclosures of model B: containment, an analytic check, a wrong kernel.

The float kernels carry round-off (H^-1 of a 2 x 2 or 3 x 3 matrix, sums of ~100 terms): their values
may sit a few ulps outside an interval that is exact at a box corner, hence the relative slack
``FLOAT_SLACK`` in the containment checks (the wrong kernel of test (c) is off by O(1)).
"""

from __future__ import annotations

import numpy as np
import pytest

from manipctl.decomposition import decompose, decompose_interval, enclose
from manipctl.decomposition.enclosure import _model_b_points
from manipctl.decomposition.interval import interval_kernel
from manipctl.decomposition.region import OperatingRegion
from manipctl.description import load_robot
from manipctl.dynamics.integrated import build_model

FLOAT_SLACK = 1e-9


def _region(n, q, payload, qd=0.5, qdd=1.0):
    return OperatingRegion(q=np.asarray(q, float), qd=np.tile([-qd, qd], (n, 1)),
                           qdd=np.tile([-qdd, qdd], (n, 1)), payload=payload)


@pytest.fixture(scope="module")
def planar2():
    model = build_model(load_robot("planar2"))
    return model, interval_kernel(model)


@pytest.fixture(scope="module")
def puma3():
    model = build_model(load_robot("puma3"))
    return model, interval_kernel(model)


def _points(be, rng, count=40):
    lo, hi = be.z_lo, be.z_hi
    pts = lo + (hi - lo) * rng.random((count, lo.size))
    bits = rng.integers(0, 2, size=(2 * lo.size, lo.size))
    corners = np.where(bits == 1, hi, lo)
    return np.vstack([pts, corners, lo, hi])


def _check_containment(model, enc, seed=0):
    """Every float-kernel value (compiled batch and matrices_b) at points of every box lies in it."""
    rng = np.random.default_rng(seed)
    n = model.n
    bad = 0
    for be in enc.boxes:
        Z = _points(be, rng)
        A, B, c, Hinv = _model_b_points(model, Z)
        for k, z in enumerate(Z):
            ok = be.contains(z, A[k], B[k], c[k], Hinv[k], slack=FLOAT_SLACK)
            mb = model.matrices_b(model.stack_state(z[:n], z[n:2 * n], z[2 * n:3 * n]), float(z[3 * n]))
            Hi = mb.B_theta / model.motors.K_u[None, :]
            ok = ok and be.contains(z, mb.A, mb.B, mb.c, Hi, slack=FLOAT_SLACK)
            bad += not ok
    return bad


@pytest.mark.parametrize("name", ["planar2", "puma3"])
def test_float_kernels_inside_every_box(name, request):
    model, kernel = request.getfixturevalue(name)
    if name == "planar2":
        region = _region(2, [[0.1, 0.4], [0.6, 1.0]], (0.0, 1.5))
    else:
        region = _region(3, [[0.0, 0.3], [0.2, 0.4], [-0.5, -0.3]], (0.0, 2.5))
    enc = enclose(model, region, kernel=kernel, max_boxes=4 if name == "planar2" else 2, samples=300, seed=1)
    assert enc.rigorous and enc.method == "interval" and 1 <= enc.n_boxes <= 4
    lo, hi = region.lower, region.upper
    assert np.allclose(np.min([b.z_lo for b in enc.boxes], axis=0), lo)
    assert np.allclose(np.max([b.z_hi for b in enc.boxes], axis=0), hi)
    assert _check_containment(model, enc, seed=2) == 0
    for key in ("n_boxes", "rel_tol", "hull_overestimation_max", "time_s", "converged"):
        assert key in enc.stats


def _planar_abc(robot, payload):
    """a, b, c of M11 = a + 2 b cos q2, M12 = c + b cos q2, M22 = c from the link data (thin rods)."""
    j1, j2 = robot.joints
    l1, l2 = j1.dh.a, j2.dh.a
    lc1, lc2 = np.linalg.norm(j1.link.com), np.linalg.norm(j2.link.com)
    I1, I2 = np.asarray(j1.link.inertia)[2, 2], np.asarray(j2.link.inertia)[2, 2]
    m1, m2 = j1.link.mass, j2.link.mass
    assert np.allclose(robot.payload.com, 0.0)  # the payload sits at the tip, frame-2 origin
    a = I1 + I2 + m1 * lc1**2 + m2 * (l1**2 + lc2**2) + payload * (l1**2 + l2**2)
    b = m2 * l1 * lc2 + payload * l1 * l2
    c = I2 + m2 * lc2**2 + payload * l2**2
    return a, b, c


def test_planar2_matches_analytic_inverse_inertia(planar2):
    model, kernel = planar2
    robot = model.robot
    payload = 1.0
    q2 = (0.8, 1.1)
    region = _region(2, [[0.1, 0.3], list(q2)], (payload, payload), qd=0.2, qdd=0.5)
    enc = enclose(model, region, kernel=kernel, max_boxes=8, samples=200, seed=0)
    hull = enc.hull()
    a, b, c = _planar_abc(robot, payload)
    Jr = model.motors.J_r
    u = np.cos(np.linspace(*q2, 20001))  # cos q2 is monotone on [0.8, 1.1]: the ends give the range
    H11, H12, H22 = a + 2 * b * u + Jr[0], c + b * u, c + Jr[1]
    det = H11 * H22 - H12**2
    exact = {(0, 0): H22 / det, (0, 1): -H12 / det, (1, 1): H11 / det}
    factor = 1.25
    for (i, j), v in exact.items():
        lo, hi = hull.Hinv_lo[i, j], hull.Hinv_hi[i, j]
        assert lo <= v.min() and hi >= v.max(), (i, j)
        assert hi - lo <= factor * (v.max() - v.min()), (i, j, hi - lo, v.max() - v.min())
    for i in range(2):
        bi = exact[(i, i)] * model.motors.K_u[i]
        lo, hi = hull.B_lo[3 * i + 2, i], hull.B_hi[3 * i + 2, i]
        assert lo <= bi.min() and hi >= bi.max()
        assert hi - lo <= factor * (bi.max() - bi.min())


def test_wrong_kernel_is_caught(planar2):
    model, _ = planar2
    kernel = interval_kernel(model)
    # drop one term of one formula: the back-emf / friction constant R_L B_r + K_E of Psi_1's (1, 1) entry
    zero = (0,) * (4 * model.n)
    polys, dpolys = kernel.polys["X1"][(0,) * (2 * model.n)]
    assert zero in polys[0][0]
    del polys[0][0][zero]
    region = _region(2, [[0.1, 0.4], [0.6, 1.0]], (0.0, 1.5))
    enc = enclose(model, region, kernel=kernel, max_boxes=2, samples=100, seed=1)
    assert _check_containment(model, enc, seed=3) > 0


def test_decompose_interval_contains_sampled_extremes(planar2):
    model, kernel = planar2
    region = _region(2, [[0.1, 0.4], [0.6, 1.0]], (0.0, 1.5))
    dec = decompose_interval(model, region, kernel=kernel, max_boxes=6, samples=300, seed=0,
                             reference_samples=200, matching_points=10)
    ref = decompose(model, region, samples=2000, inflation=0.0, seed=4, polish=True)
    assert dec.rigorous and dec.bounds_method == "interval" and dec.enclosure is not None
    assert not ref.rigorous and ref.bounds_method == "sampled"
    for f in ("a", "a_inter", "b", "b_inter", "gamma", "ratio_a", "ratio_b", "ratio_gamma"):
        I, J = getattr(dec, f), getattr(ref, f)
        tol = FLOAT_SLACK * np.maximum(np.abs(J.lo), np.abs(J.hi))
        assert np.all(I.lo <= J.lo + tol) and np.all(I.hi >= J.hi - tol), f
    # h_ratio uses each decomposition's own midpoints: check it against the true values with dec's
    n, ii = model.n, np.arange(model.n)
    rbar, bbar, abar = dec.ratio_a.mid, dec.b.mid, dec.a.mid
    A, B, c, _ = _model_b_points(model, region.sample(np.random.default_rng(5), 400))
    Aii = np.stack([np.zeros((400, n)), A[:, 2::3, 1::3][:, ii, ii], A[:, 2::3, 2::3][:, ii, ii]], axis=2)
    bd = B[:, 2::3, :][:, ii, ii]
    h = (Aii - abar - (bd - bbar)[:, :, None] * rbar) / bbar[:, None]
    assert np.all(dec.h_ratio.contains(h) | np.isclose(h, dec.h_ratio.lo, rtol=1e-9, atol=1e-12)
                  | np.isclose(h, dec.h_ratio.hi, rtol=1e-9, atol=1e-12))
    d = dec.to_dict()
    assert d["bounds_label"] == "proven" and d["rigorous"] is True
    assert ref.to_dict()["bounds_label"] == "estimate"


def test_poly_matrix_product_equals_the_term_by_term_sum(puma3):
    """A PolyMatrix is evaluated as one product of its coefficient matrices with the monomial vector; each entry
    encloses what the term-by-term sum encloses, with a radius equal to it up to flint's rounding (measured:
    within 1e-7 relative on puma3), and an all-zero matrix is zero."""
    from manipctl.decomposition.interval import PolyMatrix

    model, kernel = puma3
    lo = np.r_[-0.1, -0.1, -0.9, -1.5, -1.2, -1.2, -2.3, -1.8, -1.8, 0.0]
    hi = np.r_[0.2, 0.1, -0.6, -1.0, -0.9, -1.0, -2.0, -1.5, -1.6, 2.5]
    gens, m = kernel._gens(lo, hi)
    mats = [kernel.polys["Mcs"], *kernel.polys["dMcs"].values(), kernel.polys["RLG"][0]]
    mats += [pm for name in ("X1", "X2p") for pm, _ in kernel.polys[name].values()]
    checked = 0
    for pm in mats:
        S0, S1 = kernel.pair_mats(pm, gens, {})
        rows, cols = pm.shape
        assert (S0.nrows(), S0.ncols()) == (rows, cols)
        for i in range(rows):
            for j in range(cols):
                for got, ref in zip((S0[i, j], S1[i, j]), kernel.eval_pair(pm[i][j], gens, {})):
                    assert got.overlaps(ref)
                    assert abs(float(got.rad()) - float(ref.rad())) <= 1e-6 * float(ref.rad()) + 1e-300
                    assert abs(float(got.mid()) - float(ref.mid())) <= 1e-6 * float(ref.rad()) + 1e-300
                    checked += 1
    assert checked >= 300  # 348 intervals on puma3
    Z0, Z1 = kernel.pair_mats(PolyMatrix([[{}, {}], [{}, {}]]), gens, {})
    assert all(Z0[i, j].is_zero() and Z1[i, j].is_zero() for i in range(2) for j in range(2))
