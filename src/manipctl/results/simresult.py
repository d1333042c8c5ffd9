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
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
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
        The time series (see the module docstring).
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
    dataset: xr.Dataset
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
        """Sample times, shape (n_t,), s."""
        return self.dataset["time"].values

    @property
    def joints(self) -> list[str]:
        return [str(j) for j in self.dataset["joint"].values]

    def __getitem__(self, name: str) -> np.ndarray:
        """A variable as a plain (n_t, N) array."""
        return self.dataset[name].values

    def metrics(self) -> dict:
        """Per-joint metrics (:func:`manipctl.results.metrics.compute_metrics`)."""
        from manipctl.results.metrics import compute_metrics

        return compute_metrics(self)

    def summary(self) -> dict:
        """Status and the headline numbers, JSON-serialisable."""
        m = self.metrics()
        return {"status": self.status, "message": self.message, "diverged_at": self.diverged_at,
                "max_e_q": m["max_e_q"], "final_e_q": m["final_e_q"], "max_u": m["max_u"]}


def _json_attr(obj: Any) -> str:
    return json.dumps(obj, sort_keys=True, allow_nan=True)


def build_result(*, status: str, message: str, diverged_at: float | None, cause_code: int, times: np.ndarray,
                 joints, log: dict[str, np.ndarray], xd: np.ndarray, coord_times: np.ndarray, coord: np.ndarray,
                 scenario: dict, design: dict, robot: dict, seed: int, wall_time_s: float,
                 attrs: dict) -> SimResult:
    """Assemble a :class:`SimResult` from the engine's arrays.

    ``log`` maps variable names to (n_t, N) arrays (q, qd, qdd, i_a, q_meas, qd_meas, qdd_meas, u, u_cmd,
    outside_layer, saturated); ``xd`` is (n_t, 4, N) desired q, qd, qdd, qddd.
    """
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
    a = {}
    for k, v in attrs.items():
        a[k] = _json_attr(v) if isinstance(v, (dict, list)) else v
    a.update(status=status, message=message, diverged_at=(math.nan if diverged_at is None else float(diverged_at)),
             cause_code=int(cause_code), seed=int(seed), scenario=_json_attr(scenario), design=_json_attr(design),
             robot=_json_attr(robot))
    ds.attrs.update(a)
    return SimResult(status=status, message=message, diverged_at=diverged_at, dataset=ds, scenario=scenario,
                     design=design, robot=robot, seed=int(seed), cause_code=int(cause_code),
                     wall_time_s=float(wall_time_s))
