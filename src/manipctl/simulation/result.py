"""The result of one simulation run: status, labelled time series and the descriptions of its inputs.

Dataset layout (xarray, time-major)
-----------------------------------
dims ``time`` (control samples t_k, s), ``joint`` (joint names) and ``coord_time`` (coordinator samples).

=================  ===========================================================  ============
variable           meaning                                                      unit
=================  ===========================================================  ============
q, qd, qdd         true joint angle / velocity / acceleration at t_k            rad, rad/s, rad/s^2
i_a                true armature current at t_k                                 A
q_meas, ...        what the controller saw (noise, quantisation)                as above
q_d .. qddd_d      desired trajectory at t_k                                    rad .. rad/s^3
e_q, e_qd, e_qdd   true tracking errors x - x_d                                 rad, rad/s, rad/s^2
u                  voltage applied on [t_k, t_{k+1}) (after delay, saturation)  V
u_cmd              controller output computed at t_k                            V
outside_layer      1 where the robust term was outside its boundary layer       1
saturated          1 where the applied voltage was clipped                      1
coord              coordinator output held from coord_time on (hierarchical)    V
=================  ===========================================================  ============

A diverged run holds only its valid samples. In the perturbed (factorised model B) plant, ``i_a`` is
the current that would produce the state's acceleration in the unperturbed arm.

Assembly is lazy: :func:`build_result` checks the shapes and serialises the attributes when it is
called, but the xarray Dataset is put together on the first access of :attr:`SimResult.dataset` (and
kept). ``result[name]`` of a data variable needs no Dataset: it returns the very array the Dataset
wraps (C-contiguous, owned by the result). The simulator hands its private log over
(``build_result(..., owned=True)``), so a variable is even copied out of the log only when first
needed. A result made with an explicit ``dataset=`` holds that Dataset.
"""

from __future__ import annotations

import json
import math
import pickle
import threading
from collections import OrderedDict
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:  # xarray is imported when a Dataset is first built (a batch never needs one)
    import xarray as xr

__all__ = ["STATUSES", "VARIABLE_UNITS", "SimResult", "build_result"]

STATUSES = ("ok", "diverged")

VARIABLE_UNITS: dict[str, str] = {
    "q": "rad", "qd": "rad/s", "qdd": "rad/s^2", "i_a": "A",
    "q_meas": "rad", "qd_meas": "rad/s", "qdd_meas": "rad/s^2",
    "q_d": "rad", "qd_d": "rad/s", "qdd_d": "rad/s^2", "qddd_d": "rad/s^3",
    "e_q": "rad", "e_qd": "rad/s", "e_qdd": "rad/s^2",
    "u": "V", "u_cmd": "V", "outside_layer": "1", "saturated": "1", "coord": "V",
}


class _PendingDataset:
    """A run's time series and attributes, everything but the xarray Dataset (internal).

    ``recipes`` maps each data variable (in Dataset order) to ``(dims, kind, sources)``: kind ``"f"`` a
    float64 copy of ``sources[0]``, ``"d"`` the difference ``sources[0] - sources[1]``, ``"i"`` an int8
    copy, ``"a"`` the array ``sources[0]`` itself. :meth:`variable` makes a variable's array on first
    request and keeps it; :meth:`build` assembles the Dataset once around those very arrays (both
    thread-safe: concurrent callers get the same objects).
    """

    __slots__ = ("_built", "_lock", "arrays", "attrs", "coord_times", "joints", "recipes", "times")

    def __init__(self, recipes: dict, times: np.ndarray, joints: list[str], coord_times: np.ndarray,
                 attrs: dict):
        self.recipes = recipes
        self.arrays: dict[str, np.ndarray] = {}
        self.times = times
        self.joints = joints
        self.coord_times = coord_times
        self.attrs = attrs
        self._lock = threading.RLock()
        self._built = None

    def variable(self, name: str) -> np.ndarray | None:
        """The array of data variable ``name`` (None if there is no such variable)."""
        arr = self.arrays.get(name)
        if arr is not None or name not in self.recipes:
            return arr
        with self._lock:
            arr = self.arrays.get(name)
            if arr is None:
                _, kind, src = self.recipes[name]
                if kind == "f":
                    arr = _float_copy(src[0])
                elif kind == "d":
                    arr = np.subtract(src[0], src[1], out=np.empty(src[0].shape))
                elif kind == "i":
                    flags = src[0]
                    if flags.dtype == np.float64:
                        flags = _float_copy(flags)  # contiguous first: the cast is then a plain loop
                    arr = flags.astype(np.int8)
                else:
                    arr = src[0]
                self.arrays[name] = arr
            return arr

    def materialise(self) -> None:
        """Make every variable's array and drop the sources."""
        with self._lock:
            for name in self.recipes:
                self.variable(name)
            self.recipes = {name: (dims, "a", (self.arrays[name],)) for name, (dims, _, _) in self.recipes.items()}

    def build(self) -> xr.Dataset:
        with self._lock:
            if self._built is None:
                self.materialise()
                data = {}
                for name, (dims, _, _) in self.recipes.items():
                    arr = self.arrays[name]
                    data[name] = (dims, arr, {"units": VARIABLE_UNITS[name]}) if name in VARIABLE_UNITS else (dims, arr)
                coords = {"time": ("time", self.times, {"units": "s"}), "joint": ("joint", list(self.joints)),
                          "coord_time": ("coord_time", self.coord_times, {"units": "s"})}
                import xarray as xr

                ds = xr.Dataset(data, coords=coords)
                ds.attrs.update(self.attrs)
                self._built = ds
            return self._built

    def __getstate__(self) -> dict:
        with self._lock:
            return {k: getattr(self, k) for k in ("recipes", "arrays", "times", "joints", "coord_times", "attrs")}

    def __setstate__(self, state: dict) -> None:
        for k, v in state.items():
            setattr(self, k, v)
        self._lock = threading.RLock()
        self._built = None


class _DatasetField:
    """The ``dataset`` field of :class:`SimResult`: a Dataset, assembled on first access if pending."""

    def __set_name__(self, owner, name: str) -> None:
        self._key = f"_{name}_value"

    def __get__(self, obj, objtype=None):
        if obj is None:  # class access: the field has no default
            raise AttributeError("dataset")
        try:
            value = obj.__dict__[self._key]
        except KeyError:
            raise AttributeError("dataset") from None
        if type(value) is _PendingDataset:
            value = value.build()
            obj.__dict__[self._key] = value
        return value

    def __set__(self, obj, value) -> None:  # only dataclass __init__ gets here (the class is frozen)
        obj.__dict__[self._key] = value


@dataclass(frozen=True, eq=False)
class SimResult:
    """One run's answer (frozen). ``status`` is "ok" or "diverged"; a diverged run keeps its data.

    Attributes
    ----------
    status : str
    message : str
        One line ("" when ok), e.g. ``"diverged at t = 1.234 s: |e_q[shoulder]| = 1.02 rad > ..."``.
    diverged_at : float or None
        Time of detection, s.
    dataset : xarray.Dataset
        The time series (see the module docstring); a result of :func:`build_result` assembles it on
        first access and keeps it.
    scenario, design, robot : dict
        JSON-serialisable descriptions of the inputs.
    seed : int
    cause_code : int
        0 when ok; see :data:`manipctl.simulation.engine.CAUSES`.
    wall_time_s : float
        Wall time of the compiled loop, s (nan for a stored run).
    """

    status: str
    message: str
    diverged_at: float | None
    dataset: xr.Dataset = _DatasetField()
    scenario: dict
    design: dict
    robot: dict
    seed: int
    cause_code: int = 0
    wall_time_s: float = math.nan
    extra: dict = field(default_factory=dict)

    def __post_init__(self):
        if self.status not in STATUSES:
            raise ValueError(f"status must be one of {STATUSES}, got {self.status!r}")

    @property
    def ok(self) -> bool:
        return self.status == "ok"

    @property
    def time(self) -> np.ndarray:
        """Sample times, shape (n_t,), s (read-only, as the Dataset's index gives them)."""
        pending = self.__dict__.get("_dataset_value")
        if type(pending) is _PendingDataset:
            t = pending.times.view()
            t.flags.writeable = False
            return t
        return self.dataset["time"].values

    def _attr(self, name: str):
        """Attribute ``name`` of the Dataset (without assembling it)."""
        pending = self.__dict__.get("_dataset_value")
        if type(pending) is _PendingDataset:
            return pending.attrs[name]
        return self.dataset.attrs[name]

    @property
    def joints(self) -> list[str]:
        pending = self.__dict__.get("_dataset_value")
        if type(pending) is _PendingDataset:
            return list(pending.joints)
        return [str(j) for j in self.dataset["joint"].values]

    def __getitem__(self, name: str) -> np.ndarray:
        """A variable as a plain (n_t, N) array (the array the Dataset holds, not a copy)."""
        pending = self.__dict__.get("_dataset_value")
        if type(pending) is _PendingDataset:
            arr = pending.variable(name)
            if arr is not None:
                return arr
        return self.dataset[name].values

    def metrics(self) -> dict:
        """Per-joint metrics (:func:`manipctl.simulation.metrics.compute_metrics`)."""
        from manipctl.simulation.metrics import compute_metrics

        return compute_metrics(self)

    def summary(self) -> dict:
        """Status and the headline numbers, JSON-serialisable."""
        m = self.metrics()
        return {"status": self.status, "message": self.message, "diverged_at": self.diverged_at,
                "max_e_q": m["max_e_q"], "final_e_q": m["final_e_q"], "max_u": m["max_u"]}


def _float_copy(a) -> np.ndarray:
    """``np.array(a, dtype=float)``: a new C-contiguous float64 array.

    A row-strided (n, N) float64 view (a variable of the engine's (n, vars, N) log) is copied as n blocks
    of N * 8 bytes: the same bits, about twice as fast as numpy's element-wise strided copy.
    """
    if (isinstance(a, np.ndarray) and a.dtype == np.float64 and a.ndim == 2 and a.shape[0] > 0
            and a.shape[1] > 0 and a.strides[1] == 8 and not a.flags.c_contiguous):
        row = np.dtype((np.void, 8 * a.shape[1]))
        try:
            src = a.view(row)
        except ValueError:  # pragma: no cover - numpy refuses the view: the plain copy below
            pass
        else:
            out = np.empty(a.shape)
            out.view(row)[:, 0] = src[:, 0]
            return out
    return np.array(a, dtype=float)


#: Memo of :func:`_json_attr`, keyed by the pickled object (equal pickles: equal content, equal JSON).
_JSON_MEMO: OrderedDict[bytes, str] = OrderedDict()
_JSON_MEMO_LOCK = threading.Lock()
_JSON_MEMO_ENTRIES = 64
_JSON_MEMO_MAX_BYTES = 1 << 18


def _json_attr(obj: Any) -> str:
    """``json.dumps(obj, sort_keys=True, allow_nan=True)``, memoised on the object's content.

    A run's design and robot descriptions repeat from run to run and serialising them costs more than
    pickling them (the memo key); an object that cannot be pickled is serialised every time.
    """
    try:
        key = pickle.dumps(obj, protocol=pickle.HIGHEST_PROTOCOL)
    except Exception:  # noqa: BLE001 - not picklable: no memo (json.dumps says what is wrong, if anything)
        return json.dumps(obj, sort_keys=True, allow_nan=True)
    with _JSON_MEMO_LOCK:
        text = _JSON_MEMO.get(key)
        if text is not None:
            _JSON_MEMO.move_to_end(key)
            return text
    text = json.dumps(obj, sort_keys=True, allow_nan=True)
    if len(key) <= _JSON_MEMO_MAX_BYTES:
        with _JSON_MEMO_LOCK:
            _JSON_MEMO[key] = text
            while len(_JSON_MEMO) > _JSON_MEMO_ENTRIES:
                _JSON_MEMO.popitem(last=False)
    return text


def build_result(*, status: str, message: str, diverged_at: float | None, cause_code: int, times: np.ndarray,
                 joints, log: dict[str, np.ndarray], xd: np.ndarray, coord_times: np.ndarray, coord: np.ndarray,
                 scenario: dict, design: dict, robot: dict, seed: int, wall_time_s: float,
                 attrs: dict, owned: bool = False, accumulator: np.ndarray | None = None) -> SimResult:
    """Assemble a :class:`SimResult` from the engine's arrays.

    ``log`` maps variable names to (n_t, N) arrays (q, qd, qdd, i_a, q_meas, qd_meas, qdd_meas, u, u_cmd,
    outside_layer, saturated); ``xd`` is (n_t, 4, N) desired q, qd, qdd, qddd. The attributes are
    serialised here and the xarray Dataset is assembled on first access of :attr:`SimResult.dataset`
    (see the module docstring). The arrays are copied here, unless ``owned``: then the caller hands them
    over (it will not change them again, as the engine's private log) and each variable is copied out of
    them when it is first needed. ``accumulator`` (N_ACC, N) is the simulation loop's metric accumulator
    of these samples (:mod:`manipctl.simulation.metrics`): :func:`~manipctl.simulation.metrics.compute_metrics`
    finalises it instead of running over the time series again (kept as a private copy).

    Raises
    ------
    ValueError
        If an array does not have the shape (n_t, N) of ``times`` and ``joints`` (coordinator output:
        (n_c, N) of ``coord_times``).
    """
    joints = [str(j) for j in joints]
    times = np.array(times, dtype=float)
    coord_times = np.array(coord_times, dtype=float)
    if times.ndim != 1 or coord_times.ndim != 1:
        raise ValueError("build_result: times and coord_times must be 1-D")
    shape = (times.shape[0], len(joints))
    dims = ("time", "joint")
    xd = np.asarray(xd, dtype=float)
    if xd.ndim != 3 or xd.shape[1] < 4 or (xd.shape[0], xd.shape[2]) != shape:
        raise ValueError(f"build_result: xd has shape {xd.shape}, expected ({shape[0]}, 4, {shape[1]})")
    src = {name: np.asarray(log[name], dtype=float) for name in ("q", "qd", "qdd", "i_a", "q_meas", "qd_meas",
                                                                "qdd_meas", "u", "u_cmd")}
    src.update({name: xd[:, j] for j, name in enumerate(("q_d", "qd_d", "qdd_d", "qddd_d"))})
    src.update({name: np.asarray(log[name]) for name in ("outside_layer", "saturated")})
    for name, arr in src.items():
        if arr.shape != shape:
            raise ValueError(f"build_result: {name} has shape {arr.shape}, expected {shape} (time, joint)")
    coord = np.array(coord, dtype=float).reshape(coord_times.shape[0], len(joints))
    recipes: dict[str, tuple] = {}
    for name in ("q", "qd", "qdd", "i_a", "q_meas", "qd_meas", "qdd_meas", "q_d", "qd_d", "qdd_d", "qddd_d"):
        recipes[name] = (dims, "f", (src[name],))
    for name, a, b in (("e_q", "q", "q_d"), ("e_qd", "qd", "qd_d"), ("e_qdd", "qdd", "qdd_d")):
        recipes[name] = (dims, "d", (src[a], src[b]))
    recipes["u"] = (dims, "f", (src["u"],))
    recipes["u_cmd"] = (dims, "f", (src["u_cmd"],))
    recipes["outside_layer"] = (dims, "i", (src["outside_layer"],))
    recipes["saturated"] = (dims, "i", (src["saturated"],))
    recipes["coord"] = (("coord_time", "joint"), "a", (coord,))
    a = {}
    for k, v in attrs.items():
        a[k] = _json_attr(v) if isinstance(v, (dict, list)) else v
    a.update(status=status, message=message, diverged_at=(math.nan if diverged_at is None else float(diverged_at)),
             cause_code=int(cause_code), seed=int(seed), scenario=_json_attr(scenario), design=_json_attr(design),
             robot=_json_attr(robot))
    pending = _PendingDataset(recipes, times, joints, coord_times, a)
    if not owned:
        pending.materialise()
    res = SimResult(status=status, message=message, diverged_at=diverged_at, dataset=pending, scenario=scenario,
                    design=design, robot=robot, seed=int(seed), cause_code=int(cause_code),
                    wall_time_s=float(wall_time_s))
    if accumulator is not None:
        acc = np.array(accumulator, dtype=float)
        if acc.ndim != 2 or acc.shape[1] != len(joints):
            raise ValueError(f"build_result: accumulator has shape {acc.shape}, expected (N_ACC, {len(joints)})")
        acc.setflags(write=False)
        object.__setattr__(res, "_accumulator", acc)  # not a field: equality, repr and replace() ignore it
    return res
