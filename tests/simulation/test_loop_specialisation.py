"""The compiled loop is specialised to what a run needs: ``engine.closed_loop`` passes ``None`` for model B
(a model-A plant) and for the nominal-model terms (a law that is not model-based), and numba compiles that
specialisation without the code behind them. These tests check the arguments each kind of run gets, and that
the specialisation with the model-based laws' code runs a robust law to the same bits as the lean one."""

from __future__ import annotations

import numpy as np
from numba import types

from manipctl.design import design_for_robot
from manipctl.simulation import Scenario, engine, simulate
from manipctl.simulation.metrics import new_accumulator
from manipctl.simulation.records import OutputRecord

MODEL_B, MODEL_LAW = 2, 7  # positions of the two markers in _closed_loop's arguments


def _markers_used(run) -> set[tuple[str, str]]:
    """The (model_b, model_law) argument types ``run`` calls _closed_loop with."""
    seen = []
    orig = engine._closed_loop

    class Spy:
        def __call__(self, *args):
            seen.append((args[MODEL_B], args[MODEL_LAW]))
            return orig(*args)

    engine._closed_loop = Spy()
    try:
        run()
    finally:
        engine._closed_loop = orig
    return {(type(b).__name__, type(m).__name__) for b, m in seen}


def test_each_run_gets_the_specialisation_it_needs(puma3, puma_design):
    a = _markers_used(lambda: simulate(puma3, puma_design, Scenario(payload=1.0, duration=0.05)))
    assert a == {("NoneType", "NoneType")}
    b = _markers_used(lambda: simulate(puma3, puma_design, Scenario(payload=1.0, duration=0.05, perturbation=0.5)))
    assert b == {("int", "NoneType")}
    pd = design_for_robot("puma3", "pd-gravity", samples=200, polish=False)
    law = _markers_used(lambda: simulate(pd.model, pd.design, Scenario(payload=1.0, duration=0.05)))
    assert law == {("NoneType", "int")}
    # and the lean one is compiled with None-typed markers (numba's dead-branch pruning keys on that type)
    assert any(sig[MODEL_B] == types.none and sig[MODEL_LAW] == types.none for sig in engine._closed_loop.signatures)


def test_the_model_law_specialisation_runs_a_robust_law_to_the_same_bits(puma3, puma_design):
    """The model-law code is skipped at run time for other laws (its kind test): forcing that specialisation
    on a linear-law run changes nothing, bit for bit (the lean one only leaves the skipped code out)."""
    sc = Scenario(payload=4.0, duration=0.5, noise_q=1e-4, seed=3, delay=True, payload_change=(0.2, 9.0))
    prep = engine.prepare_run(puma3, puma_design, sc)
    n = puma3.n
    outs = []
    for model_law in (None, int(prep.control.kind)):
        rs = prep.resolved
        out = OutputRecord(True, np.zeros((rs.n_samples, len(engine.LOG_VARS), n)), np.zeros((max(rs.n_coord, 1), n)),
                           new_accumulator(n), np.zeros(4, dtype=np.int64), np.zeros(1))
        dyn, plant, sensors, limits, schedule, control = prep.kernel_args()
        engine._closed_loop(dyn, plant, None, sensors, limits, schedule, control, model_law, out)
        outs.append(out)
    lean, full = outs
    assert lean.status[0] == 0 and lean.status[3] == prep.resolved.n_samples
    np.testing.assert_array_equal(lean.log, full.log)
    np.testing.assert_array_equal(lean.acc, full.acc)
    np.testing.assert_array_equal(lean.status, full.status)
