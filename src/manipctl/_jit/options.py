"""The numba compile options of every hot-path kernel, in one place.

``JIT``: cached on disk (with :mod:`manipctl._jit.cache`'s source key), releases the GIL (the batch runs
kernels on Python threads), no fast-math (results are the same bits on every machine and in every lane),
numpy's error model (a division by zero gives inf / nan, which the divergence tests catch, not an
exception), no bounds checks. ``JIT_INLINE``: the same, inlined at numba-IR level into its callers (no call
boundary inside the simulation loop: a call with many array arguments costs ~100 ns of reference-count
traffic, comparable to a whole Newton-Euler pass for N = 3).
"""

from __future__ import annotations

__all__ = ["JIT", "JIT_INLINE"]

JIT = {"cache": True, "nogil": True, "fastmath": False, "error_model": "numpy", "boundscheck": False}
JIT_INLINE = dict(JIT, inline="always")
