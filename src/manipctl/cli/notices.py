"""What the command line says while numba compiles: the first run of a kernel on a machine (empty
caches, or after the hot-path sources changed) compiles it for tens of seconds, and a silent terminal
looks hung. The library never prints; the CLI listens to numba's compile events and says which kernel
is being compiled and how long it took, on an interactive stderr only.
"""

from __future__ import annotations

import contextlib
import sys
import time
from collections.abc import Iterator
from typing import TextIO

__all__ = ["compile_notice"]


def _name(ev) -> str:
    disp = (ev.data or {}).get("dispatcher")
    fn = getattr(disp, "py_func", None)
    if fn is None:
        return "a kernel"
    return f"{fn.__module__}.{fn.__qualname__}"


def _listener(stream: TextIO):
    from numba.core import event

    class CompileNotice(event.Listener):
        """One line when a top-level compilation of a manipctl kernel starts and one when it ends (nested
        compilations are its parts; numba's own small helpers are not announced)."""

        def __init__(self) -> None:
            self.depth = 0
            self.t0 = 0.0
            self.loud = False

        def on_start(self, ev) -> None:
            if self.depth == 0:
                name = _name(ev)
                self.loud = name.startswith("manipctl")
                self.t0 = time.perf_counter()
                if self.loud:
                    stream.write(f"compiling {name} (first use of this code on this CPU; cached for later "
                                 "runs) ...\n")
                    stream.flush()
            self.depth += 1

        def on_end(self, ev) -> None:
            self.depth -= 1
            if self.depth == 0 and self.loud:
                stream.write(f"compiled {_name(ev)} in {time.perf_counter() - self.t0:.1f} s\n")
                stream.flush()

    return CompileNotice()


@contextlib.contextmanager
def compile_notice(stream: TextIO | None = None) -> Iterator[None]:
    """While active, numba compilations are announced on ``stream`` (default ``sys.stderr``), when it is a
    terminal; otherwise (pipes, files, tests capturing output) nothing is added to the output."""
    stream = sys.stderr if stream is None else stream
    isatty = getattr(stream, "isatty", None)
    if not (callable(isatty) and isatty()):
        yield
        return
    from numba.core import event

    with event.install_listener("numba:compile", _listener(stream)):
        yield
