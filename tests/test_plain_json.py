"""manipctl.serialization.plain: the one plain-JSON view (lossy, untagged) that the --json outputs, the
certificate files, the run-folder and campaign JSON files, the campaign settings, the robot loader and the
setting hashes of the study runner and the reproduction use.

Each mode is checked against what a reader of that output relies on, element by element."""

from __future__ import annotations

import json
import math
import pickle

import numpy as np
import pytest

from dataclasses import dataclass

from manipctl.serialization import NONFINITE_MODES, nonfinite_paths, plain

NONFINITE = np.array([1.5, np.nan, -np.nan, np.inf, -np.inf, -0.0])


def _same(got, want):
    assert pickle.dumps(got) == pickle.dumps(want)  # same values and the same Python types


def test_non_finite_floats_per_mode():
    _same(plain(NONFINITE, nonfinite="null"), [1.5, None, None, "inf", "-inf", -0.0])
    _same(plain(NONFINITE, nonfinite="string"), [1.5, "nan", "nan", "inf", "-inf", -0.0])
    _same(plain(NONFINITE, nonfinite="none"), [1.5, None, None, None, None, -0.0])
    kept = plain(NONFINITE, nonfinite="keep")
    assert kept[0] == 1.5 and math.isnan(kept[1]) and kept[3] == math.inf and math.copysign(1, kept[5]) < 0
    for mode in ("null", "string", "none"):  # strict JSON: no NaN or infinity literal
        json.dumps(plain({"x": NONFINITE, "y": float("nan")}, nonfinite=mode), allow_nan=False)
    with pytest.raises(ValueError, match="nonfinite"):
        plain(1.0, nonfinite="drop")
    assert NONFINITE_MODES == ("null", "string", "none", "keep")


def test_numpy_types_become_python_types_and_tuples_lists():
    value = {"a": (np.int64(2), np.bool_(True), np.float32(0.5)), "b": np.arange(3, dtype=np.uint8),
             "c": np.array([[1.0, 2.0]]), "d": np.array(7), "e": np.str_("x"), "f": [True, None, "s"]}
    _same(plain(value), {"a": [2, True, 0.5], "b": [0, 1, 2], "c": [[1.0, 2.0]], "d": 7.0, "e": "x",
                         "f": [True, None, "s"]})


def test_keys_are_strings_unless_asked_to_stay():
    value = {1: "one", (2, 3): "pair", "k": {4: 4.0}}
    _same(plain(value), {"1": "one", "(2, 3)": "pair", "k": {"4": 4.0}})
    _same(plain(value, str_keys=False), {1: "one", (2, 3): "pair", "k": {4: 4.0}})


def test_the_array_fast_path_equals_the_element_wise_conversion():
    rng = np.random.default_rng(5)
    for a in (rng.normal(size=(4, 3)), rng.normal(size=6).astype(np.float32), np.arange(8).reshape(2, 4),
              rng.random(5) > 0.5, np.zeros((0, 2)), np.array([[1.0, np.nan], [np.inf, 2.0]])):
        for mode in NONFINITE_MODES:
            got = plain(a, nonfinite=mode)
            want = [plain(x, nonfinite=mode) for x in a.tolist()]
            if mode == "keep" and a.dtype.kind == "f" and not np.isfinite(a).all():
                assert json.dumps(got) == json.dumps(want)  # NaN != NaN: compare the text
            else:
                _same(got, want)


@dataclass(frozen=True)
class _Settings:
    name: str
    gains: tuple
    limit: float


class _WithDict:
    def to_dict(self):
        return {"w": np.float64(2.0)}


def test_objects_become_data_only_when_asked():
    value = {"s": _Settings("a", (1, np.int64(2)), math.inf), "d": _WithDict(), "o": object, "n": None, "i": 3}
    got = plain(value, nonfinite="string", objects=True)
    _same(got, {"s": {"name": "a", "gains": [1, 2], "limit": "inf"}, "d": {"w": 2.0}, "o": repr(object),
                "n": None, "i": 3})
    json.dumps(got, allow_nan=False)
    kept = plain(value)  # without objects they pass through as they are
    assert kept["s"] is value["s"] and kept["d"] is value["d"] and kept["o"] is object


def test_nonfinite_paths_name_every_non_finite_float_in_order():
    value = {"q": [1.0, np.nan], "m": np.array([[1.0, np.inf], [-np.inf, 0.0]]), "ok": np.ones(2), "s": "nan",
             "x": np.float32(np.nan), "t": (2.0, -math.inf)}
    assert nonfinite_paths(value) == ["q[1]", "m[0][1]", "m[1][0]", "x", "t[1]"]
    assert nonfinite_paths(math.nan) == ["(top level)"] and nonfinite_paths({"a": [1, 2.0]}) == []
