"""Memo of the run-invariant inputs of :func:`manipctl.simulation.engine.prepare_run` (internal).

Runs of one design on one trajectory and one time grid (a payload sweep, a Monte Carlo study, a
benchmark) share two inputs that cost more to compute than the rest of a run's preparation: the
desired trajectory on the control samples (``xd``, (n_s, 4, N)) and the design's controller arrays
(``r0``/``uff`` schedules over the samples). Both are pure functions of

* the design, which is frozen (:class:`~manipctl.design.types.ControllerDesign`, whose schedule is one
  of the design package's frozen schedule types, plain data): it is identified by its content, the
  SHA-256 of its lossless form (:meth:`~manipctl.design.types.ControllerDesign.content_hash`, computed once
  per design object and kept on it), so a design reloaded from ``design.json`` shares the entries of the
  one it was saved from. Each entry holds a weak reference to the design that stored it, never a strong
  one: an entry lives while some design of that content that used it is alive (entries whose design is
  gone are dropped at the next lookup or store);
* the trajectory, a frozen :class:`~manipctl.trajectory.Trajectory`: identified by value (profile, form,
  points, durations, deltas; the knots and splines derive from them);
* the grid: ``(n_samples, ratio, step, cratio)``, from which the engine's sample and coordinator times
  are computed.

The rigid-body parameters of the plant (:func:`~manipctl.dynamics.params.rigid_body_params`, frozen,
read-only arrays) are memoised per (frozen robot, payload) as well (:func:`rigid_params`).

Anything else (another design class or schedule, a trajectory subclass) is not memoised. Every lookup
returns fresh copies of the writable arrays, so nothing a caller does to them reaches the memo; the
memo keeps its own copies. It holds at most :data:`MAX_ENTRIES` entries and :data:`MAX_BYTES` bytes
(least recently used entries go first; an entry larger than :data:`MAX_ENTRY_BYTES` is not stored).
"""

from __future__ import annotations

import threading
import weakref
from dataclasses import fields, replace

import numpy as np

from manipctl.description.robot import Robot
from manipctl.design.runtime import ControllerArrays
from manipctl.dynamics.params import RigidBodyParams, rigid_body_params
from manipctl.trajectory import Trajectory

__all__ = ["MAX_BYTES", "MAX_ENTRIES", "MAX_ENTRY_BYTES", "clear", "lookup", "rigid_params", "run_key", "store"]

MAX_ENTRIES = 8
MAX_BYTES = 256 * 2**20
MAX_ENTRY_BYTES = 64 * 2**20

_LOCK = threading.Lock()
_ENTRIES: list[tuple] = []  # (design weakref, key, xd, ca, nbytes), most recently used last


def _memoisable_design(design) -> bool:
    from manipctl.design.centralized import CentralSchedule
    from manipctl.design.common import DecentralizedSchedule
    from manipctl.design.types import ControllerDesign

    return type(design) is ControllerDesign and type(design.schedule) in (DecentralizedSchedule, CentralSchedule)


def _trajectory_key(traj) -> tuple | None:
    if type(traj) is not Trajectory:
        return None
    return (traj.profile, traj.form, traj.points.shape, traj.points.tobytes(), traj.durations.tobytes(),
            traj.deltas.shape, traj.deltas.tobytes())


def run_key(design, traj, n_samples: int, ratio: int, step: float, cratio: int) -> tuple | None:
    """Memo key of a run's ``(xd, controller arrays)``, or None if they are not memoisable.

    ``(design content hash, trajectory value, n_samples, ratio, step, cratio)``.
    """
    if not _memoisable_design(design):
        return None
    tk = _trajectory_key(traj)
    if tk is None:
        return None
    try:
        dk = design.content_hash()
    except (TypeError, ValueError):  # no lossless form (e.g. a trajectory that is not a Trajectory)
        return None
    return (dk, tk, int(n_samples), int(ratio), float(step), int(cratio))


def _copy_ca(ca: ControllerArrays) -> ControllerArrays:
    """The same controller arrays with every writable array copied (read-only ones are the design's own)."""
    changes = {}
    for f in fields(ca):
        v = getattr(ca, f.name)
        if isinstance(v, np.ndarray) and v.flags.writeable:
            changes[f.name] = v.copy()
    return replace(ca, **changes)


def lookup(design, key: tuple) -> tuple[np.ndarray, ControllerArrays] | None:
    """Fresh copies of the memoised ``(xd, controller arrays)`` of ``key``, or None.

    ``key`` (from :func:`run_key`) holds the design's content hash: any live design of that content
    matches. Entries whose design is gone are dropped first.
    """
    with _LOCK:
        _ENTRIES[:] = [e for e in _ENTRIES if e[0]() is not None]
        for j, (ref, k, xd, ca, nb) in enumerate(_ENTRIES):
            if k == key:
                _ENTRIES.append(_ENTRIES.pop(j))
                break
        else:
            return None
    return xd.copy(), _copy_ca(ca)


def store(design, key: tuple, xd: np.ndarray, ca: ControllerArrays) -> None:
    """Memoise copies of ``xd`` and ``ca`` under ``key`` (no-op if the entry is too large)."""
    nb = xd.nbytes + sum(getattr(ca, f.name).nbytes for f in fields(ca)
                         if isinstance(getattr(ca, f.name), np.ndarray))
    if nb > MAX_ENTRY_BYTES:
        return
    entry = (weakref.ref(design), key, xd.copy(), _copy_ca(ca), nb)
    with _LOCK:
        _ENTRIES[:] = [e for e in _ENTRIES if e[0]() is not None and e[1] != key]
        _ENTRIES.append(entry)
        while len(_ENTRIES) > MAX_ENTRIES or sum(e[4] for e in _ENTRIES) > MAX_BYTES:
            _ENTRIES.pop(0)


_PARAMS: list[tuple] = []  # (robot weakref, payload, RigidBodyParams), most recently used last
_PARAMS_ENTRIES = 32


def rigid_params(robot: Robot, payload: float) -> RigidBodyParams:
    """``rigid_body_params(robot, payload)``, memoised per (robot, payload) for a plain :class:`Robot`."""
    if type(robot) is not Robot:
        return rigid_body_params(robot, payload)
    with _LOCK:
        for j, (ref, m, p) in enumerate(_PARAMS):
            if ref() is robot and m == payload and type(m) is type(payload):
                _PARAMS.append(_PARAMS.pop(j))
                return p
    p = rigid_body_params(robot, payload)
    with _LOCK:
        _PARAMS[:] = [e for e in _PARAMS if e[0]() is not None]
        _PARAMS.append((weakref.ref(robot), payload, p))
        del _PARAMS[:-_PARAMS_ENTRIES]
    return p


def clear() -> None:
    """Forget every memoised entry."""
    with _LOCK:
        _ENTRIES.clear()
        _PARAMS.clear()
