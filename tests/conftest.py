"""Shared fixtures: catalog models and their decompositions (built once per test session, and once for
all the pytest-xdist workers of a session: see :func:`_once_per_run`)."""

from __future__ import annotations

import os
import pickle
from contextlib import contextmanager

# One compiled variant for the whole suite. The `manipctl` command asks numba for 512-bit vectors on an
# AVX-512 CPU (manipctl._jit.simd.configure_simd); the library used by the tests does not ask, and numba keys
# its on-disk cache by the feature string, so every test that starts the command in a fresh process (the
# kill -9 tests, the Dask workers, ...) compiled the simulator's loops a second time on such a machine: 78 s in
# one test of a fresh clone's run. The tests' child processes keep LLVM's default tuning instead (the
# setting a user can make too); tests/test_simd.py clears it to test the 512-bit path.
os.environ.setdefault("MANIPCTL_SIMD", "256")

import numpy as np
import pytest

from manipctl.decomposition import decompose, region_from_trajectory
from manipctl.description import load_robot
from manipctl.dynamics.integrated import build_model
from manipctl.trajectory import thesis_move

#: Samples of the test decompositions: fewer than the 20 000 default, but polished (local optimisation of
#: every extreme), so the containment tests stay meaningful.
TEST_SAMPLES = 3000


def _decomp(name: str):
    robot = load_robot(name)
    model = build_model(robot)
    traj = thesis_move()
    region = region_from_trajectory(robot, traj)
    dec = decompose(model, region, samples=TEST_SAMPLES, seed=1, polish=True, trajectory=traj)
    return model, dec, traj


@contextmanager
def _file_lock(path):
    import fcntl

    with open(path, "a") as f:
        fcntl.flock(f, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(f, fcntl.LOCK_UN)


def _once_per_run(tmp_path_factory, name: str, build):
    """``build()``, computed by the first pytest-xdist worker that asks and unpickled by the others (the
    recipe of pytest-xdist's docs: a file under the workers' common temporary folder, behind a file lock);
    plain ``build()`` without xdist. The pickle round trip is exact (floats and arrays bit for bit)."""
    if not os.environ.get("PYTEST_XDIST_WORKER"):
        return build()
    root = tmp_path_factory.getbasetemp().parent
    data = root / f"{name}.pickle"
    with _file_lock(root / f"{name}.lock"):
        if data.is_file():
            return pickle.loads(data.read_bytes())
        value = build()
        tmp = data.with_suffix(".tmp")
        tmp.write_bytes(pickle.dumps(value, protocol=pickle.HIGHEST_PROTOCOL))
        tmp.replace(data)
        return value


# ------------------------------------------------------------------------------------------------
# the order of the files on pytest-xdist workers (``make test``: --dist loadfile --no-loadscope-reorder)
# ------------------------------------------------------------------------------------------------
#: The files whose run takes longest from a fresh clone (empty numba and kernel caches), longest first,
#: as measured by ``make test`` with ``--durations=0`` on 2 workers (README). Under xdist they are queued
#: first (longest processing time first), so that a long file does not start last and leave the other
#: worker idle at the end; every other file follows, the files with more tests first (xdist's own order).
#: A file missing here, or gone, only changes the order.
SLOW_FILES: tuple[str, ...] = (
    "tests/test_cli_arms.py",
    "tests/report/test_reproduce_report.py",
    "tests/test_faults.py",
    "tests/studies/test_study_certify.py",
    "tests/campaign/test_campaign_dask.py",
    "tests/export/test_export_c.py",
    "tests/perf_kernels/test_generated_kernels.py",
    "tests/design/test_lmi_tube_interval.py",
    "tests/design/test_lmi_tube.py",
    "tests/simulation/test_lanes.py",
    "tests/test_simd.py",
    "tests/results/test_folders.py",
    "tests/campaign/test_campaign_report.py",
)


def pytest_collection_modifyitems(config, items):
    """Under pytest-xdist, order the collected tests file by file: :data:`SLOW_FILES` first, in that order,
    then the other files by their number of tests (most first); a file's own tests keep their order. The
    same deterministic order on every worker (xdist requires identical collections). Without xdist the
    order is pytest's."""
    if not os.environ.get("PYTEST_XDIST_WORKER"):
        return
    files: dict[str, list] = {}
    for item in items:
        files.setdefault(item.nodeid.split("::", 1)[0], []).append(item)
    rank = {name: r for r, name in enumerate(SLOW_FILES)}
    order = sorted(files, key=lambda f: (rank.get(f, len(rank)), -len(files[f]) if f not in rank else 0))
    items[:] = [item for f in order for item in files[f]]


@pytest.fixture(scope="session")
def puma3_decomposition(tmp_path_factory):
    """(model, decomposition, trajectory) of puma3 over the thesis move x [0, 20] kg."""
    return _once_per_run(tmp_path_factory, "puma3_decomposition", lambda: _decomp("puma3"))


@pytest.fixture(scope="session")
def puma3hd_decomposition(tmp_path_factory):
    """(model, decomposition, trajectory) of puma3-hd over the thesis move x [0, 2.5] kg."""
    return _once_per_run(tmp_path_factory, "puma3hd_decomposition", lambda: _decomp("puma3-hd"))


@pytest.fixture
def rng():
    return np.random.default_rng(20261212)


# ------------------------------------------------------------------------------------------------
# kill -9 tests: a fork server, so that each killed process does not pay Python's and manipctl's imports
# ------------------------------------------------------------------------------------------------
_FORK_SERVER = r'''
import os, sys, time
ns = {}
exec(sys.argv[1], ns)  # the setup: imports, warm-up; defines run(*args) and may set READY (a string)
print("ready", ns.get("READY", ""), flush=True)
for line in sys.stdin:
    cmd, *args = line.split()
    if cmd == "fork":
        pid = os.fork()
        if pid == 0:  # the child: stdout away from the protocol pipe, run, and never return to the loop
            code = 0
            try:
                devnull = os.open(os.devnull, os.O_WRONLY)
                os.dup2(devnull, 1)
                os.dup2(devnull, 2)
                ns["run"](*args)
            except BaseException:
                code = 1
            finally:
                os._exit(code)
        print(pid, flush=True)
    elif cmd == "wait":
        _, status = os.waitpid(int(args[0]), 0)
        print(status, flush=True)
'''


class ForkServer:
    """A Python process that runs ``setup`` (source text defining ``run(*args)``) once, then forks one
    child per :meth:`start` that runs ``run(*args)``: a real process to ``kill -9`` that starts in
    microseconds with everything imported and warm (the kill lands in the work, not in the imports)."""

    def __init__(self, setup: str):
        import subprocess
        import sys

        self.proc = subprocess.Popen([sys.executable, "-c", _FORK_SERVER, setup], stdin=subprocess.PIPE,
                                     stdout=subprocess.PIPE, text=True)
        words = self.proc.stdout.readline().split()
        assert words[:1] == ["ready"], f"fork server did not start: {words}"
        self.ready = words[1:]

    def _ask(self, line: str) -> str:
        self.proc.stdin.write(line + "\n")
        self.proc.stdin.flush()
        return self.proc.stdout.readline().strip()

    def start(self, *args: str) -> int:
        """Fork a child running ``run(*args)``; its pid."""
        return int(self._ask(" ".join(["fork", *map(str, args)])))

    def wait(self, pid: int) -> int:
        """Reap the child; its wait status."""
        return int(self._ask(f"wait {pid}"))

    def kill(self, pid: int) -> int:
        """SIGKILL the child and reap it; its wait status."""
        import os
        import signal

        os.kill(pid, signal.SIGKILL)
        return self.wait(pid)

    def close(self) -> None:
        self.proc.stdin.close()
        self.proc.wait(30)
        self.proc.stdout.close()


@pytest.fixture
def fork_server():
    """``fork_server(setup)`` -> a :class:`ForkServer` (closed after the test)."""
    servers = []

    def make(setup: str) -> ForkServer:
        servers.append(ForkServer(setup))
        return servers[-1]

    yield make
    for s in servers:
        s.close()


@pytest.fixture
def read_only_folder(tmp_path):
    """An empty folder nothing can be written in: a read-only tmpfs mounted there as root (skips where
    root cannot mount), mode 0555 otherwise; unmounted or made writable again after the test."""
    import os
    import subprocess

    ro = tmp_path / "ro"
    ro.mkdir()
    root = os.geteuid() == 0
    if root and subprocess.run(["mount", "-t", "tmpfs", "-o", "ro,size=64k", "tmpfs", str(ro)],
                               capture_output=True).returncode != 0:
        pytest.skip("root without mount: cannot make a read-only folder")
    if not root:
        ro.chmod(0o555)
    try:
        yield ro
    finally:
        if root:
            subprocess.run(["umount", str(ro)], check=False)
        else:
            ro.chmod(0o755)


@pytest.fixture
def cli(capsys):
    """``manipctl`` run in this process: ``cli(*argv) -> (exit code, stdout, stderr)`` (arguments str()-ed)."""
    from manipctl.cli import main

    def run(*argv) -> tuple[int, str, str]:
        code = main([str(a) for a in argv])
        out, err = capsys.readouterr()
        return code, out, err

    return run
