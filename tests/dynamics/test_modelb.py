"""The compiled model-B coefficient kernel equals the numpy reference (IntegratedModel.matrices_b)."""

from __future__ import annotations

import numpy as np
import pytest

from manipctl.description import load_robot
from manipctl.dynamics.integrated import build_model
from manipctl.dynamics.modelb import coefficients_batch


@pytest.mark.parametrize("name", ["puma3", "puma560", "planar2"])
@pytest.mark.parametrize("count", [7, 300])  # serial and parallel paths
def test_batch_equals_numpy_reference(name, count):
    model = build_model(load_robot(name))
    n = model.n
    rng = np.random.default_rng(3)
    Z = np.column_stack([rng.uniform(-2, 2, (count, 3 * n)), rng.uniform(0, 20, count)])
    A3, B, g = coefficients_batch(model, Z)
    for s in range(0, count, max(1, count // 20)):
        mb = model.matrices_b(model.stack_state(Z[s, :n], Z[s, n:2 * n], Z[s, 2 * n:3 * n]), Z[s, -1])
        np.testing.assert_allclose(A3[s, :, :, 1], mb.Psi1, rtol=1e-11, atol=1e-9 * np.abs(mb.Psi1).max())
        np.testing.assert_allclose(A3[s, :, :, 2], mb.Psi2, rtol=1e-11, atol=1e-9 * np.abs(mb.Psi2).max())
        np.testing.assert_allclose(B[s], mb.B_theta, rtol=1e-11, atol=1e-12 * np.abs(mb.B_theta).max())
        np.testing.assert_allclose(g[s], mb.gamma, rtol=1e-11, atol=1e-9 * max(1.0, np.abs(mb.gamma).max()))
        assert np.all(A3[s, :, :, 0] == 0.0)


@pytest.mark.parametrize("name", ["puma3", "ur5"])
def test_batch_and_the_simulators_model_b_are_one_kernel(name):
    """The decomposition's batch and the simulator's factorised model B (plant.rhs_b_factorised) run the same
    compiled kernel: at the same point the coefficients are the same bits."""
    from manipctl.dynamics.modelb import model_b_matrices
    from manipctl.dynamics.motor_table import motor_table
    from manipctl.dynamics.recursive import geometry_array
    from manipctl.simulation import plant

    assert plant.model_b_matrices is model_b_matrices
    model = build_model(load_robot(name))
    n = model.n
    rng = np.random.default_rng(11)
    Z = np.column_stack([rng.uniform(-2, 2, (5, 3 * n)), rng.uniform(0, 5, 5)])
    A3, B, g = coefficients_batch(model, Z)
    mot = motor_table(model.motors)
    for s in range(5):
        p = model.params(Z[s, -1])
        out = [np.empty((n, n)) for _ in range(4)] + [np.empty(n)]
        ws = (np.empty((8, n, n)), np.empty((2, n, n * (n + 1) // 2)), np.empty((8, n)))
        none = np.empty(0)
        assert model_b_matrices(geometry_array(p.dh), p.mass, p.first_moment, p.inertia_origin, p.gravity, mot,
                                Z[s, :n].copy(), Z[s, n:2 * n].copy(), Z[s, 2 * n:3 * n].copy(), False, none, none,
                                *out, *ws)
        assert np.array_equal(A3[s, :, :, 1], out[1]) and np.array_equal(A3[s, :, :, 2], out[2])
        assert np.array_equal(B[s], out[3]) and np.array_equal(g[s], out[4]) and not out[0].any()
