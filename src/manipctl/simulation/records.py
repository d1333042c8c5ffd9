"""The compiled simulator's inputs as a few named records (plant, sensors, limits, schedule, control, outputs).

A run's kernel inputs are six :class:`~typing.NamedTuple` records instead of a long positional list; numba
passes them to the compiled loops as tuples (a field read is a static ``extract_value``, free), so the
single run (:func:`manipctl.simulation.engine.closed_loop`) and the lane blocks
(:func:`manipctl.simulation.lanes.run_blocks`) take the same records:

* a **single run**'s records hold its own arrays and Python scalars
  (:func:`manipctl.simulation.engine.prepare_run`);
* a **batch**'s hold the same fields stacked along a leading scenario axis where they differ between
  scenarios (:data:`PER_SCENARIO`) and once where the batch shares them (the geometry, the time grid, the
  controller) (:func:`manipctl.simulation.batchprep.prepare_batch`). :func:`scenario_row` cuts scenario
  ``s``'s single-run records out of a batch's: the per-scenario path of a batch runs exactly them.

The estimator arrays of a single run carry a leading axis of length one (``F`` (1, N, m, m)); a batch's
are (S, N, m, m), zero-padded to its largest m, and a row keeps its axis (``F[s:s + 1]``).
"""

from __future__ import annotations

from typing import Any, NamedTuple

import numpy as np
from numba import njit

from manipctl._jit.options import JIT_INLINE

__all__ = ["ControlRecord", "LimitRecord", "OutputRecord", "PER_SCENARIO", "PlantRecord", "ScheduleRecord",
           "SensorRecord", "record_stop", "scenario_row", "stack_rows"]


class PlantRecord(NamedTuple):
    """The true plant of a run.

    Attributes
    ----------
    model : int
        0: model A; 1: factorised model B with the interconnection matrix ``interconnection`` (N, N).
    geometry : (N, k, 4 or 3)
        The geometry array (:func:`manipctl.dynamics.recursive.geometry_array`: a D-H table as (N, 1, 4)).
    mass, first_moment, inertia_origin : (N,), (N, 3), (N, 3, 3)
        True rigid-body parameters (payload included) before the payload change; ``gravity`` (3,).
    mass2, first_moment2, inertia_origin2
        After the change, applied at tick ``change_tick`` (-1: never).
    motors : (11, N)
        Motor table of :func:`manipctl.simulation.plant.drive_table` (rows 8-10: the current limit, the
        current the metrics compare with, K_a).
    interconnection : (N, N)
        Model B's structural perturbation E (model A: ones).
    factored : bool
        Model B gravity in the factored form (Psi0 q) instead of the additive gamma; ``gl_nodes``,
        ``gl_weights`` the Gauss-Legendre rule of its mean-value factor.
    params1, params2 : (n_params,)
        The dynamics callback's parameter vectors before / after the change
        (:meth:`manipctl.dynamics.codegen.DynamicsKernels.pack`).
    x0 : (3N,)
        Initial model-A state (q, qd, i_a per joint).
    """

    model: Any
    geometry: np.ndarray
    mass: np.ndarray
    first_moment: np.ndarray
    inertia_origin: np.ndarray
    gravity: np.ndarray
    mass2: np.ndarray
    first_moment2: np.ndarray
    inertia_origin2: np.ndarray
    change_tick: Any
    motors: np.ndarray
    interconnection: np.ndarray
    factored: bool
    gl_nodes: np.ndarray
    gl_weights: np.ndarray
    params1: np.ndarray
    params2: np.ndarray
    x0: np.ndarray


class SensorRecord(NamedTuple):
    """The sensors and the per-joint estimator.

    Attributes
    ----------
    noise : (3, N)
        Standard deviations of the q, qd and qdd noises; ``seed`` (int) their seed.
    resolution : (2N,)
        The encoder's resolution (rad), then the current sensor's (A; read with current sensing only); 0: none.
    measurement_ticks : int
        Measurement delay in ticks (0: none; a batch shares it).
    estimator : bool
        Per-joint estimator (:mod:`manipctl.simulation.sensing`) with ``F`` (1, N, m, m), ``G`` (1, N, m, p),
        ``H`` (1, N, m) and the initial states ``z0`` (1, N, m) (their first entry, the angle, aside).
    """

    noise: np.ndarray
    resolution: np.ndarray
    seed: Any
    measurement_ticks: int
    estimator: Any
    F: np.ndarray
    G: np.ndarray
    H: np.ndarray
    z0: np.ndarray


class LimitRecord(NamedTuple):
    """Saturation and divergence limits: ``voltage`` (N,) V (inf: none); ``error`` rad, ``velocity`` rad/s,
    ``current`` A (the divergence limits)."""

    voltage: np.ndarray
    error: Any
    velocity: Any
    current: Any


class ScheduleRecord(NamedTuple):
    """The time grid and the desired motion (shared by a batch).

    Attributes
    ----------
    h : float
        Base step, s; ``ratio`` ticks per control sample, ``n_samples`` control samples, a coordinator
        sample every ``cratio`` control samples (0: never).
    desired : (n_samples, 4, N)
        Desired q, qd, qdd, qddd at the control samples.
    """

    h: float
    ratio: int
    n_samples: int
    cratio: int
    desired: np.ndarray


class ControlRecord(NamedTuple):
    """The digital controller.

    Attributes
    ----------
    kind : int
        Controller kind; ``args`` the tuple :meth:`ControllerArrays.kernel_args
        <manipctl.simulation.controllers.ControllerArrays.kernel_args>` (shared by a batch).
    delay : bool
        One-sample computation delay.
    bumpless : bool
        Bumpless start: the law's output is offset by ``offset`` (N,), V (the voltage that held the arm at t = 0).
    """

    kind: int
    args: tuple
    delay: Any
    bumpless: Any
    offset: np.ndarray


class OutputRecord(NamedTuple):
    """What a run writes.

    Attributes
    ----------
    do_log : bool
        Fill ``log`` (n_samples, len(LOG_VARS), N) and ``clog`` (n_coord, N); otherwise they may be dummies.
    acc : (N_ACC, N)
        Metric accumulator (:mod:`manipctl.simulation.metrics`), updated at every sample.
    status : int64 (4,)
        [cause code, tick of detection, joint index, number of valid samples]; ``value`` (1,) the offending value.
    """

    do_log: bool
    log: np.ndarray
    clog: np.ndarray
    acc: np.ndarray
    status: np.ndarray
    value: np.ndarray


@njit(**JIT_INLINE)
def record_stop(status, value, cause, tick, joint, v):
    """Write a run's stop into its output record: ``status`` [cause code, tick of detection, joint index]
    (the number of valid samples, ``status[3]``, is the loop's) and ``value[0]`` the offending value. The
    compiled loops call it (the single run with its own record, a lane block with scenario ``s``'s rows
    ``statusS[s]``, ``valueS[s]``) and return or retire the lane after it."""
    status[0] = cause
    status[1] = tick
    status[2] = joint
    value[0] = v


#: The fields a batch stacks along a leading scenario axis (the others it shares), by record class.
PER_SCENARIO: dict[type, tuple[str, ...]] = {
    PlantRecord: ("model", "mass", "first_moment", "inertia_origin", "mass2", "first_moment2", "inertia_origin2",
                  "change_tick", "motors", "interconnection", "params1", "params2", "x0"),
    SensorRecord: ("noise", "resolution", "seed", "estimator", "F", "G", "H", "z0"),
    LimitRecord: ("voltage", "error", "velocity", "current"),
    ScheduleRecord: (),
    ControlRecord: ("delay", "bumpless", "offset"),
}

#: Per-scenario fields whose single-run form keeps a leading axis of length one.
_KEEP_AXIS = frozenset({"F", "G", "H", "z0"})


def scenario_row(record, s: int):
    """Scenario ``s``'s single-run record from a batch's stacked ``record`` (views, no copies; scalars as
    Python scalars)."""
    per = PER_SCENARIO[type(record)]
    values = []
    for name, value in zip(record._fields, record):
        if name in per:
            value = value[s:s + 1] if name in _KEEP_AXIS else value[s]
            if isinstance(value, np.generic):  # the Python scalar a single run passes (one numba signature)
                value = value.item()
        values.append(value)
    return type(record)._make(values)


def stack_rows(records: list):
    """The batch record of single-run ``records`` (one class): the inverse of :func:`scenario_row`.

    Per-scenario fields are stacked along a new leading axis (Python scalars as int64 / bool / float64
    arrays; the estimator arrays, (1, N, ...) each, zero-padded to the largest trailing sizes); the shared
    ones are the first record's.
    """
    first = records[0]
    per = PER_SCENARIO[type(first)]
    values = []
    for k, name in enumerate(first._fields):
        column = [r[k] for r in records]
        if name not in per:
            values.append(column[0])
        elif name in _KEEP_AXIS:
            shape = tuple(max(a.shape[d] for a in column) for d in range(1, column[0].ndim))
            out = np.zeros((len(column),) + shape)
            for s, a in enumerate(column):
                out[(s,) + tuple(slice(0, d) for d in a.shape[1:])] = a[0]
            values.append(out)
        elif isinstance(column[0], np.ndarray):
            values.append(np.ascontiguousarray(np.stack(column)))
        else:
            dtype = np.bool_ if isinstance(column[0], bool) else np.int64 if isinstance(column[0], int) else np.float64
            values.append(np.array(column, dtype=dtype))
    return type(first)._make(values)
