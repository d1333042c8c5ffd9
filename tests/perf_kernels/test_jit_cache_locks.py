"""The keyed cache's file locks: one per signature while it compiles (two processes compile different
specialisations of one function at the same time), one per function while an entry is saved (numba rewrites
the function's index on every save, so concurrent saves would otherwise drop an entry)."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
import time

import pytest
from numba import types

from manipctl._jit import cache as jitcache

MODULE = textwrap.dedent("""
    from numba import njit
    from manipctl._jit.cache import keyed

    @njit(cache=True)
    def f(x):
        return x + 1

    keyed(f)
""")

# each process waits for the go file, then compiles (and saves) one signature of f
COMPILE = textwrap.dedent("""
    import os, sys, time
    sys.path.insert(0, {root!r})
    import lockmod
    while not os.path.exists({go!r}):
        time.sleep(0.005)
    lockmod.f({value})
""")

CHECK = textwrap.dedent("""
    import sys
    sys.path.insert(0, {root!r})
    import lockmod
    lockmod.f(1); lockmod.f(1.0)
    print(sum(lockmod.f.stats.cache_hits.values()), sum(lockmod.f.stats.cache_misses.values()))
""")


def test_each_signature_has_its_own_lock_beside_the_functions(tmp_path):
    if os.environ.get("NUMBA_CACHE_DIR"):
        pytest.skip("numba's cache is in NUMBA_CACHE_DIR here, not beside the module")
    (tmp_path / "lockmod.py").write_text(MODULE)
    sys.path.insert(0, str(tmp_path))
    try:
        import lockmod
    finally:
        sys.path.remove(str(tmp_path))
    c = lockmod.f._cache
    a, b = c.lock_path((types.int64,)), c.lock_path((types.float64,))
    assert a != b and a != c.lock_path() and c.lock_path((types.int64,)) == a
    assert a.startswith(c.lock_path()[:-len(".lock")]) and a.endswith(".lock")
    lockmod.f(1)
    lockmod.f(1.0)
    pyc = tmp_path / "__pycache__"
    made = sorted(p.name for p in pyc.glob("lockmod.f-*"))
    assert any(n.endswith(".nbi.lock") for n in made) and sum(".nbi." in n and n.endswith(".lock")
                                                              and not n.endswith(".nbi.lock") for n in made) == 2
    assert jitcache.clean(tmp_path) == len(made) and not list(pyc.glob("lockmod.f-*"))
    sys.modules.pop("lockmod", None)


def test_two_processes_saving_two_signatures_at_once_keep_both(tmp_path):
    (tmp_path / "lockmod.py").write_text(MODULE)
    go = tmp_path / "go"
    procs = [subprocess.Popen([sys.executable, "-c", COMPILE.format(root=str(tmp_path), go=str(go), value=v)])
             for v in ("1", "1.0")]
    time.sleep(2.0)  # both imported numba and wait at the line
    go.touch()
    assert [p.wait(timeout=120) for p in procs] == [0, 0]
    out = subprocess.run([sys.executable, "-c", CHECK.format(root=str(tmp_path))], capture_output=True, text=True,
                         check=True).stdout.split()
    assert out == ["2", "0"]  # both signatures load from the cache, nothing compiles again
