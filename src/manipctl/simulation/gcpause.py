"""Python's cyclic garbage collector held off while a batch builds its result rows.

A batch of S scenarios returns S dicts of metric lists (seventeen per-joint lists each). They hold no reference
cycles, so reference counting frees them; but every 700 allocations the cyclic collector runs, and now
and then it walks the whole heap (a generation-2 collection), which in a process that has loaded numba's
compiled kernels is large: one such collection took 61 ms in four 1,024-scenario puma3 batches of
0.39 s each. :func:`paused` keeps the collector off while the rows are built and restores the caller's
setting afterwards (the collections simply happen later, in the caller's code, as if the rows had been
made there). The compiled calls stay outside it: a cold cache compiles there, and numba's compiler makes
cyclic garbage.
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
