"""The lazily assembled SimResult is the eagerly assembled one: same Dataset, same arrays, same behaviour.

The reference below is the eager assembly ``build_result`` used to do (kept here, verbatim in substance,
as the definition of the layout).
"""

from __future__ import annotations

import copy
import dataclasses
import json
import math
import pickle
import threading

import numpy as np
import pytest
import xarray as xr

from manipctl.simulation.result import VARIABLE_UNITS, SimResult, _json_attr, build_result
from manipctl.simulation import Scenario, simulate

LOG_NAMES = ("q", "qd", "qdd", "i_a", "q_meas", "qd_meas", "qdd_meas", "u", "u_cmd", "outside_layer", "saturated")


def _eager_dataset(*, status, message, diverged_at, cause_code, times, joints, log, xd, coord_times, coord,
                   scenario, design, robot, seed, attrs) -> xr.Dataset:
    joints = [str(j) for j in joints]
    dims = ("time", "joint")
    data = {}
    for name in ("q", "qd", "qdd", "i_a", "q_meas", "qd_meas", "qdd_meas"):
        data[name] = (dims, np.array(log[name], dtype=float))
    for j, name in enumerate(("q_d", "qd_d", "qdd_d", "qddd_d")):
        data[name] = (dims, np.array(xd[:, j], dtype=float))
    data["e_q"] = (dims, data["q"][1] - data["q_d"][1])
    data["e_qd"] = (dims, data["qd"][1] - data["qd_d"][1])
    data["e_qdd"] = (dims, data["qdd"][1] - data["qdd_d"][1])
    data["u"] = (dims, np.array(log["u"], dtype=float))
    data["u_cmd"] = (dims, np.array(log["u_cmd"], dtype=float))
    data["outside_layer"] = (dims, np.asarray(log["outside_layer"]).astype(np.int8))
    data["saturated"] = (dims, np.asarray(log["saturated"]).astype(np.int8))
    data["coord"] = (("coord_time", "joint"), np.array(coord, dtype=float).reshape(len(coord_times), len(joints)))
    ds = xr.Dataset(data, coords={"time": ("time", np.asarray(times, float)), "joint": ("joint", joints),
                                  "coord_time": ("coord_time", np.asarray(coord_times, float))})
    for name, unit in VARIABLE_UNITS.items():
        if name in ds:
            ds[name].attrs["units"] = unit
    ds["time"].attrs["units"] = "s"
    ds["coord_time"].attrs["units"] = "s"
    def dump(o):
        return json.dumps(o, sort_keys=True, allow_nan=True)

    a = {k: dump(v) if isinstance(v, (dict, list)) else v for k, v in attrs.items()}
    a.update(status=status, message=message, diverged_at=(math.nan if diverged_at is None else float(diverged_at)),
             cause_code=int(cause_code), seed=int(seed), scenario=dump(scenario), design=dump(design),
             robot=dump(robot))
    ds.attrs.update(a)
    return ds


def _inputs(seed: int = 0, n_t: int = 40, n: int = 3, n_c: int = 5):
    """Engine-like inputs: the log is one (n_t, vars, N) array (strided variables), with NaN and -0.0."""
    rng = np.random.default_rng(seed)
    raw = rng.normal(size=(n_t, len(LOG_NAMES), n))
    raw[:, 9:] = rng.random((n_t, 2, n)) > 0.5
    raw[3, 0, 1] = np.nan
    raw[5, 7, 0] = -0.0
    xd = rng.normal(size=(n_t, 4, n))
    return {"status": "diverged", "message": "diverged at t = 0.39 s: test", "diverged_at": 0.39, "cause_code": 2,
            "times": np.arange(n_t) * 0.01, "joints": ("a", "b", "c")[:n],
            "log": {name: raw[:, j] for j, name in enumerate(LOG_NAMES)}, "xd": xd,
            "coord_times": np.arange(n_c) * 0.08, "coord": rng.normal(size=(n_c, n)),
            "scenario": {"payload": 1.5, "noise": [0.0, float("nan")]}, "design": {"name": "d", "K": [[1.0, -0.0]]},
            "robot": {"name": "r", "limits": [float("inf")]}, "seed": 7, "wall_time_s": 0.25,
            "attrs": {"control_period": 0.01, "trajectory": {"profile": "cycloidal"}, "plant": "model A"}}


def _assert_same_dataset(got: xr.Dataset, want: xr.Dataset) -> None:
    xr.testing.assert_identical(got, want)
    assert list(got.data_vars) == list(want.data_vars) and list(got.coords) == list(want.coords)
    assert list(got.attrs.items()) == list(want.attrs.items())  # same attributes in the same order
    for v in got.variables:
        assert got[v].dtype == want[v].dtype and got[v].attrs == want[v].attrs, v
        if v != "joint":
            assert got[v].values.tobytes() == want[v].values.tobytes(), v


@pytest.mark.parametrize("owned", [False, True])
def test_lazy_result_equals_the_eager_assembly(owned):
    kw = _inputs()
    want = _eager_dataset(**{k: v for k, v in kw.items() if k != "wall_time_s"})
    r = build_result(**kw, owned=owned)
    # item access first: no Dataset needed, and the arrays are the ones the Dataset will wrap
    q, e_q, fl = r["q"], r["e_q"], r["outside_layer"]
    assert r["q"] is q and q.flags.c_contiguous and q.flags.owndata and q.flags.writeable
    assert e_q.flags.c_contiguous and fl.dtype == np.int8
    assert r.joints == ["a", "b", "c"]
    _assert_same_dataset(r.dataset, want)
    assert r.dataset is r.dataset
    for v in r.dataset.data_vars:
        assert r[v] is r.dataset[v].values, v
    assert r["q"] is q and r["e_q"] is e_q
    np.testing.assert_array_equal(r.time, want["time"].values)
    assert (r.status, r.message, r.diverged_at, r.cause_code, r.seed, r.wall_time_s) == (
        "diverged", kw["message"], 0.39, 2, 7, 0.25)
    assert r.scenario is kw["scenario"] and r.design is kw["design"] and r.robot is kw["robot"]


def test_results_are_snapshots_of_their_inputs():
    """Changing the inputs after build_result (without ``owned``) or the result's dicts changes no data."""
    kw = _inputs(1)
    want = _eager_dataset(**{k: v for k, v in kw.items() if k != "wall_time_s"})
    r = build_result(**kw)
    kw["log"]["q"][...] = 1e6
    kw["xd"][...] = -1e6
    kw["times"][...] = 0.0
    r.design["name"] = "changed"
    r.scenario["payload"] = 99.0
    kw["attrs"]["trajectory"]["profile"] = "changed"
    _assert_same_dataset(r.dataset, want)


def test_item_writes_behave_as_in_the_eager_result():
    """result[name] is the Dataset's own array: a write shows there and nowhere else (e_q was fixed at build)."""
    kw = _inputs(2)
    e_q = kw["log"]["q"] - kw["xd"][:, 0]
    for owned in (False, True):
        r = build_result(**kw, owned=owned)
        r["q"][0, 0] = 42.0  # before e_q is first asked for
        assert r.dataset["q"].values[0, 0] == 42.0
        assert r["e_q"].tobytes() == e_q.tobytes()
        assert r.dataset["e_q"].values.tobytes() == e_q.tobytes()
        assert kw["log"]["q"][0, 0] != 42.0  # the caller's array is not the result's


def test_dataclass_behaviour_is_kept():
    kw = _inputs(3)
    want = _eager_dataset(**{k: v for k, v in kw.items() if k != "wall_time_s"})
    names = [f.name for f in dataclasses.fields(SimResult)]
    assert names == ["status", "message", "diverged_at", "dataset", "scenario", "design", "robot", "seed",
                     "cause_code", "wall_time_s", "extra"]
    assert not hasattr(SimResult, "dataset")  # a required field, no class-level default
    with pytest.raises(TypeError):
        SimResult(status="ok", message="", diverged_at=None)
    r = build_result(**kw)
    with pytest.raises(dataclasses.FrozenInstanceError):
        r.dataset = want
    # pickling / copying / replacing before and after the Dataset exists
    for make in (lambda: build_result(**kw), lambda: build_result(**kw, owned=True)):
        fresh = make()
        for other in (pickle.loads(pickle.dumps(fresh)), copy.deepcopy(make()), dataclasses.replace(make())):
            _assert_same_dataset(other.dataset, want)
        built = make()
        assert built.dataset is built.dataset  # assembled now
        _assert_same_dataset(pickle.loads(pickle.dumps(built)).dataset, want)
    r2 = dataclasses.replace(build_result(**kw), status="ok", message="")
    assert r2.ok and r2.dataset.attrs["status"] == "diverged"  # the Dataset is carried over as it was
    with pytest.raises(ValueError):
        dataclasses.replace(r2, status="bogus")
    assert "dataset=<xarray.Dataset" in repr(build_result(**kw)).replace("\n", "")
    # an explicit Dataset (as read_run makes) is held as given
    e = SimResult(status="ok", message="", diverged_at=None, dataset=want, scenario={}, design={}, robot={}, seed=0)
    assert e.dataset is want and e["q"] is want["q"].values and e.joints == ["a", "b", "c"]
    with pytest.raises(KeyError):
        e["nope"]
    with pytest.raises(KeyError):
        build_result(**kw)["nope"]


def test_shape_errors_are_raised_by_build_result():
    kw = _inputs(4)
    bad = dict(kw, log=dict(kw["log"], u=np.zeros((3, 3))))
    with pytest.raises(ValueError, match="u has shape"):
        build_result(**bad)
    with pytest.raises(ValueError):
        build_result(**dict(kw, coord=np.zeros((2, 3))))
    with pytest.raises(ValueError, match="xd"):
        build_result(**dict(kw, xd=np.zeros((40, 3))))


def test_concurrent_first_access_gives_one_dataset():
    r = build_result(**_inputs(5), owned=True)
    out = []
    barrier = threading.Barrier(4)

    def get():
        barrier.wait()
        out.append((r.dataset, r["q"]))

    threads = [threading.Thread(target=get) for _ in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert all(ds is out[0][0] and q is out[0][1] for ds, q in out)


def test_json_attr_memo_is_exact():
    objs = [{"a": 1, "b": [1.0, -0.0, float("nan"), float("inf")]}, {"a": 1.0}, {"a": 1}, {"b": 2, "a": 1},
            [1, [2, {"x": None, "y": True}]], {"a": np.float64(1.5)}, {"s": "é"}, {"a": 0.0}, {"a": -0.0}]
    for _ in range(2):  # the second round answers from the memo
        for o in objs:
            assert _json_attr(o) == json.dumps(o, sort_keys=True, allow_nan=True)
    with pytest.raises(TypeError):
        _json_attr({"f": lambda: 0})  # not picklable, not JSON: json.dumps' error as before
    with pytest.raises(TypeError):
        _json_attr({"s": {1, 2}})  # picklable, not JSON


def test_simulated_run_equals_its_eager_assembly(puma3_model, quick_design):
    """A real run: the engine's owned log gives the Dataset the eager assembly gives from the same arrays."""
    r = simulate(puma3_model, quick_design, Scenario(payload=5.0, duration=0.2, voltage_limit=8.0))
    ds = r.dataset
    log = {name: ds[name].values for name in LOG_NAMES}
    xd = np.stack([ds[n].values for n in ("q_d", "qd_d", "qdd_d", "qddd_d")], axis=1)
    want = _eager_dataset(status=r.status, message=r.message, diverged_at=r.diverged_at, cause_code=r.cause_code,
                          times=ds["time"].values, joints=r.joints, log=log, xd=xd,
                          coord_times=ds["coord_time"].values, coord=ds["coord"].values, scenario=r.scenario,
                          design=r.design, robot=r.robot, seed=r.seed,
                          attrs={k: json.loads(v) if k == "trajectory" else v for k, v in ds.attrs.items()
                                 if k not in ("status", "message", "diverged_at", "cause_code", "seed", "scenario",
                                              "design", "robot")})
    _assert_same_dataset(ds, want)
    np.testing.assert_array_equal(r["e_q"], r["q"] - r["q_d"])


def test_metrics_and_time_without_the_dataset_equal_the_dataset_path():
    from types import SimpleNamespace

    from manipctl.results.metrics import compute_metrics

    kw = _inputs(6)
    want = _eager_dataset(**{k: v for k, v in kw.items() if k != "wall_time_s"})
    lazy = build_result(**kw, owned=True)
    t = lazy.time
    assert not t.flags.writeable and t.dtype == np.float64 and t.tobytes() == want["time"].values.tobytes()
    m = compute_metrics(lazy)
    assert type(lazy.__dict__["_dataset_value"]).__name__ == "_PendingDataset"  # still not assembled
    stored = SimResult(status=lazy.status, message=lazy.message, diverged_at=lazy.diverged_at, dataset=want,
                       scenario={}, design={}, robot={}, seed=7)
    duck = SimpleNamespace(dataset=want, status=lazy.status)  # the Dataset-only path of compute_metrics
    assert json.dumps(m) == json.dumps(compute_metrics(stored)) == json.dumps(compute_metrics(duck))
    np.testing.assert_array_equal(lazy.time, lazy.dataset["time"].values)
    assert not lazy.time.flags.writeable
