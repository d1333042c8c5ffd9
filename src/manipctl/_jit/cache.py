"""On-disk numba cache keys that follow the source of every hot-path module.

numba's ``cache=True`` keys a cached function by its own bytecode and stamps the index with its own
file's modification time. It does *not* notice a change in a function it calls (or inlines) from
another file: after editing ``plant.py``, the cached ``engine.closed_loop`` would still run the old
plant. This module closes that hole without depending on ``NUMBA_CACHE_DIR``: :func:`keyed` gives a
dispatcher a cache whose index key also contains :func:`source_hash`, the SHA-256 of the source of
every module whose compiled code the hot path is built from (:data:`HOT_PATH_SOURCES`). Editing any
of them makes every keyed function miss its old entries and compile afresh (the stale entries stay
in the index, unused; ``make clean-cache`` (:func:`clean`) or deleting the
``__pycache__/*.nbi|*.nbc`` files removes them).

Only the key changes; where numba writes the files (``__pycache__`` next to the source, or
``NUMBA_CACHE_DIR``) is numba's choice as usual.

Compiled once across processes
------------------------------
numba's cache is safe for concurrent use but does not share work: two processes that miss the same
entry at the same time (the test suite's pytest-xdist workers, a campaign's workers on a fresh
machine) both compile it, and the closed loop alone takes tens of seconds. A keyed function therefore
compiles each signature under an advisory file lock of that signature beside its index
(``<index>.nbi.<signature hash>.lock``, POSIX ``flock``): a process that finds the lock taken waits, then
loads the entry the first one saved instead of compiling it again, while other signatures of the same function
(the closed loop's specialisations) compile in other processes at the same time. Saving an entry rewrites the
function's index (numba reads it, adds the entry and picks a free data file name), so saves take the
function's own lock (``<index>.nbi.lock``): two processes saving different signatures at once keep both.
The locks are only a shortcut: where one cannot be taken (no ``fcntl``, a read-only cache folder, or no
release after :data:`LOCK_TIMEOUT_S`) the function simply compiles (or saves).

One specialisation per flag type
--------------------------------
numba types a call inside a compiled function as soon as its arguments have *some* type, and compiles the
callee for it: a flag set ``has_noise = False`` before a loop that may set it ``True`` is first seen as
the constant ``Literal[bool](False)``, then as ``bool``, and the callee is compiled for both (the lane
kernels' ``_measure_lanes`` four times, once per partial guess, for one variant that is used).
:func:`plain_bools` makes a dispatcher compile every literal bool argument as a plain ``bool``: the one
specialisation the finished caller calls. The compiled arithmetic is the same (only a branch on the flag is
decided when the code runs instead of when it compiles).
"""

from __future__ import annotations

import hashlib
import os
import time
from contextlib import contextmanager
from functools import lru_cache
from pathlib import Path

from numba.core.caching import FunctionCache, NullCache

__all__ = ["HOT_PATH_SOURCES", "LOCK_TIMEOUT_S", "source_hash", "keyed", "keyed_all", "keyed_cfunc", "plain_bools",
           "clean"]

_PKG = Path(__file__).resolve().parent.parent

#: Package-relative paths of the modules whose compiled code the simulator's hot path is made of.
HOT_PATH_SOURCES: tuple[str, ...] = (
    "_jit/cache.py",
    "_jit/intrinsics.py",
    "_jit/options.py",
    "dynamics/recursive.py",
    "dynamics/codegen.py",
    "dynamics/modelb.py",
    "dynamics/motor_table.py",
    "simulation/plant.py",
    "simulation/controllers.py",
    "simulation/engine.py",
    "simulation/batch.py",
    "simulation/lanes.py",
    "simulation/metrics.py",
    "simulation/records.py",
)


@lru_cache(maxsize=1)
def source_hash() -> str:
    """SHA-256 (hex) of the hot-path sources, in :data:`HOT_PATH_SOURCES` order (read once per process)."""
    h = hashlib.sha256()
    for rel in HOT_PATH_SOURCES:
        path = _PKG / rel
        h.update(rel.encode())
        try:
            h.update(path.read_bytes())
        except OSError:  # pragma: no cover - an installed package without one of its sources
            h.update(b"<missing>")
    return h.hexdigest()


#: Longest wait for another process's compilation of the same function, s (then compile anyway).
LOCK_TIMEOUT_S = 1800.0

#: Lock files this process holds -> [file descriptor, depth] (re-entered by nested compilations).
_HELD: dict[str, list] = {}


@contextmanager
def _compile_lock(path: str):
    """Hold the advisory lock file ``path`` (exclusive; re-entrant in this process; best effort)."""
    held = _HELD.get(path)
    if held is not None:
        held[1] += 1
        try:
            yield
        finally:
            held[1] -= 1
        return
    fd = None
    try:
        import fcntl

        fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
        deadline = time.monotonic() + LOCK_TIMEOUT_S
        pause = 0.01
        while True:
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
                break
            except BlockingIOError:
                if time.monotonic() > deadline:
                    raise TimeoutError(path) from None
                time.sleep(pause)
                pause = min(2 * pause, 0.2)
    except (ImportError, OSError):  # no flock here, a read-only cache folder, or a wait too long
        if fd is not None:
            os.close(fd)
        fd = None
    if fd is None:
        yield
        return
    _HELD[path] = [fd, 1]
    try:
        yield
    finally:
        del _HELD[path]
        os.close(fd)  # releases the flock


class _KeyedCache(FunctionCache):
    """numba's per-function cache with :func:`source_hash` appended to every index key."""

    def __init__(self, py_func, extra: str):
        self._extra = extra
        super().__init__(py_func)

    def _index_key(self, sig, codegen):
        return super()._index_key(sig, codegen) + (self._extra,)

    def lock_path(self, args: tuple | None = None) -> str:
        """The lock file beside this function's index: of the argument types ``args`` (held while that
        signature is loaded or compiled), or of the function (``None``: held while an entry is saved)."""
        base = self._cache_file._index_path
        if args is None:
            return base + ".lock"
        return f"{base}.{hashlib.sha256(repr(tuple(str(a) for a in args)).encode()).hexdigest()[:16]}.lock"

    def save_overload(self, sig, data):
        # numba's save reads the index, adds the entry under a free data file name and rewrites the index:
        # serialised across processes, so that concurrent saves of different signatures keep both
        with _compile_lock(self.lock_path()):
            super().save_overload(sig, data)


def _locked_compile(dispatcher, compile_method):
    """``dispatcher.compile`` that loads or compiles a new signature under that signature's lock file."""
    from numba.core import sigutils
    from numba.core.compiler_lock import global_compiler_lock

    def compile(sig):
        args, _ = sigutils.normalize_signature(sig)
        cache = dispatcher._cache
        if tuple(args) in dispatcher.overloads or not isinstance(cache, _KeyedCache):
            return compile_method(sig)
        # the process's compiler lock first (numba takes it anyway): one thread here holds file locks
        with global_compiler_lock, _compile_lock(cache.lock_path(tuple(args))):
            return compile_method(sig)  # a hit in the cache if another process compiled it meanwhile

    compile.__doc__ = compile_method.__doc__
    return compile


def keyed(dispatcher):
    """Give an ``@njit(cache=True)`` dispatcher the source-keyed cache (in place); returns it.

    A dispatcher without caching, or one already compiled, is returned unchanged.
    """
    cache = getattr(dispatcher, "_cache", None)
    if cache is None or isinstance(cache, (NullCache, _KeyedCache)) or dispatcher.overloads:
        return dispatcher
    dispatcher._cache = _KeyedCache(dispatcher.py_func, source_hash())
    dispatcher.compile = _locked_compile(dispatcher, dispatcher.compile)
    return dispatcher


def plain_bools(dispatcher):
    """Decorator (above ``@njit``): compile literal bool arguments (``Literal[bool](False)``) as ``bool``.

    A literal is only a partial guess of numba's type inference in a caller (see the module docstring); the
    ``bool`` specialisation takes it too (numba converts the literal). If the function does not compile
    with a plain ``bool`` (a branch that only types once pruned), the literal signature is compiled as asked.
    """
    from numba.core import errors, sigutils, types

    compile_method = dispatcher.compile

    def compile(sig):
        args, return_type = sigutils.normalize_signature(sig)
        if any(isinstance(a, types.BooleanLiteral) for a in args):
            plain = tuple(types.boolean if isinstance(a, types.BooleanLiteral) else a for a in args)
            try:
                return compile_method(plain if return_type is None else return_type(*plain))
            except errors.TypingError:
                pass
        return compile_method(sig)

    compile.__doc__ = compile_method.__doc__
    dispatcher.compile = compile
    return dispatcher


def keyed_all(namespace: dict) -> None:
    """Apply :func:`keyed` to every numba dispatcher *defined* in the module whose globals are given."""
    from numba.core.registry import CPUDispatcher

    name = namespace.get("__name__")
    for obj in list(namespace.values()):
        if isinstance(obj, CPUDispatcher) and getattr(obj.py_func, "__module__", None) == name:
            keyed(obj)


def keyed_cfunc(sig, **options):
    """Like ``numba.cfunc(sig, cache=True, **options)`` but with the source-keyed cache."""
    from numba.core import sigutils
    from numba.core.ccallback import CFunc

    sig = sigutils.normalize_signature(sig)

    def wrap(func):
        from numba.core.compiler_lock import global_compiler_lock

        res = CFunc(func, sig, locals={}, options=options)
        res._cache = _KeyedCache(func, source_hash())
        with global_compiler_lock, _compile_lock(res._cache.lock_path()):
            res.compile()
        return res

    return wrap


def clean(root: Path | None = None) -> int:
    """Delete numba cache files (``*.nbi``, ``*.nbc``, and the lock files ``*.nbi.lock``, ``*.nbi.*.lock``)
    under the package (or ``root``); returns the count."""
    base = _PKG if root is None else Path(root)
    count = 0
    for pattern in ("**/__pycache__/*.nbi", "**/__pycache__/*.nbc", "**/__pycache__/*.nbi.lock",
                    "**/__pycache__/*.nbi.*.lock"):
        for path in base.glob(pattern):
            try:
                path.unlink()
                count += 1
            except OSError:  # pragma: no cover - concurrent removal
                pass
    return count
