"""The 3-D geometry form (:func:`manipctl.dynamics.recursive.geometry_array`): a D-H table carried as
(N, 1, 4) gives every kernel the same bits as the (N, 4) table, a placement table is unchanged, and the
simulator's compiled loop and model B's batch take every arm's geometry in that one form (one compiled
loop for D-H and URDF arms: the URDF arms' second specialisation cost about 80 s of compiling)."""

from __future__ import annotations

import numpy as np
import pytest

from manipctl.description import load_robot
from manipctl.dynamics import recursive as rec
from manipctl.dynamics.params import rigid_body_params


def test_geometry_array_forms():
    p = rigid_body_params(load_robot("puma3"), 1.0)
    g = rec.geometry_array(p.dh)
    assert g.shape == (3, 1, 4) and g.flags.c_contiguous and np.array_equal(g[:, 0, :], p.dh)
    assert rec.is_dh_table(p.dh) and rec.is_dh_table(g)
    pl = rigid_body_params(load_robot("ur5"), 0.0).dh
    assert pl.ndim == 3 and not rec.is_dh_table(pl)
    assert np.array_equal(rec.geometry_array(pl), pl) and rec.geometry_array(pl).shape == pl.shape


@pytest.mark.parametrize("robot", ["puma3", "puma560"])
def test_every_kernel_gives_the_same_bits_for_both_dh_forms(robot, rng):
    p = rigid_body_params(load_robot(robot), 1.5)
    n = p.n
    dh2 = np.ascontiguousarray(p.dh)
    dh3 = rec.geometry_array(dh2)
    rest = (p.mass, p.first_moment, p.inertia_origin, p.gravity)
    q, qd, qdd, dq, dqd, dqdd = (rng.uniform(-1.5, 1.5, n) for _ in range(6))

    def both(call, shapes):
        out = []
        for dh in (dh2, dh3):
            bufs = [np.full(s, np.nan) for s in shapes]
            call(dh, *bufs)
            out.append(bufs)
        return out

    nc = n * (n + 1) // 2
    cases = {
        "dynamics_terms": (lambda dh, M, b: rec.dynamics_terms(dh, *rest, q, qd, M, b), [(n, n), (n,)]),
        "rnea": (lambda dh, t: rec.rnea_kernel(dh, *rest, q, qd, qdd, True, t), [(n,)]),
        "crba": (lambda dh, M: rec.crba_kernel(dh, *rest[:3], q, M), [(n, n)]),
        "rnea_directional": (lambda dh, t, dt: rec.rnea_directional_kernel(dh, *rest, q, qd, qdd, dq, dqd, dqdd,
                                                                            True, t, dt), [(n,), (n,)]),
        "coriolis_factor": (lambda dh, D: rec._coriolis_factor_kernel(dh, *rest, q, D), [(n, nc)]),
        "coriolis_factor_dot": (lambda dh, D: rec._coriolis_factor_dot_kernel(dh, *rest, q, qd, D), [(n, nc)]),
        "mass_matrix_dot": (lambda dh, M: rec._mass_matrix_dot_kernel(dh, *rest, q, qd, M), [(n, n)]),
        "gravity_jacobian": (lambda dh, G: rec._gravity_jacobian_kernel(dh, *rest, q, G), [(n, n)]),
    }
    for name, (call, shapes) in cases.items():
        a, b = both(call, shapes)
        for x, y in zip(a, b):
            assert np.isfinite(x).all(), name
            assert np.array_equal(x, y), name  # bit for bit: the same D-H code on the same numbers
