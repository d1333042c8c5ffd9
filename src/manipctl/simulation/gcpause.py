"""Python's cyclic garbage collector held off while a batch builds its many small objects.

A batch of S scenarios makes O(S) Python objects (the per-scenario records it prepares, then one
dict of metric lists per scenario). They hold no reference cycles, so reference counting frees them;
but every 700 allocations the cyclic collector runs, and now and then it walks the whole heap (a
generation-2 collection), which in a process that has loaded numba's compiled kernels is large: 61 ms
for one such collection measured in a 1,024-scenario puma3 batch that took 0.39 s. :func:`paused` keeps
the collector off for the batch and restores the caller's setting afterwards (the collections simply
happen later, in the caller's code, as if the batch had made its objects there).
"""

from __future__ import annotations

import contextlib
import gc
from collections.abc import Iterator

__all__ = ["paused"]


@contextlib.contextmanager
def paused() -> Iterator[None]:
    """Disable :mod:`gc`'s automatic collection inside the block (re-enabled after it if it was on)."""
    was_on = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        if was_on:
            gc.enable()
