"""The simulator's compiled loop and model B's batch take every arm's geometry in one 3-D form
(:func:`manipctl.dynamics.recursive.geometry_array`): one compiled loop for D-H and URDF arms (a URDF arm's
second specialisation of the loop cost about 80 s of compiling on a fresh machine)."""

from __future__ import annotations

import numpy as np


def test_the_compiled_loop_takes_one_geometry_form(puma3, puma_design):
    """After a D-H arm's run, every specialisation of the closed loop (and of model B's batch) has a 3-D
    geometry argument: a URDF arm (placement table, 3-D too) reuses it instead of compiling its own."""
    from manipctl.dynamics.modelb import _batch_range, coefficients_batch
    from manipctl.simulation import Scenario, simulate
    from manipctl.simulation.engine import _closed_loop
    from manipctl.simulation.records import PlantRecord

    simulate(puma3, puma_design, Scenario(payload=1.0, duration=0.01))
    coefficients_batch(puma3, np.zeros((1, 3 * puma3.n + 1)))
    assert _closed_loop.signatures and all(sig[1].types[PlantRecord._fields.index("geometry")].ndim == 3
                                            for sig in _closed_loop.signatures)
    assert _batch_range.signatures and all(sig[2].ndim == 3 for sig in _batch_range.signatures)
