"""Parallel loops over compiled kernels on Python threads.

The batch kernels (:mod:`manipctl.simulation.batch`, :mod:`manipctl.simulation.lanes`,
:mod:`manipctl.dynamics.modelb`) are compiled ``nogil``: several Python threads can run them at once.
Running a batch's items (scenarios, lane blocks, sample ranges) on threads that each call the *serial*
kernel gives the parallel loop without a second, ``prange`` compilation of the same body (numba
compiles a ``parallel=True`` twin from scratch: 30-75 s per kernel on a cold cache, measured), and the
parallel and serial results are the same bits because they come from the same compiled code.

The number of threads is numba's (:func:`numba.get_num_threads`: ``NUMBA_NUM_THREADS`` or
:func:`numba.set_num_threads` in the calling thread), so the usual controls apply.
"""

from __future__ import annotations

import itertools
import threading
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor

import numba

__all__ = ["for_each", "n_threads"]


def n_threads() -> int:
    """Threads a parallel loop uses: numba's setting in the calling thread."""
    return max(1, int(numba.get_num_threads()))


def for_each(fn: Callable[[int], None], n: int, *, parallel: bool = True, threads: int | None = None) -> None:
    """Call ``fn(i)`` for ``i`` in ``range(n)``: in order on this thread, or (``parallel``) on up to
    ``threads`` (default :func:`n_threads`) threads that take the next index as they finish one
    (dynamic scheduling: items of uneven cost balance).

    ``fn`` must write its results to disjoint places. The first exception raised by any call stops the
    loop (no new index is handed out) and is raised here once the running calls have returned.
    """
    n = int(n)
    t = min(n, n_threads() if threads is None else max(1, int(threads))) if parallel else 1
    if t <= 1:
        for i in range(n):
            fn(i)
        return
    counter = itertools.count()
    lock = threading.Lock()
    stop = threading.Event()

    def worker() -> None:
        while not stop.is_set():
            with lock:
                i = next(counter)
            if i >= n:
                return
            try:
                fn(i)
            except BaseException:
                stop.set()
                raise

    with ThreadPoolExecutor(max_workers=t, thread_name_prefix="manipctl") as pool:
        futures = [pool.submit(worker) for _ in range(t)]
        try:
            for f in futures:
                f.result()
        except BaseException:
            stop.set()
            raise
