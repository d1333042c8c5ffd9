"""Compile the simulator's large shared numba kernels before the test suite starts (``make test``).

On a fresh clone every cache is empty, and the first tests of both pytest-xdist workers need the same big
compiled kernels: the sampled closed loop (``engine._closed_loop``, in three specialisations: a model-A plant
with a law that is not model-based, the model-based laws, a model-B plant) and the lane-blocked batch
(``lanes._block``), each tens of seconds of numba. manipctl._jit.cache's file lock makes them compile once, but
the worker that does not hold the lock waits idle meanwhile (and a test file stays on its worker, so the wait is
not filled). Here they are compiled *at the same time*, one per process, into numba's on-disk cache; the
workers then load them in milliseconds. The kernels shared by the jobs (the recursive dynamics, the generated
puma3 kernels, the plant) compile once under the same locks.

Nothing here is a test: a failure is reported and ``make test`` goes on (the tests then compile what they
need themselves, as without this step). ``--jobs 1`` runs the jobs one after the other in this process.
"""

from __future__ import annotations

import subprocess
import sys
import time

#: name -> source run in a fresh interpreter (each job is one process).
JOBS = {
    # the one-scenario closed loop (simulate, and the per-scenario batch that runs the same kernel) of a
    # model-A plant and a law that is not model-based
    "closed-loop": """
from manipctl.design import design_for_robot
from manipctl.simulation import Scenario, simulate, simulate_batch
b = design_for_robot("puma3", "linear", samples=500, polish=False)
simulate(b.model, b.design, Scenario(payload=1.0, duration=0.01))
simulate_batch(b.model, b.design, [Scenario(payload=1.0, duration=0.01)], lanes=False)
""",
    # its specialisation for a model-B plant (a structural perturbation)
    "closed-loop-model-b": """
from manipctl.design import design_for_robot
from manipctl.simulation import Scenario, simulate
b = design_for_robot("puma3", "linear", samples=500, polish=False)
simulate(b.model, b.design, Scenario(payload=1.0, duration=0.01, perturbation=0.5))
""",
    # and for the model-based laws (the nominal model's RNEA every sample)
    "closed-loop-model-law": """
from manipctl.design import design_for_robot
from manipctl.simulation import Scenario, simulate
b = design_for_robot("puma3", "pd-gravity", samples=500, polish=False)
simulate(b.model, b.design, Scenario(payload=1.0, duration=0.01))
""",
    # the lane-blocked batch (its own loop with the plant vectorised across lanes), with a hand-made linear
    # law (no decomposition: that part compiles in the other job meanwhile), then planar2's generated kernels
    # (with its lane kernel)
    "lanes": """
import numpy as np
from manipctl.description import load_robot
from manipctl.dynamics.codegen import dynamics_kernels
from manipctl.dynamics.integrated import build_model
from manipctl.dynamics.params import rigid_body_params
from manipctl.simulation import Scenario, simulate_batch
from manipctl.simulation.controllers import linear_arrays

class Linear:
    name = controller = "linear"
    control_period_s = 1e-3
    coordinator_period_s = None

    def controller_arrays(self, sample_times, coordinator_times, trajectory):
        return linear_arrays(np.tile([400.0, 40.0, 0.2], (3, 1)), np.zeros((len(sample_times), 3)))

    def to_dict(self):
        return {"name": self.name, "controller": self.controller}

simulate_batch(build_model(load_robot("puma3")), Linear(), [Scenario(payload=1.0, duration=0.01)], lanes=True)
dynamics_kernels(rigid_body_params(load_robot("planar2"), 0.0)).accel_lanes  # the lane kernel compiles on first use
""",
}


def main(argv: list[str]) -> int:
    jobs = 1 if "--jobs" in argv and argv[argv.index("--jobs") + 1] == "1" else len(JOBS)
    t0 = time.perf_counter()
    done: dict[str, tuple[int, float]] = {}  # name -> (exit code, seconds after the start)
    running = {}
    for name, src in JOBS.items():
        if jobs == 1:
            done[name] = (subprocess.run([sys.executable, "-c", src]).returncode, time.perf_counter() - t0)
        else:
            running[name] = subprocess.Popen([sys.executable, "-c", src])
    while running:
        for name, proc in list(running.items()):
            if proc.poll() is not None:
                done[name] = (proc.returncode, time.perf_counter() - t0)
                del running[name]
        time.sleep(0.1)
    took = time.perf_counter() - t0
    failed = [f"{name} (exit {code})" for name, (code, _) in done.items() if code != 0]
    if failed:
        sys.stdout.write(f"warm-up: {', '.join(failed)} failed after {took:.0f} s; the tests compile what they need\n")
    else:
        ends = ", ".join(f"{name} {done[name][1]:.0f} s" for name in JOBS)
        sys.stdout.write(f"warm-up: kernels compiled in {took:.0f} s (done after: {ends})\n")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
