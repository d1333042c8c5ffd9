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
