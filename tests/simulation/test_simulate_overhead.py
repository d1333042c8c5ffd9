"""The Python around the compiled loop: memos of the run-invariant inputs and of the descriptions.

Every memo must be invisible: a memoised run gives the same bits as one computed from scratch, every
call hands out fresh objects (changing them reaches nothing else), and the memos never keep a design
alive. No timing here (benchmarks/run.py measures it).
"""

from __future__ import annotations

import gc
import json
import pickle
import weakref
from dataclasses import replace

import numpy as np
import pytest

from manipctl.design import design
from manipctl.design.types import ControllerDesign
from manipctl.dynamics.params import rigid_body_params
from manipctl.errors import ConfigError
from manipctl.serialization import plain
from manipctl.simulation import Scenario, runcache, simulate
from manipctl.simulation.engine import LOG_VARS, prepare_run
from manipctl.trajectory import Trajectory, cycloidal, thesis_move

TUNED = {"bounds": "ratio", "error_scaling": 100.0, "boundary_layer": "sampled"}
#: Short runs: the memo logic does not depend on the length.
SC = Scenario(payload=10.0, duration=0.3, step=1e-3, control_period=1e-3)
VARS = LOG_VARS + ("q_d", "qd_d", "qdd_d", "qddd_d", "e_q", "e_qd", "e_qdd", "coord")


@pytest.fixture(scope="module")
def designs(puma3_decomposition):
    model, dec, traj = puma3_decomposition
    return model, traj, {c: design(dec, c, traj, **TUNED) for c in ("local", "hier1", "centralized")}


def _same_run(a, b) -> None:
    """Two SimResults with the same bits in every variable and the same attributes."""
    assert a.status == b.status and a.message == b.message
    for v in VARS:
        assert a[v].dtype == b[v].dtype and a[v].shape == b[v].shape, v
        assert a[v].tobytes() == b[v].tobytes(), v
    assert a.dataset.attrs == b.dataset.attrs
    assert a.design == b.design and a.robot == b.robot and a.scenario == b.scenario


def _fresh_arrays(model, d, sc, traj):
    """xd and controller arrays computed without the memo (explicit inputs bypass it)."""
    rs = sc.resolve(model.robot, d.control_period_s, d.coordinator_period_s)
    ca = d.controller_arrays(rs.sample_times, rs.coordinator_times, traj)
    ref = prepare_run(model, d, sc, traj, controller_arrays=ca, resolved=rs)
    return ref


@pytest.mark.parametrize("kind", ["local", "hier1", "centralized"])
def test_memoised_runs_equal_fresh_runs_bit_for_bit(designs, kind):
    model, traj, ds = designs
    d = ds[kind]
    runcache.clear()
    first = simulate(model, d, SC, traj)  # computes and memoises
    again = simulate(model, d, SC, traj)  # from the memo
    # an equal but distinct trajectory object shares the entry (keyed by value)
    twin = Trajectory(profile=traj.profile, points=traj.points, durations=traj.durations, deltas=traj.deltas,
                      form=traj.form)
    assert twin is not traj
    other = simulate(model, d, SC, twin)
    _same_run(first, again)
    _same_run(first, other)
    # the prepared inputs equal the ones computed without the memo
    prep = prepare_run(model, d, SC, traj)
    ref = _fresh_arrays(model, d, SC, traj)
    np.testing.assert_array_equal(prep.xd, ref.xd)
    _same_inputs(prep.kernel_args(), ref.kernel_args())


def _same_inputs(a, b):
    """The kernel inputs ``a`` and ``b`` (records, nested tuples, arrays, scalars) are the same, bit for bit."""
    if isinstance(a, np.ndarray):
        assert a.dtype == b.dtype and a.shape == b.shape and a.tobytes() == b.tobytes()
    elif isinstance(a, tuple):
        assert type(a) is type(b) and len(a) == len(b)
        for x, y in zip(a, b):
            _same_inputs(x, y)
    elif callable(a):
        assert a is b
    else:
        assert type(a) is type(b) and a == b


def test_memo_hands_out_copies(designs):
    model, traj, ds = designs
    d = ds["local"]
    runcache.clear()
    ref = _fresh_arrays(model, d, SC, traj)
    p0 = prepare_run(model, d, SC, traj)  # computes and memoises
    p1 = prepare_run(model, d, SC, traj)  # from the memo
    # scribble over everything the callers can reach
    p0.xd[...] = 321.0
    p0.ca.r0[...] = 5.0
    p1.xd[...] = 123.0
    for name in ("r0", "uff", "r0c", "Gc", "Gx", "Bu", "eps_c", "layer_gain_c"):
        arr = getattr(p1.ca, name)
        if arr.flags.writeable:
            arr[...] = -7.0
    p2 = prepare_run(model, d, SC, traj)
    np.testing.assert_array_equal(p2.xd, ref.xd)
    for name in ("r0", "uff", "r0c", "K", "G", "eps", "Gc", "Gx", "Bu", "eps_c", "layer_gain_c"):
        np.testing.assert_array_equal(getattr(p2.ca, name), getattr(ref.ca, name), err_msg=name)
        # writability as without the memo: the design's read-only arrays stay the design's own
        assert getattr(p2.ca, name).flags.writeable == getattr(ref.ca, name).flags.writeable, name
    assert p2.xd.flags.writeable and p2.xd.flags.c_contiguous


def test_grids_and_designs_get_their_own_entries(designs):
    model, traj, ds = designs
    runcache.clear()
    for sc in (SC, SC.with_(step=5e-4), SC.with_(control_period=2e-3), SC.with_(duration=0.2),
               SC.with_(coordinator_period=0.02)):
        for d in (ds["local"], ds["hier1"]):
            prep = prepare_run(model, d, sc, traj)
            ref = _fresh_arrays(model, d, sc, traj)
            np.testing.assert_array_equal(prep.xd, ref.xd)
            np.testing.assert_array_equal(prep.ca.r0, ref.ca.r0)
            np.testing.assert_array_equal(prep.ca.uff, ref.ca.uff)
            np.testing.assert_array_equal(prep.ca.r0c, ref.ca.r0c)
    assert len(runcache._ENTRIES) <= runcache.MAX_ENTRIES
    # another trajectory of the same grid is another entry, even if only its start point differs
    prepare_run(model, ds["local"], SC, traj)
    for move in (cycloidal([0.0, 0.0, 0.0], [0.5, -0.3, 0.2], 0.25),
                 cycloidal([0.1, 0.0, 0.0], [1.0, 0.8, -0.8], 2.0)):
        prep = prepare_run(model, ds["local"], SC, move)
        ref = _fresh_arrays(model, ds["local"], SC, move)
        np.testing.assert_array_equal(prep.xd, ref.xd)
        np.testing.assert_array_equal(prep.ca.r0, ref.ca.r0)


def test_memo_does_not_keep_designs_alive(designs):
    model, traj, ds = designs
    d = replace(ds["local"])  # a new design object with the same content
    runcache.clear()
    simulate(model, d, SC, traj)
    assert any(e[0]() is d for e in runcache._ENTRIES)
    ref = weakref.ref(d)
    del d
    gc.collect()
    assert ref() is None
    # a dead entry never matches, and it is dropped when a new one is stored
    simulate(model, ds["local"], SC, traj)
    assert all(e[0]() is not None for e in runcache._ENTRIES)


def test_other_designs_are_not_memoised(puma3_decomposition):
    """A DesignLike that is not a frozen ControllerDesign is asked for its arrays on every run."""
    import importlib

    S = importlib.import_module("simulation_support")
    model, _, traj = puma3_decomposition
    calls = []

    class Counting(S.LinearDesign):
        def controller_arrays(self, sample_times, coordinator_times, trajectory):
            calls.append(len(sample_times))
            return super().controller_arrays(sample_times, coordinator_times, trajectory)

    lin = S.linear_design_for(model, traj, n_points=200)
    d = Counting(K_blocks=lin.K_blocks)
    a = simulate(model, d, SC, traj)
    b = simulate(model, d, SC, traj)
    assert calls == [301, 301]
    _same_run(a, b)


def test_rigid_params_memo(designs):
    model, _, _ = designs
    runcache.clear()
    p = runcache.rigid_params(model.robot, 10.0)
    assert runcache.rigid_params(model.robot, 10.0) is p
    ref = rigid_body_params(model.robot, 10.0)
    for f in ("dh", "mass", "first_moment", "inertia_origin", "gravity"):
        assert getattr(p, f).tobytes() == getattr(ref, f).tobytes()
        assert not getattr(p, f).flags.writeable  # frozen: safe to share
    q = runcache.rigid_params(model.robot, 2.5)
    assert q is not p and q.mass[-1] != p.mass[-1]
    with pytest.raises(ConfigError):
        runcache.rigid_params(model.robot, -1.0)


# ----------------------------------------------------------------------------------------------
# to_dict / describe memos
def _reference_jsonable(v):
    """The element-wise conversion that ControllerDesign descriptions are defined by."""
    if isinstance(v, np.ndarray):
        return [_reference_jsonable(x) for x in v.tolist()] if v.ndim else _reference_jsonable(float(v))
    if isinstance(v, (list, tuple)):
        return [_reference_jsonable(x) for x in v]
    if isinstance(v, dict):
        return {k: _reference_jsonable(x) for k, x in v.items()}
    if isinstance(v, (np.floating, float)):
        f = float(v)
        return f if np.isfinite(f) else (None if np.isnan(f) else ("inf" if f > 0 else "-inf"))
    if isinstance(v, np.integer):
        return int(v)
    if isinstance(v, np.bool_):
        return bool(v)
    return v


def test_the_design_view_fast_path_matches_the_elementwise_conversion():
    rng = np.random.default_rng(3)
    cases = [rng.normal(size=(3, 4)), rng.normal(size=5).astype(np.float32), np.arange(6).reshape(2, 3),
             np.arange(4, dtype=np.uint8), rng.random(4) > 0.5, np.array([1.0, np.nan, np.inf, -np.inf, -0.0]),
             np.array([[1.0, 2.0], [np.nan, 3.0]]), np.array(2.5), np.array(7), np.zeros((0, 3)),
             np.array([1 + 2j, 3 - 1j]), {"a": [np.float64(1.5), (np.int64(2), np.bool_(True))]}]
    for c in cases:
        got, want = plain(c, nonfinite="null", str_keys=False), _reference_jsonable(c)
        assert pickle.dumps(got) == pickle.dumps(want), c  # same values and the same Python types


def test_design_to_dict_memo(designs):
    _, _, ds = designs
    for d in ds.values():
        fresh = ControllerDesign._describe(d)
        a, b = d.to_dict(), d.to_dict()
        assert a is not b and a == fresh and b == fresh
        assert json.dumps(a, sort_keys=True) == json.dumps(fresh, sort_keys=True)
        # changing a returned dict (deep inside) reaches nothing else
        a["options"]["controller"] = "changed"
        a["subsystems"][0]["K"][0] = 1e9
        a["decomposition"]["b_min"][0] = -1.0
        assert d.to_dict() == fresh
        # the design's mutable mappings are part of the memo's key
        d.extra["note"] = [1, 2]
        assert d.to_dict()["note"] == [1, 2] and d.to_dict() == ControllerDesign._describe(d)
        del d.extra["note"]
        before = d.decomposition_summary.get("b_min")
        d.decomposition_summary["b_min"] = [0.0]
        assert d.to_dict()["decomposition"]["b_min"] == [0.0]
        d.decomposition_summary["b_min"] = before
        assert d.to_dict() == fresh


def test_trajectory_memos():
    t = thesis_move()
    assert thesis_move() is t and thesis_move(3, "cycloidal") is t and thesis_move(profile="quintic") is not t
    for bad in (3.0, True, 2):
        with pytest.raises(ConfigError):
            thesis_move(bad)
    with pytest.raises(ConfigError):
        thesis_move(3, "bogus")
    fresh = Trajectory._describe(t)
    a, b = t.describe(), t.describe()
    assert a is not b and a == fresh and b == fresh
    a["envelope"]["q_max"][0] = 99.0
    a["profile"] = "x"
    assert t.describe() == fresh


def test_the_batch_path_imports_neither_xarray_nor_the_spline_code():
    """A batch (a campaign's worker, ``simulate_batch``) builds no Dataset and no spline: importing the
    simulator leaves xarray (with pandas) and scipy.interpolate unimported (a Dask worker imports it in
    about a third of the time); a spline move imports scipy.interpolate when it is made."""
    import subprocess
    import sys

    code = """
import sys
import manipctl.simulation.batch, manipctl.trajectory
before = sorted(m for m in ("xarray", "pandas", "scipy.interpolate") if m in sys.modules)
from manipctl.trajectory import Trajectory
t = Trajectory(profile="septic_spline", points=[[0.0, 0.0], [0.3, -0.2], [0.5, 0.1]], durations=[1.0, 1.0])
print(before, "scipy.interpolate" in sys.modules, float(t.envelope()["q_max"][0]) >= 0.5)
"""
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[] True True", out


def test_the_collector_pause_restores_the_callers_setting(designs):
    """gcpause.paused: off inside, the caller's setting after (on stays on, off stays off), also when the
    block raises; a batch leaves it as it found it."""
    import gc

    from manipctl.simulation.gcpause import paused

    assert gc.isenabled()
    with paused():
        assert not gc.isenabled()
    assert gc.isenabled()
    with pytest.raises(RuntimeError), paused():
        raise RuntimeError("boom")
    assert gc.isenabled()
    gc.disable()
    try:
        with paused():
            assert not gc.isenabled()
        assert not gc.isenabled()
    finally:
        gc.enable()
    from manipctl.simulation import simulate_batch

    model, traj, ds = designs
    rows = simulate_batch(model, ds["local"], [SC, SC.with_(payload=5.0)], traj)
    assert gc.isenabled() and [r["status"] for r in rows] == ["ok", "ok"]
