"""Child processes that end with their parent.

A worker process started by manipctl (the figure workers of ``reproduce``) must not outlive the
process that started it: after a ``kill -9`` of the parent nobody would ever shut it down (it would
wait on its task queue forever, re-parented to pid 1). :func:`die_with_parent` is called first thing in
the child: on Linux ``prctl(PR_SET_PDEATHSIG, SIGKILL)`` (the kernel kills the child when the parent
dies), and on every system a daemon watchdog thread that polls :func:`os.getppid` and ends the child
as soon as it changes (the fallback, and the guard against the short race before prctl took effect).

The Dask workers of a local campaign cluster need none of this: ``distributed`` ends each worker
process when the pipe its parent holds open closes (``AsyncProcess._immediate_exit_when_closed``);
the tests check both kinds.
"""

from __future__ import annotations

import os
import signal
import sys
import threading
import time

__all__ = ["die_with_parent"]

_PR_SET_PDEATHSIG = 1


def die_with_parent(parent_pid: int, *, poll_s: float = 0.2) -> None:
    """End this (child) process when the process ``parent_pid`` that started it is gone."""
    if sys.platform.startswith("linux"):
        try:
            import ctypes

            libc = ctypes.CDLL(None, use_errno=True)
            libc.prctl(_PR_SET_PDEATHSIG, int(signal.SIGKILL), 0, 0, 0)
        except (OSError, AttributeError):  # pragma: no cover - no prctl: the watchdog alone
            pass
    if os.getppid() != parent_pid:  # the parent died before prctl took effect
        os._exit(1)

    def watch() -> None:
        while True:
            if os.getppid() != parent_pid:
                os._exit(1)
            time.sleep(poll_s)

    threading.Thread(target=watch, name="manipctl-parent-watch", daemon=True).start()
