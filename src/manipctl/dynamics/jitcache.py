"""On-disk numba cache keys that follow the source of every hot-path module.

numba's ``cache=True`` keys a cached function by its own bytecode and stamps the index with its own
file's modification time. It does *not* notice a change in a function it calls (or inlines) from
another file: after editing ``plant.py``, the cached ``engine.closed_loop`` would still run the old
plant. This module closes that hole without depending on ``NUMBA_CACHE_DIR``: :func:`keyed` gives a
dispatcher a cache whose index key also contains :func:`source_hash`, the SHA-256 of the source of
every module whose compiled code the hot path is built from (:data:`HOT_PATH_SOURCES`). Editing any
of them makes every keyed function miss its old entries and compile afresh (the stale entries stay
in the index, unused; ``python -m manipctl.dynamics.jitcache --clean`` or deleting the
``__pycache__/*.nbi|*.nbc`` files removes them).

Only the key changes; where numba writes the files (``__pycache__`` next to the source, or
``NUMBA_CACHE_DIR``) is numba's choice as usual.
"""

from __future__ import annotations

import hashlib
from functools import lru_cache
from pathlib import Path

from numba.core.caching import FunctionCache, NullCache

__all__ = ["HOT_PATH_SOURCES", "source_hash", "keyed", "keyed_all", "keyed_cfunc", "clean"]

_PKG = Path(__file__).resolve().parent.parent

#: Package-relative paths of the modules whose compiled code the simulator's hot path is made of.
HOT_PATH_SOURCES: tuple[str, ...] = (
    "dynamics/jitcache.py",
    "dynamics/recursive.py",
    "dynamics/codegen.py",
    "dynamics/modelb.py",
    "simulation/plant.py",
    "simulation/controllers.py",
    "simulation/engine.py",
    "simulation/batch.py",
    "simulation/lanes.py",
    "simulation/metrics.py",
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


class _KeyedCache(FunctionCache):
    """numba's per-function cache with :func:`source_hash` appended to every index key."""

    def __init__(self, py_func, extra: str):
        self._extra = extra
        super().__init__(py_func)

    def _index_key(self, sig, codegen):
        return super()._index_key(sig, codegen) + (self._extra,)


def keyed(dispatcher):
    """Give an ``@njit(cache=True)`` dispatcher the source-keyed cache (in place); returns it.

    A dispatcher without caching, or one already compiled, is returned unchanged.
    """
    cache = getattr(dispatcher, "_cache", None)
    if cache is None or isinstance(cache, (NullCache, _KeyedCache)) or dispatcher.overloads:
        return dispatcher
    dispatcher._cache = _KeyedCache(dispatcher.py_func, source_hash())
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
        res = CFunc(func, sig, locals={}, options=options)
        res._cache = _KeyedCache(func, source_hash())
        res.compile()
        return res

    return wrap


def clean(root: Path | None = None) -> int:
    """Delete numba cache files (``*.nbi``, ``*.nbc``) under the package (or ``root``); returns the count."""
    base = _PKG if root is None else Path(root)
    count = 0
    for pattern in ("**/__pycache__/*.nbi", "**/__pycache__/*.nbc"):
        for path in base.glob(pattern):
            try:
                path.unlink()
                count += 1
            except OSError:  # pragma: no cover - concurrent removal
                pass
    return count


if __name__ == "__main__":  # pragma: no cover - maintenance entry point
    import sys

    if "--clean" in sys.argv[1:]:
        removed = clean()
        from manipctl.dynamics.codegen import clear_cache

        removed_gen = clear_cache()
        sys.stdout.write(f"removed {removed} numba cache files and {removed_gen} generated kernel files\n")
    else:
        sys.stdout.write(f"hot-path source hash {source_hash()}\n")
