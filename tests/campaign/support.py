"""Helpers of the campaign tests (loaded by conftest.py as the module ``campaign_support``): small
campaign files and a real Dask cluster (``dask scheduler`` + ``dask worker`` subprocesses on 127.0.0.1, random free ports, started and
stopped here with timeouts).

Campaigns are kept small (tens of scenarios, 0.5 s runs at a 1 ms step, 2000 region samples) so the
whole directory runs in well under three minutes on two cores.
"""

from __future__ import annotations

import copy
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import yaml

VENV_BIN = Path(sys.executable).parent
DASK = str(VENV_BIN / "dask")
#: Seconds to wait for the scheduler / workers to come up, and for a process to stop.
START_TIMEOUT_S = 90.0
STOP_TIMEOUT_S = 20.0

#: The base campaign of the tests: the issue's form, made small.
BASE_CAMPAIGN = {
    "name": "tiny",
    "robot": "puma3",
    "design_samples": 2000,
    "chunk_size": 5,
    "designs": [
        {"name": "local", "controller": "local",
         "options": {"bounds": "ratio", "error_scaling": 100, "boundary_layer": "sampled"}},
        {"name": "linear", "controller": "linear"},
    ],
    "scenarios": {
        "samples": 20, "seed": 7,
        "payload": {"uniform": [0.0, 20.0]},
        "scale": {"motor.resistance": {"normal": [1.0, 0.05]}, "link.mass": {"uniform": [0.9, 1.1]}},
    },
    "simulation": {"duration": 0.5, "control_period": 0.001, "step": 0.001},
    "metrics": ["max_abs_error", "rms_error", "max_abs_voltage", "status"],
}


def campaign_data(**changes) -> dict:
    """A deep copy of :data:`BASE_CAMPAIGN` with top-level keys replaced (None deletes a key)."""
    d = copy.deepcopy(BASE_CAMPAIGN)
    for k, v in changes.items():
        if v is None:
            d.pop(k, None)
        else:
            d[k] = v
    return d


def write_campaign(folder: Path, name: str = "campaign.yaml", **changes) -> Path:
    path = Path(folder) / name
    path.write_text(yaml.safe_dump(campaign_data(**changes), sort_keys=False), encoding="utf-8")
    return path


# ------------------------------------------------------------------------------------------------
# a real Dask cluster
# ------------------------------------------------------------------------------------------------
class DaskCluster:
    """``dask scheduler`` and ``dask worker`` subprocesses (no nanny: a killed worker stays dead)."""

    def __init__(self, folder: Path, n_workers: int = 2):
        self.folder = Path(folder)
        self.folder.mkdir(parents=True, exist_ok=True)
        self.scheduler_file = self.folder / "scheduler.json"
        self.procs: dict[str, subprocess.Popen] = {}
        self._logs = []
        self._start("scheduler", [DASK, "scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard",
                                  "--scheduler-file", str(self.scheduler_file)])
        deadline = time.monotonic() + START_TIMEOUT_S
        while not self.scheduler_file.exists():
            self._check_alive("scheduler")
            if time.monotonic() > deadline:
                raise RuntimeError("dask scheduler did not start in time")
            time.sleep(0.1)
        self.address = json.loads(self.scheduler_file.read_text())["address"]
        self.n_started = 0
        for _ in range(n_workers):
            self.add_worker()
        self.wait_for_workers(n_workers)

    def _start(self, name: str, cmd: list[str]) -> None:
        log = open(self.folder / f"{name}.log", "wb")  # noqa: SIM115 - kept open for the process's life
        self._logs.append(log)
        env = dict(os.environ, PYTHONUNBUFFERED="1")
        self.procs[name] = subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT, env=env,
                                            start_new_session=True)

    def _check_alive(self, name: str) -> None:
        p = self.procs[name]
        if p.poll() is not None:
            raise RuntimeError(f"{name} exited with {p.returncode}: "
                               + (self.folder / f"{name}.log").read_text(errors="replace")[-2000:])

    def add_worker(self) -> str:
        name = f"w{self.n_started}"
        self.n_started += 1
        self._start(name, [DASK, "worker", self.address, "--name", name, "--nthreads", "1", "--nworkers", "1",
                           "--no-nanny", "--no-dashboard", "--host", "127.0.0.1", "--death-timeout", "60",
                           "--local-directory", str(self.folder / "dask-worker-space")])
        return name

    def client(self):
        from distributed import Client

        return Client(self.address, timeout="30s", set_as_default=False)

    def wait_for_workers(self, n: int) -> None:
        with self.client() as c:
            c.wait_for_workers(n, timeout=START_TIMEOUT_S)

    def alive_workers(self) -> list[str]:
        return [k for k, p in self.procs.items() if k != "scheduler" and p.poll() is None]

    def kill(self, name: str) -> None:
        """SIGKILL a worker (no clean shutdown: as if the machine died)."""
        p = self.procs[name]
        os.kill(p.pid, signal.SIGKILL)
        p.wait(timeout=STOP_TIMEOUT_S)

    def ensure_workers(self, n: int) -> None:
        while len(self.alive_workers()) < n:
            self.add_worker()
        self.wait_for_workers(n)

    def close(self) -> None:
        """Stop the workers (SIGTERM, then SIGKILL after a timeout), then the scheduler: a worker whose
        scheduler is gone first may wait for it."""
        order = [k for k in self.procs if k != "scheduler"] + ["scheduler"]
        for name in order:
            p = self.procs[name]
            if p.poll() is None:
                p.terminate()
                try:
                    p.wait(timeout=STOP_TIMEOUT_S)
                except subprocess.TimeoutExpired:
                    p.kill()
                    p.wait(timeout=STOP_TIMEOUT_S)
        for log in self._logs:
            log.close()


def run_cli(*argv) -> tuple[int, str, str]:
    """``python -m manipctl.cli ARGV`` in a subprocess: (exit code, stdout, stderr)."""
    p = subprocess.run([sys.executable, "-m", "manipctl.cli", *map(str, argv)],
                       capture_output=True, text=True, timeout=300, check=False)
    return p.returncode, p.stdout, p.stderr
