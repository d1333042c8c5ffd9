"""What a campaign's local cluster sets up in its worker processes (a Dask preload).

A worker process that has run chunks holds numba's compiled kernels and LLVM: the interpreter's normal
finalisation (module teardown, then the C++ static destructors of the LLVM library) takes ~0.6 s after the
worker has closed, measured against 0.03 s for ``os._exit``, and the two workers of a local cluster pay it at
the end of every campaign, while the command waits for them. :func:`dask_setup` registers an exit handler
that ends the process at once instead: it runs after the worker has closed (Dask's own close: tasks
cancelled, the scheduler told, its scratch folder removed) and after Python's non-daemon threads have been
joined, flushes ``sys.stdout`` and ``sys.stderr`` and calls ``os._exit(0)``; the handlers registered before it
(logging's shutdown among them: its streams were just flushed) do not run. The worker writes no file of its
own (a chunk's table goes back to the client as bytes), so nothing is lost.

Only the local cluster manipctl starts uses it (``LocalCluster(preload=[...])``); workers the user starts
(``--scheduler``) end as they normally do.
"""

from __future__ import annotations

import atexit
import os
import sys

__all__ = ["dask_setup"]


def _exit_now() -> None:
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except Exception:  # noqa: BLE001 - a closed or broken stream: nothing left to flush
            pass
    os._exit(0)


def dask_setup(worker=None) -> None:
    """Dask preload hook: make this worker process skip the interpreter's finalisation when it exits."""
    atexit.register(_exit_now)
