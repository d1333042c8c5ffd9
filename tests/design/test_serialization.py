"""Stage values are plain data: lossless to_data / from_data (to_dict / from_dict) round trips, bit for bit,
through JSON text, and content hashes (stable, and sensitive to any change)."""

from __future__ import annotations

import dataclasses
import json
import pickle
import warnings

import numpy as np
import pytest

from manipctl import serialization as ser
from manipctl.decomposition import decompose, region_from_trajectory
from manipctl.decomposition.bounds import Decomposition, Interval
from manipctl.description import load_robot
from manipctl.description.robot import Robot
from manipctl.design import design
from manipctl.design.options import CONTROLLERS
from manipctl.design.types import ControllerDesign, schedule_from_data
from manipctl.dynamics.integrated import build_model
from manipctl.errors import (ConfigError, DesignError, ManipctlError, RobotFileError, ScenarioFieldError,
                             SimulationError)
from manipctl.trajectory import Trajectory, cycloidal, thesis_move, via_points

TUNED = {"bounds": "ratio", "error_scaling": 100.0, "boundary_layer": "sampled"}


@pytest.fixture(scope="module")
def small():
    """puma3 with a quick decomposition (2000 samples, no polish): the round trips do not need tight bounds."""
    robot = load_robot("puma3")
    model = build_model(robot)
    traj = thesis_move()
    dec = decompose(model, region_from_trajectory(robot, traj), samples=2000, polish=False, trajectory=traj)
    return robot, model, dec, traj


@pytest.fixture(scope="module")
def designs(small):
    _, model, dec, traj = small
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        # the model: for the model-based baselines (pd-gravity, computed-torque); the others do not read it
        return {c: design(dec, c, traj, model=model, **TUNED) for c in CONTROLLERS}


def _json_trip(data):
    """Through JSON text, as a file would."""
    return json.loads(ser.dumps(data))


def assert_same_bits(a, b, path="value"):
    """Deep equality: arrays with the same dtype, shape and bits, floats equal (NaN == NaN), same types."""
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        assert isinstance(a, np.ndarray) and isinstance(b, np.ndarray), path
        assert a.dtype == b.dtype and a.shape == b.shape, path
        assert np.array_equal(a, b, equal_nan=a.dtype.kind in "fc"), path
        assert a.tobytes() == b.tobytes(), path
    elif dataclasses.is_dataclass(a) and not isinstance(a, type):
        assert type(a) is type(b), path
        for f in dataclasses.fields(a):
            assert_same_bits(getattr(a, f.name), getattr(b, f.name), f"{path}.{f.name}")
    elif isinstance(a, (tuple, list)):
        assert type(a) is type(b) and len(a) == len(b), path
        for i, (x, y) in enumerate(zip(a, b)):
            assert_same_bits(x, y, f"{path}[{i}]")
    elif isinstance(a, dict):
        assert isinstance(b, dict) and a.keys() == b.keys(), path
        for k in a:
            assert_same_bits(a[k], b[k], f"{path}[{k!r}]")
    elif isinstance(a, (float, np.floating)):
        assert isinstance(b, (float, np.floating)), path
        fa, fb = float(a), float(b)
        assert (fa == fb and np.signbit(fa) == np.signbit(fb)) or (np.isnan(fa) and np.isnan(fb)), path
    else:
        assert a == b, path


# ---- the encoder -----------------------------------------------------------------------------
def test_encoder_round_trips_every_float_and_dtype():
    rng = np.random.default_rng(7)
    values = {
        "floats": [0.1, -0.0, 1e-308, 5e-324, 1.7976931348623157e308, np.nextafter(1.0, 2.0), np.pi],
        "nonfinite": [float("inf"), float("-inf"), float("nan")],
        "np_scalar": np.float64(2.0) / 3.0,
        "matrix": rng.normal(size=(4, 5)),
        "with_nonfinite": np.array([[1.0, np.nan], [np.inf, -np.inf]]),
        "complex": np.array([1 + 2j, -0.5 - np.inf * 1j, 3.3 - 1e-300j]),
        "ints": np.arange(6, dtype=np.int64).reshape(2, 3),
        "bools": np.array([True, False]),
        "f32": rng.normal(size=3).astype(np.float32),
        "empty": np.zeros((0, 3)),
        "scalar_array": np.array(-0.0),
        "large": rng.normal(size=(ser.LIST_LIMIT + 7, 3)),  # the base64 path
        "large_nan": np.full(ser.LIST_LIMIT + 1, np.nan),
        "nested": {"a": [1, "x", None, True, {"b": np.array([1.5])}]},
    }
    enc = ser.encode(values)
    text = ser.canonical_json(enc)  # strict JSON: no NaN / Infinity tokens
    assert "NaN" not in text and "Infinity" not in text
    back = ser.decode(json.loads(text))
    for k, v in values.items():
        want = v if not isinstance(v, (np.floating,)) else float(v)
        if k in ("floats", "nonfinite"):
            want = [float(x) for x in v]
        assert_same_bits(want, back[k], k)
    with pytest.raises(TypeError):
        ser.encode({"__ndarray__": 1})
    with pytest.raises(TypeError):
        ser.encode(object())


def test_tagged_tuples_round_trip_only_when_asked():
    value = {"pair": (1, (2.5, float("nan"))), "list": [(), ("a",)], "arr": (np.array([1.0, -0.0]),)}
    back = ser.decode(json.loads(ser.canonical_json(ser.encode(value, tuples=True))))
    assert back["pair"][0] == 1 and back["pair"][1][0] == 2.5 and np.isnan(back["pair"][1][1])
    assert type(back["pair"]) is tuple and type(back["pair"][1]) is tuple
    assert back["list"] == [(), ("a",)] and type(back["list"]) is list
    assert type(back["arr"]) is tuple and back["arr"][0].tobytes() == value["arr"][0].tobytes()
    untagged = ser.decode(ser.encode({"pair": (1, (2, 3))}))
    assert untagged == {"pair": [1, [2, 3]]}  # without tuples=True a tuple is a list
    # a records file of the earlier format (non-finite floats by repr) reads the same
    assert ser.decode({"__tuple__": [{"__float__": "inf"}, {"__float__": "-inf"}]}) == (float("inf"), float("-inf"))


# ---- trajectory, robot, decomposition --------------------------------------------------------
@pytest.mark.parametrize("make", [
    lambda: thesis_move(),
    lambda: cycloidal([0.1, -0.2, 0.3], [1.0 / 3.0, 0.8, -0.8], 1.7),
    lambda: via_points([[0, 0, 0], [0.5, 0.4, -0.4], [1.0, 0.8, -0.8]], [1.0, 1.5], "septic_spline"),
])
def test_trajectory_round_trip_bit_for_bit(make):
    t = make()
    back = Trajectory.from_dict(_json_trip(t.to_dict()))
    for name in ("points", "durations", "deltas", "knots"):
        assert_same_bits(getattr(t, name), getattr(back, name), name)
    assert back.profile == t.profile and back.form == t.form
    times = np.linspace(-0.5, t.duration + 0.5, 777)
    assert t._evaluate_array(times).tobytes() == back._evaluate_array(times).tobytes()
    assert back.content_hash() == t.content_hash()
    with pytest.raises(ConfigError, match="trajectory data"):
        Trajectory.from_dict({"profile": "cycloidal"})


@pytest.mark.parametrize("name", ["puma3", "puma3-hd", "planar2"])
def test_robot_round_trip_bit_for_bit(name):
    r = load_robot(name)
    back = Robot.from_dict(_json_trip(r.to_dict()))
    assert back == r and back.origin == r.origin
    assert_same_bits(r, back, name)
    assert back.content_hash() == r.content_hash()
    assert r.content_hash() == load_robot(name).content_hash()  # stable
    heavier = r.with_joint_changes(0, link=dataclasses.replace(r.joints[0].link, mass=r.joints[0].link.mass + 1e-9))
    assert heavier.content_hash() != r.content_hash()  # sensitive
    bad = r.to_dict()
    bad["robot"]["joints"][0]["motor"]["resistance"] = -1.0
    with pytest.raises(RobotFileError, match="resistance"):
        Robot.from_dict(bad)


def test_decomposition_round_trip_bit_for_bit(small):
    _, _, dec, _ = small
    data = dec.to_data()
    back = Decomposition.from_data(_json_trip(data))
    assert_same_bits(dec, back, "decomposition")  # every field, the samples included
    assert back.samples_B is not None and back.samples_B.shape == dec.samples_B.shape
    assert back.content_hash() == dec.content_hash()
    for mode in ("element", "ratio"):
        assert_same_bits(dec.constants(mode), back.constants(mode), mode)
    moved = dataclasses.replace(dec, b=Interval(dec.b.lo, np.nextafter(dec.b.hi, np.inf)))
    assert moved.content_hash() != dec.content_hash()
    with pytest.raises(ConfigError, match="decomposition data"):
        Decomposition.from_data({"format": "something else"})


def test_designs_rebuild_from_a_reloaded_decomposition(small, designs):
    """Every controller (the centralized one reads the raw samples) designed on the reloaded
    decomposition is the same design, bit for bit."""
    _, _, dec, traj = small
    back = Decomposition.from_data(_json_trip(dec.to_data()))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for c in ("centralized", "local"):
            again = design(back, c, traj, **TUNED)
            assert again.content_hash() == designs[c].content_hash(), c


# ---- designs ---------------------------------------------------------------------------------
@pytest.mark.parametrize("controller", CONTROLLERS)
def test_design_round_trip_bit_for_bit(designs, controller):
    d = designs[controller]
    back = ControllerDesign.from_data(_json_trip(d.to_data()))
    assert_same_bits(d, back, controller)  # every field: options, subsystems, certificate, arrays, schedule...
    assert type(back.schedule) is type(d.schedule)
    assert back.options == d.options
    assert back.content_hash() == d.content_hash()
    assert back.to_dict() == d.to_dict()  # the description (design --json keys) is the same
    # the time-varying terms and the simulator's arrays are the same bits
    times = np.arange(0, 3001) * 1e-3
    ctimes = np.arange(0, 301) * 1e-2
    s1, s2 = d.schedules(times), back.schedules(times)
    assert s1.keys() == s2.keys()
    for k in s1:
        assert s1[k].tobytes() == s2[k].tobytes(), k
    ca1, ca2 = d.controller_arrays(times, ctimes), back.controller_arrays(times, ctimes)
    for f in dataclasses.fields(ca1):
        x, y = getattr(ca1, f.name), getattr(ca2, f.name)
        if isinstance(x, np.ndarray):
            assert x.dtype == y.dtype and x.shape == y.shape and x.tobytes() == y.tobytes(), f.name
        else:
            assert x == y, f.name
    # the schedule alone is a tagged union
    sched = schedule_from_data(_json_trip(d.schedule.to_dict()))
    assert_same_bits(d.schedule, sched, "schedule")


def test_design_to_dict_keys_stay(designs):
    for c, d in designs.items():
        out = d.to_dict()
        for key in ("controller", "bounds_mode", "subsystems", "test_matrix", "test_matrix_min_eig",
                    "certificate_holds", "eta"):
            assert key in out, (c, key)
        for key in ("A_nominal", "b_nominal", "b_min", "b_max", "K", "P", "eps"):
            assert key in out["subsystems"][0], (c, key)


def test_design_content_hash_stable_and_sensitive(small, designs):
    _, _, dec, traj = small
    d = designs["local"]
    h = d.content_hash()
    assert len(h) == 64 and h == d.content_hash()
    assert dataclasses.replace(d).content_hash() == h  # a new object of the same content
    assert pickle.loads(pickle.dumps(d)).content_hash() == h
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        assert design(dec, "local", traj, **TUNED).content_hash() == h  # deterministic rebuild
        assert design(dec, "local", traj, **{**TUNED, "error_scaling": 99.0}).content_hash() != h
    K = np.array(d.K_full)
    K[0, 0] = np.nextafter(K[0, 0], np.inf)
    assert dataclasses.replace(d, K_full=K).content_hash() != h
    assert dataclasses.replace(d, trajectory=cycloidal([0, 0, 0], [1.0, 0.8, -0.7], 2.0)).content_hash() != h
    hashes = {x.content_hash() for x in designs.values()}
    assert len(hashes) == len(designs)


def test_design_from_data_rejects_bad_data(designs):
    data = designs["local"].to_data()
    with pytest.raises(ConfigError, match="format"):
        ControllerDesign.from_data({**data, "format": "other"})
    broken = dict(data)
    del broken["certificate"]
    with pytest.raises(ConfigError, match="missing field 'certificate'"):
        ControllerDesign.from_data(broken)
    with pytest.raises(ConfigError, match="schedule"):
        ControllerDesign.from_data({**data, "schedule": {"kind": "nope"}})


# ---- exceptions pickle -------------------------------------------------------------------------
@pytest.mark.parametrize("make", [
    lambda: ManipctlError("base problem"),
    lambda: RobotFileError("arm.yaml", ["joints[0].mass: must be >= 0 (got -1)", "name: missing"]),
    lambda: ConfigError("--eps: expected 3 values"),
    lambda: ScenarioFieldError("voltage_limit[1]", "must be > 0 (got -1.0)"),
    lambda: DesignError("b_min <= 0"),
    lambda: SimulationError("loop failed"),
])
def test_every_exception_pickles(make):
    e = make()
    e.extra_field = {"k": 1}
    back = pickle.loads(pickle.dumps(e))
    assert type(back) is type(e) and str(back) == str(e) and back.args == e.args
    assert back.__dict__ == e.__dict__
    if isinstance(e, RobotFileError):
        assert back.source == "arm.yaml" and back.problems == e.problems
    if isinstance(e, ScenarioFieldError):
        assert (back.field, back.rule) == ("voltage_limit[1]", "must be > 0 (got -1.0)")
        assert str(back) == "scenario: voltage_limit[1]: must be > 0 (got -1.0)" and isinstance(back, ConfigError)
