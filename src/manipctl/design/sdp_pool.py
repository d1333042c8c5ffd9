"""Solving a certificate's semidefinite programs side by side, in worker processes.

A certificate solves several independent SDPs: one per candidate decay rate, for each LMI structure
(block-diagonal and full P). Each is a single-threaded CVXPY canonicalisation followed by a Clarabel solve
(puma3's 64-segment tube certificate: 64 LMIs of dimension 63, 49 interior-point iterations, about 45 s of
CPU for the block P), so on a machine with several cores they are solved at the same time, one per worker
process.

The workers are started with ``spawn`` (a fresh interpreter: nothing is inherited from a process that
may hold numba or BLAS threads) and receive the SDP's plain data (numpy arrays). Each one builds and
solves exactly the problem the calling process would have built, with the same solver, so the results
are the same bits as a serial solve (tested); only the wall time changes.

:func:`sdp_pool` is the context manager the callers use; ``workers=1`` (or a single task) solves in the
calling process without starting anything.
"""

from __future__ import annotations

import multiprocessing
import os
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import Executor, ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from contextlib import contextmanager

from manipctl.errors import ConfigError, DesignError

__all__ = ["available_cores", "available_memory", "check_workers", "sdp_pool", "solve_all"]


def available_cores() -> int:
    """The cores this process may run on (its CPU affinity where the platform says, else the CPU count)."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - not on Linux
        return max(1, os.cpu_count() or 1)


def check_workers(workers) -> int:
    """``workers`` as a count of processes: ``None`` -> :func:`available_cores`; else an integer >= 1."""
    if workers is None:
        return available_cores()
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise ConfigError(f"--workers: must be an integer >= 1 (got {workers!r})")
    return workers


@contextmanager
def sdp_pool(workers: int | None, tasks: int) -> Iterator[Executor | None]:
    """A process pool of ``min(workers, tasks)`` workers for :func:`solve_all`, or None (solve here) when
    that is one. ``workers`` None: every available core."""
    n = min(check_workers(workers), max(1, int(tasks)))
    if n <= 1:
        yield None
        return
    with ProcessPoolExecutor(max_workers=n, mp_context=multiprocessing.get_context("spawn"),
                             initializer=_exit_with_parent, initargs=(os.getpid(),)) as pool:
        yield pool


def _exit_with_parent(parent: int, period_s: float = 1.0) -> None:
    """Worker initializer: a daemon thread ends the worker once ``parent`` is gone (its parent process
    changed). A worker is busy inside one long solver call and would otherwise finish it, for minutes, after
    the command that asked for it was killed (measured: two orphaned workers still running 30 min later)."""
    import threading
    import time

    def watch() -> None:
        while os.getppid() == parent:
            time.sleep(period_s)
        os._exit(1)

    threading.Thread(target=watch, name="exit-with-parent", daemon=True).start()


def available_memory() -> int | None:
    """Bytes of memory available to new processes (``MemAvailable`` of /proc/meminfo), or None if unknown."""
    try:
        with open("/proc/meminfo", encoding="ascii") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    return None


def solve_all(fn: Callable, tasks: Sequence[tuple], pool: Executor | None, *, task_bytes: int = 0) -> list:
    """``[fn(*t) for t in tasks]``, in that order: on ``pool`` side by side, or here one after the other.
    ``fn`` must be a module-level function (it is sent to the workers by name). ``task_bytes``: the memory one
    task needs; when the tasks do not fit in the available memory side by side they are solved here one
    after the other. A worker that dies (killed for memory, say) is a DesignError naming the cause."""
    if pool is None or len(tasks) < 2:
        return [fn(*t) for t in tasks]
    free = available_memory()
    width = min(len(tasks), getattr(pool, "_max_workers", len(tasks)))
    if free is not None and task_bytes * width > free:
        return [fn(*t) for t in tasks]
    futures = [pool.submit(fn, *t) for t in tasks]
    try:
        return [f.result() for f in futures]
    except BrokenProcessPool:
        raise DesignError("an SDP worker process died before it answered (killed for lack of memory?); "
                          "--workers 1 solves the SDPs one after the other in this process") from None
