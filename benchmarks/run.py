"""manipctl against its peers: one closed-loop run of puma3, puma560 and panda, batches, compile and start-up.

    .venv/bin/python benchmarks/run.py                 # what `make bench` runs; writes benchmarks/results.json
    .venv/bin/python benchmarks/run.py --quick         # fewer repetitions, no cold-compile measurement
    .venv/bin/python benchmarks/run.py --section arms  # only the single runs of puma3, puma560 and panda

The scenario: a 5 s run, control period 1 ms, one RK4 step of 1 ms per sample, plant model A
(links + reflected rotor inertia + viscous friction + armature circuit), payload 10 kg, the `local`
decentralized robust controller (puma3: ``DesignOptions(controller="local", bounds="ratio",
error_scaling=100.0, boundary_layer="sampled")``; puma560 and panda: ``"local"`` on the default 0.5 rad
cycloidal move; panda, a URDF arm, at its rated 3 kg with the documented local law as in study 21: ratio
bounds, omega_c = 100, the sampled boundary layer and the decentralized feed-forward, since the literal one
diverges there). What is timed (medians over repetitions in this one run; manipctl and its peers in turn,
round after round, and each ratio is the median over rounds of the two times of one round, since this
machine's speed changes within minutes):

* ``manipctl_ms``: the compiled closed loop of :func:`manipctl.simulation.simulate` (its
  ``SimResult.wall_time_s``: measurement, controller, ZOH, RK4, logging of every sample);
  ``manipctl_simulate_ms`` is the whole ``simulate()`` call as a user makes it, repeated with the same
  design and scenario (flat-array preparation; the design's schedules and ``xd`` on this time grid are
  computed on the first call and reused from then on; the result's xarray Dataset is built on first
  access, which the timing does not include) and ``manipctl_recursive_ms`` the same loop on the general
  recursive kernels instead of the generated closed forms;
* ``pinocchio_loop_ms``: the same plant and the same control law (the design's arrays, sampled and
  held, acceleration-sensor reading) in a Python RK4 loop over ``pin.aba`` (``model.armature = J_r``);
* ``rtb_loop_ms``: the same with the Robotics Toolbox's ``accel`` (if it is installed);
* ``mujoco_rollout_ms`` / ``mujoco_step_loop_ms``: MuJoCo has no motor states: the arm (same inertials,
  ``armature = J_r``, ``damping = B_r``) under PD + gravity compensation (position and velocity actuators,
  body ``gravcomp``), RK4 at 1 ms, in ``mujoco.rollout`` (C loop) and in an ``mj_step`` Python loop.

Checks: the Pinocchio and toolbox loops must reproduce manipctl's joint trajectory (max |dq| over all
samples <= 1e-9 rad: same plant, same law, only round-off differs), MuJoCo's must reproduce the same
torque-level system integrated with Pinocchio (<= 1e-9 rad), and manipctl's 1 ms run must agree with a
0.1 ms reference run of the same scenario to <= 1e-4 rad (``max_abs_dev_rad``).
"""

from __future__ import annotations

import argparse
import json
import os
import pickle
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

import manipctl

# 512-bit vectors on AVX-512 CPUs, before any kernel is compiled (peers imports manipctl's kernels); also
# written to os.environ, so the fresh processes this script starts (batch, start-up) compile the same way
manipctl.configure_simd()

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

import peers  # noqa: E402

PAYLOAD = 10.0
#: Arms whose rated payload is below PAYLOAD run at their rated payload.
PAYLOADS = {"panda": 3.0}
DURATION = 5.0
STEP = 1e-3
#: Peers simulate the same plant and law: only round-off separates the trajectories.
AGREE_RAD = 1e-9
#: The accuracy required against the 0.1 ms reference.
ACCURACY_RAD = 1e-4
TARGETS = {"puma3": {"manipctl_ms": 3.0, "pinocchio": 50.0, "mujoco": 10.0},
           "puma560": {"pinocchio": 10.0, "mujoco": 3.0}, "panda": {"pinocchio": 30.0, "mujoco": 5.0},
           "batch_per_s": 3000.0, "start_s": 2.0,
           "batch_rss_mib": 2048.0}


def _interleaved(timed: dict, rounds: int) -> dict[str, list[list[float]]]:
    """Time the callables of ``timed`` in turn, round after round -> ``{name: [[s of each call] per round]}``.

    ``timed`` maps a name to ``(fn, calls per round, rounds it takes part in)``. A callable that returns a
    float reports its own time (a ``simulate()`` call reports its compiled loop's wall time). This machine's
    speed changes by up to 2x from one minute to the next; timing two things in the same round, seconds
    apart, makes their ratio (taken per round, then the median over rounds) insensitive to it, where the
    ratio of two medians measured a minute apart is not."""
    out: dict[str, list[list[float]]] = {name: [] for name in timed}
    for r in range(rounds):
        for name, (fn, calls, upto) in timed.items():
            if r >= upto:
                continue
            ts = []
            for _ in range(calls):
                t0 = time.perf_counter()
                own = fn()
                ts.append(own if isinstance(own, float) else time.perf_counter() - t0)
            out[name].append(ts)
    return out


def _round_ratio(num: list[list[float]], den: list[list[float]]) -> float:
    """Median over the rounds both took part in of (num's median in the round / den's median in the round)."""
    return float(np.median([np.median(a) / np.median(b) for a, b in zip(num, den)]))


def _flat(rounds: list[list[float]]) -> list[float]:
    return [t for ts in rounds for t in ts]


def _median_time(fn, reps: int) -> tuple[float, list[float], object]:
    out = None
    ts = []
    for _ in range(reps):
        t0 = time.perf_counter()
        out = fn()
        ts.append(time.perf_counter() - t0)
    return float(np.median(ts)), ts, out


def machine() -> str:
    cpu = platform.processor() or "unknown CPU"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    mem = ""
    try:
        kb = int(next(ln for ln in Path("/proc/meminfo").read_text().splitlines() if ln.startswith("MemTotal")).split()[1])
        mem = f", {kb / 2**20:.0f} GiB RAM"
    except (OSError, StopIteration, ValueError):
        pass
    return f"{cpu}, {os.cpu_count()} cores{mem}, {platform.system()} {platform.release()}, Python {platform.python_version()}"


def versions() -> dict:
    import numba

    out = {"numpy": np.__version__, "numba": numba.__version__}
    for mod, name in (("pinocchio", "pinocchio"), ("mujoco", "mujoco"), ("roboticstoolbox", "roboticstoolbox")):
        try:
            m = __import__(mod)
            out[name] = getattr(m, "__version__", "?")
        except Exception:  # noqa: BLE001 - an optional peer
            out[name] = None
    return out


# ------------------------------------------------------------------------------------------------
def build_designs(log):
    from manipctl.design import design_for_robot
    from manipctl.description import load_robot
    from manipctl.trajectory import robot_default_trajectory
    from manipctl.design.options import DesignOptions

    t0 = time.perf_counter()
    b3 = design_for_robot("puma3", DesignOptions(controller="local", bounds="ratio", error_scaling=100.0,
                                                 boundary_layer="sampled"))
    b3lin = design_for_robot("puma3", DesignOptions(controller="linear"), decomposition=b3.decomposition)
    log(f"puma3 designs built in {time.perf_counter() - t0:.1f} s (local certificate holds: "
        f"{b3.design.certificate.holds})")
    t0 = time.perf_counter()
    traj6 = robot_default_trajectory(load_robot("puma560"))
    try:
        b6 = design_for_robot("puma560", "local", trajectory=traj6)
        log(f"puma560 local design built in {time.perf_counter() - t0:.1f} s (certificate holds: "
            f"{b6.design.certificate.holds})")
    except Exception as exc:  # noqa: BLE001 - reported, not hidden
        log(f"puma560 local design FAILED: {exc}")
        b6 = None
    t0, c0 = time.perf_counter(), time.process_time()
    traj7 = robot_default_trajectory(load_robot("panda"))
    try:
        # the literal local law diverges on panda (docs/reproduce.md, study 21): the documented one, as in study 21
        b7 = design_for_robot("panda", DesignOptions(controller="local", bounds="ratio", error_scaling=100.0,
                                                     boundary_layer="sampled", feedforward=True), trajectory=traj7)
        log(f"panda local design built in {time.perf_counter() - t0:.1f} s wall, {time.process_time() - c0:.1f} s CPU "
            f"(certificate holds: {b7.design.certificate.holds})")
    except Exception as exc:  # noqa: BLE001 - reported, not hidden
        log(f"panda local design FAILED: {exc}")
        b7 = None
    return b3, b3lin, b6, traj6, b7, traj7


def case(name, bundle, design, traj, reps, log, with_rtb=True, payload=PAYLOAD):
    """Time manipctl and the peers on one robot; returns the results dict of the case."""
    from manipctl.dynamics.params import rigid_body_params
    from manipctl.dynamics.recursive import bias
    from manipctl.simulation import Scenario, simulate
    from manipctl.simulation.engine import prepare_run

    model = bundle.model
    n = model.n
    sc = Scenario(payload=payload, duration=DURATION, step=STEP, control_period=STEP)
    res = {"n_joints": n, "controller": design.controller, "payload_kg": payload, "duration_s": DURATION,
           "step_s": STEP}
    # ---- manipctl (warm up: compile or load the caches; not timed)
    r = simulate(model, design, sc, traj)
    if r.status != "ok":
        log(f"{name}: manipctl run status {r.status}: {r.message}")
        res.update(status=r.status, message=r.message)
        return res  # nothing to compare a diverged run with
    prep = prepare_run(model, design, sc, traj)
    res["dynamics_kernels"] = prep.kernels.method
    res["dynamics_params"] = prep.kernels.n_params
    q_m = np.asarray(r["q"])
    simulate(model, design, sc, traj, dynamics="recursive")
    rw = [simulate(model, design, sc, traj, dynamics="recursive").wall_time_s for _ in range(max(3, reps // 3))]
    res["manipctl_recursive_ms"] = 1e3 * float(np.median(rw))
    # ---- accuracy against the 0.1 ms reference of the same scenario
    ref = simulate(model, design, sc.with_(step=STEP / 10), traj)
    res["max_abs_dev_rad"] = float(np.abs(q_m - np.asarray(ref["q"])).max())
    res["max_tracking_error_rad"] = float(np.abs(q_m - np.asarray(r.dataset["q_d"].values)).max())
    # ---- the peers on model A with the same law: one run each for the same-trajectory checks (and warm-up)
    p = rigid_body_params(prep.plant_model.robot, payload)
    mot = peers.motor_arrays(prep.plant_model)
    law = peers.make_law(prep.ca)
    ns = prep.resolved.n_samples
    pm = peers.pinocchio_model(p, mot["Jr"])
    xf, Q = peers.pinocchio_model_a_loop(pm, mot, prep.x0a, prep.xd, law, STEP, ns)
    res["pinocchio_vs_manipctl_max_dq_rad"] = float(np.abs(Q - q_m).max())
    t_law, _, _ = _median_time(lambda: [law(k, np.zeros(3 * n)) for k in range(ns - 1)], 3)
    res["peer_law_share_ms"] = 1e3 * t_law
    totals: list[float] = []

    def manipctl_run() -> float:
        t0 = time.perf_counter()
        w = simulate(model, design, sc, traj).wall_time_s
        totals.append(time.perf_counter() - t0)
        return float(w)

    rounds = max(3, reps // 4)
    per_round = max(3, -(-reps // rounds))
    timed = {"manipctl": (manipctl_run, per_round, rounds),
             "pinocchio_loop": (lambda: peers.pinocchio_model_a_loop(pm, mot, prep.x0a, prep.xd, law, STEP, ns), 1,
                                rounds)}
    if with_rtb and versions().get("roboticstoolbox"):
        try:
            rob = peers.rtb_robot(p, prep.plant_model)
            xr, Qr = peers.rtb_model_a_loop(rob, mot, prep.x0a, prep.xd, law, STEP, ns)
            res["rtb_vs_manipctl_max_dq_rad"] = float(np.abs(Qr - q_m).max())
            timed["rtb_loop"] = (lambda: peers.rtb_model_a_loop(rob, mot, prep.x0a, prep.xd, law, STEP, ns), 1, 2)
        except Exception as exc:  # noqa: BLE001 - optional peer
            log(f"{name}: Robotics Toolbox peer failed: {exc}")
    # ---- MuJoCo: torque level (no motor states), PD + gravity compensation
    try:
        q0 = prep.xd[0, 0].copy()
        M, _ = bias(p, q0, np.zeros(n))
        H = np.diag(M) + mot["Jr"]
        w = 20.0  # rad/s, critically damped on the diagonal inertia at q0
        kp, kv = H * w * w, 2.0 * H * w
        nst = ns - 1
        ctrl = np.ascontiguousarray(np.concatenate([prep.xd[:nst, 0], prep.xd[:nst, 1]], axis=1))
        mm, md, s0 = peers.mujoco_setup(peers.mjcf(p, mot["Jr"], mot["Br"], kp, kv, STEP), q0)
        Qm, _ = peers.mujoco_rollout(mm, md, s0, ctrl)
        Qs, _ = peers.mujoco_step_loop(mm, md, s0, ctrl)
        Qp, _ = peers.pinocchio_torque_loop(pm, mot["Br"], kp, kv, q0, prep.xd[:nst, 0], prep.xd[:nst, 1], STEP)
        res["mujoco_vs_pinocchio_torque_max_dq_rad"] = float(np.abs(Qm - Qp).max())
        res["mujoco_step_vs_rollout_max_dq_rad"] = float(np.abs(Qs - Qm).max())
        res["torque_level_max_tracking_error_rad"] = float(np.abs(Qp - prep.xd[1:, 0]).max())
        timed["mujoco_rollout"] = (lambda: peers.mujoco_rollout(mm, md, s0, ctrl), per_round, rounds)
        timed["mujoco_step_loop"] = (lambda: peers.mujoco_step_loop(mm, md, s0, ctrl), max(1, per_round // 3), rounds)
    except Exception as exc:  # noqa: BLE001 - optional peer
        log(f"{name}: MuJoCo peer failed: {exc}")
    # ---- the timings, interleaved (see _interleaved): manipctl and every peer once per round, in turn
    times = _interleaved(timed, rounds)
    walls = _flat(times["manipctl"])
    res["manipctl_ms"] = 1e3 * float(np.median(walls))
    res["manipctl_min_ms"] = 1e3 * float(np.min(walls))
    res["manipctl_simulate_ms"] = 1e3 * float(np.median(totals))
    res["timing_rounds"] = rounds
    for key in ("pinocchio_loop", "rtb_loop", "mujoco_rollout", "mujoco_step_loop"):
        if key in times:
            res[f"{key}_ms"] = 1e3 * float(np.median(_flat(times[key])))
            res[f"{key}_ratio"] = _round_ratio(times[key], times["manipctl"])
    return res


# ------------------------------------------------------------------------------------------------
def batch_scenarios(model, n_scen: int, seed: int = 0):
    from manipctl.simulation import ParameterScale, Scenario

    rng = np.random.default_rng(seed)
    base = Scenario(duration=DURATION, step=STEP, control_period=STEP)
    pays = rng.uniform(0.0, 20.0, n_scen)
    scales = rng.uniform(0.9, 1.1, (n_scen, model.n))
    return [base.with_(payload=float(pays[s]), parameter_scale=ParameterScale(link_mass=tuple(scales[s])))
            for s in range(n_scen)]


_BATCH_SCRIPT = r"""
import json, pickle, sys
sys.path.insert(0, {here!r})
import run
bundle = pickle.load(open({path!r}, "rb"))
print(json.dumps(run.batch(bundle, bundle.design, {n}, {reps}, lambda m: None)))
"""


def batch_isolated(bundle, n_scen, reps, log) -> dict:
    """:func:`batch` in a fresh process, as a batch study runs it. In this benchmark's own process the peers
    (MuJoCo, Pinocchio, the Robotics Toolbox) ran before; the in-process figure is reported too
    (``after_peers_in_process``). On this machine the two-thread figure varies from run to run (one
    in-process run gave 3,004/s, a script with and without a MuJoCo/Pinocchio case before the batch
    3,857 / 4,768/s, a later benchmark 4,259 / 4,306/s), so both are recorded rather than explained."""
    with tempfile.TemporaryDirectory() as tmp:
        path = os.path.join(tmp, "bundle.pkl")
        with open(path, "wb") as fh:
            pickle.dump(bundle, fh)
        _, line = _subprocess(_BATCH_SCRIPT.format(here=str(HERE), path=path, n=n_scen, reps=reps))
    out = json.loads(line)
    out["process"] = "fresh process (benchmarks/run.py batch_isolated)"
    return out


def batch(bundle, design, n_scen, reps, log):
    import numba

    from manipctl.simulation import simulate_batch

    model = bundle.model
    scs = batch_scenarios(model, n_scen)
    simulate_batch(model, design, scs[:4])  # warm-up (cache load)
    from manipctl._jit import simd

    out = {"n_scenarios": n_scen, "timing_rounds": reps,
           "scenario": "puma3 local, 5 s at 1 ms, payload U(0, 20) kg x link-mass scale U(0.9, 1.1)",
           "vector_width_bits": simd.vector_width(), "vector_width": simd.status()}
    n_threads = numba.config.NUMBA_NUM_THREADS
    simulate_batch(model, design, scs[:4], lanes=False)
    bad = []

    def on(threads, lanes=True):
        def run():
            numba.set_num_threads(threads)
            rows = simulate_batch(model, design, scs, lanes=lanes)
            bad.append(sum(r["status"] != "ok" for r in rows))
        return run

    # one thread, all threads and the per-scenario path in turn, round after round (see _interleaved)
    times = _interleaved({"one": (on(1), 1, reps), "all": (on(n_threads), 1, reps),
                          "per_scenario": (on(n_threads, lanes=False), 1, max(1, reps // 2))}, reps)
    numba.set_num_threads(n_threads)
    for threads, key in ((1, "single_thread_scenarios_per_s"), (n_threads, "scenarios_per_s")):
        t = float(np.median(_flat(times["one" if threads == 1 else "all"])))
        out[key] = n_scen / t
        out[f"seconds_{threads}_threads"] = t
    out["threads"] = n_threads
    if max(bad):
        log(f"batch: {max(bad)} of {n_scen} scenarios diverged")
    out["parallel_speedup"] = _round_ratio(times["one"], times["all"])
    # the peer in the same run: one scenario per thread (no lanes), all threads
    out["per_scenario_path_scenarios_per_s"] = n_scen / float(np.median(_flat(times["per_scenario"])))
    out["lanes_speedup"] = _round_ratio(times["per_scenario"], times["all"])
    # where the time goes: the Python preparation of each scenario (resolve, plant parameters, packing),
    # measured on the same scenarios cut to 2 ms (2 control samples: the compiled part is negligible)
    short = [sc.with_(duration=2 * STEP) for sc in scs]
    simulate_batch(model, design, short[:4])
    t0 = time.perf_counter()
    simulate_batch(model, design, short)
    prep = (time.perf_counter() - t0) / n_scen
    out["prep_ms_per_scenario"] = 1e3 * prep
    out["compiled_ms_per_scenario_all_threads"] = 1e3 * (out[f"seconds_{n_threads}_threads"] / n_scen - prep)
    return out


#: The laws of batch_by_law and their design options (puma3, the decomposition of the benchmark's design).
BATCH_LAWS = {"linear": {}, "pd": {}, "local": "tuned", "global": "tuned", "centralized": "tuned", "hier1": "tuned",
              "hier2": "tuned"}


def batch_by_law(bundle, n_scen, reps, log) -> dict:
    """Per law: the batch of :func:`batch` (1,000 puma3 scenarios, metrics only) on all threads and on one,
    and the single run's compiled loop (the 5 s puma3 run of :func:`case`), all in this one process:
    ``{law: {"scenarios_per_s", "single_thread_scenarios_per_s", "single_run_ms", ...}}``. Every law runs
    in lane blocks (model-A plants); the designs are built on the bundle's decomposition with the
    options of the benchmark's local design ("tuned") or the defaults."""
    import warnings

    import numba

    from manipctl.design import design as make_design
    from manipctl.design.options import DesignOptions
    from manipctl.simulation import Scenario, simulate, simulate_batch

    model = bundle.model
    traj = bundle.design.trajectory
    tuned = dict(bounds="ratio", error_scaling=100.0, boundary_layer="sampled")
    scs = batch_scenarios(model, n_scen)
    sc1 = Scenario(payload=PAYLOAD, duration=DURATION, step=STEP, control_period=STEP)
    n_threads = numba.config.NUMBA_NUM_THREADS
    designs = {}
    for law, opts in BATCH_LAWS.items():
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # the thesis move's jerk steps (reported by the design)
            designs[law] = make_design(bundle.decomposition,
                                       DesignOptions(controller=law, **(tuned if opts == "tuned" else opts)), traj)
        simulate(model, designs[law], sc1)
        simulate_batch(model, designs[law], scs[:4])  # warm-up (compile or cache load)
    diverged = {}

    def single(d):
        return lambda: float(simulate(model, d, sc1).wall_time_s)

    def on(law, threads):
        def run():
            numba.set_num_threads(threads)
            rows = simulate_batch(model, designs[law], scs)
            diverged[law] = sum(r["status"] != "ok" for r in rows)
        return run

    # every law's single run, one-thread batch and all-thread batch in turn, round after round (see
    # _interleaved): each ratio compares times of one round, seconds apart
    timed = {}
    for law in BATCH_LAWS:
        timed[(law, "single")] = (single(designs[law]), max(3, reps), reps)
        timed[(law, 1)] = (on(law, 1), 1, reps)
        timed[(law, n_threads)] = (on(law, n_threads), 1, reps)
    times = _interleaved(timed, reps)
    numba.set_num_threads(n_threads)
    out = {}
    for law in BATCH_LAWS:
        one, all_, sgl = times[(law, 1)], times[(law, n_threads)], times[(law, "single")]
        row = {"single_run_ms": 1e3 * float(np.median(_flat(sgl))),
               "single_thread_scenarios_per_s": n_scen / float(np.median(_flat(one))),
               "scenarios_per_s": n_scen / float(np.median(_flat(all_))), "threads": n_threads,
               "parallel_speedup": _round_ratio(one, all_), "timing_rounds": reps}
        # one thread's cost of a scenario over the single run's compiled loop (the same 5 s run), per round
        row["single_thread_cost_over_single_run"] = _round_ratio(one, sgl) / n_scen
        row["diverged"] = diverged[law]
        out[law] = row
        log(f"batch_by_law {law}: {row['scenarios_per_s']:,.0f}/s on {n_threads} threads, "
            f"{row['single_thread_scenarios_per_s']:,.0f}/s on one, single run {row['single_run_ms']:.2f} ms, "
            f"cost ratio {row['single_thread_cost_over_single_run']:.3f}, speed-up {row['parallel_speedup']:.2f}")
    for law, row in out.items():
        row["single_thread_cost_over_local"] = _round_ratio(times[(law, 1)], times[("local", 1)])
    return out


_MEM_SCRIPT = r"""
import pickle, resource, sys, time
sys.path.insert(0, {here!r})
import run
from manipctl.simulation import simulate_batch
model, design = pickle.load(open({path!r}, "rb"))
scs = run.batch_scenarios(model, {n})
t0 = time.perf_counter()
rows = simulate_batch(model, design, scs)
t = time.perf_counter() - t0
ok = sum(r["status"] == "ok" for r in rows)
print(len(rows), ok, t, resource.getrusage(resource.RUSAGE_SELF).ru_maxrss)
"""

_START_SCRIPT = r"""
import time
t0 = time.perf_counter()
import pickle
from manipctl.simulation import Scenario, simulate
t1 = time.perf_counter()
model, design = pickle.load(open({path!r}, "rb"))
r = simulate(model, design, Scenario(payload={payload}, duration={duration}, step={step}, control_period={step}))
t2 = time.perf_counter()
print(t1 - t0, t2 - t1, r.status)
"""


def _subprocess(code: str, env=None) -> tuple[float, str]:
    t0 = time.perf_counter()
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, check=False)
    wall = time.perf_counter() - t0
    if out.returncode != 0:
        raise RuntimeError(out.stderr.strip().splitlines()[-1] if out.stderr.strip() else "subprocess failed")
    return wall, out.stdout.strip().splitlines()[-1]


def start_up(bundle, design, cold: bool, log) -> dict:
    out = {}
    with tempfile.TemporaryDirectory() as tmp:
        path = os.path.join(tmp, "design.pkl")
        with open(path, "wb") as fh:
            pickle.dump((bundle.model, design), fh)
        code = _START_SCRIPT.format(path=path, payload=PAYLOAD, duration=DURATION, step=STEP)
        walls = []
        for _ in range(3):
            wall, line = _subprocess(code)
            imp, first, status = line.split()
            walls.append((wall, float(imp), float(first)))
        walls.sort()
        wall, imp, first = walls[1]
        out.update({"second_process_total_s": wall, "second_process_import_s": imp,
                    "second_process_first_simulate_s": first})
        if cold:
            env = dict(os.environ)
            env["NUMBA_CACHE_DIR"] = os.path.join(tmp, "numba-cache")
            env["MANIPCTL_CACHE_DIR"] = os.path.join(tmp, "manipctl-cache")
            log("cold compile: a process with empty numba and codegen caches (takes a while) ...")
            wall, line = _subprocess(code, env)
            imp, first, status = line.split()
            out.update({"cold_process_total_s": wall, "cold_first_simulate_s": float(first)})
            wall, line = _subprocess(code, env)
            imp, first, status = line.split()
            out.update({"cold_then_warm_total_s": wall, "cold_then_warm_first_simulate_s": float(first)})
    return out


def memory(bundle, design, n_scen: int) -> dict:
    with tempfile.TemporaryDirectory() as tmp:
        path = os.path.join(tmp, "design.pkl")
        with open(path, "wb") as fh:
            pickle.dump((bundle.model, design), fh)
        wall, line = _subprocess(_MEM_SCRIPT.format(here=str(HERE), path=path, n=n_scen))
    n_rows, ok, t, rss_kb = line.split()
    return {"n_scenarios": int(n_rows), "ok": int(ok), "batch_seconds": float(t), "peak_rss_mib": int(rss_kb) / 1024.0}


# ------------------------------------------------------------------------------------------------
def table(results: dict) -> str:
    rows = [("manipctl (compiled loop, its default kernels: generated for the arm's geometry)", "manipctl_ms", None),
            ("manipctl simulate() end to end", "manipctl_simulate_ms", None),
            ("manipctl, recursive kernels", "manipctl_recursive_ms", None),
            ("Pinocchio `aba`, Python RK4 loop", "pinocchio_loop_ms", "pinocchio_loop_ratio"),
            ("Robotics Toolbox `accel`, Python RK4 loop", "rtb_loop_ms", "rtb_loop_ratio"),
            ("MuJoCo `mj_step` RK4, Python loop (no motor states)", "mujoco_step_loop_ms", "mujoco_step_loop_ratio"),
            ("MuJoCo `rollout`, C loop (no motor states)", "mujoco_rollout_ms", "mujoco_rollout_ratio")]
    robots = [r for r in ("puma3", "puma560", "panda") if results.get(r)]
    lines = ["| method | " + " | ".join(f"{r} 5 s run | x manipctl" for r in robots) + " |",
             "| --- | " + " | ".join("---: | ---:" for _ in robots) + " |"]
    for label, key, rkey in rows:
        cells = [label]
        for robot in robots:
            r = results.get(robot) or {}
            v = r.get(key)
            cells.append("-" if v is None else f"{v:,.2f} ms" if v < 100 else f"{v:,.0f} ms")
            rv = r.get(rkey) if rkey else None
            cells.append("-" if rv is None else f"{rv:,.1f}")
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def verdicts(res: dict) -> list[str]:
    out = []
    p3, p6, b = res.get("puma3", {}), res.get("puma560") or {}, res.get("batch", {})

    def v(ok, text):
        out.append(("MET     " if ok else "NOT MET ") + text)

    T = TARGETS
    if p3:
        v(p3["manipctl_ms"] <= T["puma3"]["manipctl_ms"], f"puma3 run {p3['manipctl_ms']:.2f} ms <= 3 ms")
        v(p3["manipctl_simulate_ms"] <= T["puma3"]["manipctl_ms"],
          f"puma3 simulate() end to end {p3['manipctl_simulate_ms']:.2f} ms <= 3 ms")
        v(p3.get("pinocchio_loop_ratio", 0) >= 50, f"puma3 {p3.get('pinocchio_loop_ratio', 0):.0f}x Pinocchio loop >= 50x")
        v(p3.get("mujoco_rollout_ratio", 0) >= 10, f"puma3 {p3.get('mujoco_rollout_ratio', 0):.1f}x MuJoCo rollout >= 10x")
        v(p3["max_abs_dev_rad"] <= ACCURACY_RAD, f"puma3 accuracy {p3['max_abs_dev_rad']:.2e} rad <= 1e-4 rad vs 0.1 ms")
    if p6:
        v(p6.get("pinocchio_loop_ratio", 0) >= 10, f"puma560 {p6.get('pinocchio_loop_ratio', 0):.0f}x Pinocchio loop >= 10x")
        v(p6.get("mujoco_rollout_ratio", 0) >= 3, f"puma560 {p6.get('mujoco_rollout_ratio', 0):.1f}x MuJoCo rollout >= 3x")
        v(p6["max_abs_dev_rad"] <= ACCURACY_RAD, f"puma560 accuracy {p6['max_abs_dev_rad']:.2e} rad <= 1e-4 rad")
    if b:
        v(b["scenarios_per_s"] >= T["batch_per_s"], f"batch {b['scenarios_per_s']:,.0f} scenarios/s >= 3,000/s "
          f"(single thread {b['single_thread_scenarios_per_s']:,.0f}/s, speed-up {b['parallel_speedup']:.2f}; "
          f"lanes {b['lanes_speedup']:.2f}x the per-scenario path; preparation {b['prep_ms_per_scenario']:.3f} ms "
          f"per scenario in Python, compiled part {b['compiled_ms_per_scenario_all_threads']:.3f} ms)")
    m = res.get("memory", {})
    if m:
        v(m["peak_rss_mib"] <= T["batch_rss_mib"], f"10,000-scenario batch peak RSS {m['peak_rss_mib']:.0f} MiB < 2 GiB")
    s = res.get("startup", {})
    if s:
        v(s["second_process_total_s"] <= T["start_s"], f"second process: first simulation done {s['second_process_total_s']:.2f} s "
          f"after launch (imports {s['second_process_import_s']:.2f} s, first simulate {s['second_process_first_simulate_s']:.2f} s)")
    p7 = res.get("panda") or {}
    if p7:
        v(p7.get("pinocchio_loop_ratio", 0) >= T["panda"]["pinocchio"],
          f"panda {p7.get('pinocchio_loop_ratio', 0):.0f}x Pinocchio loop >= {T['panda']['pinocchio']:g}x "
          f"({p7.get('dynamics_kernels', '?')} kernels)")
        v(p7.get("mujoco_rollout_ratio", 0) >= T["panda"]["mujoco"],
          f"panda {p7.get('mujoco_rollout_ratio', 0):.1f}x MuJoCo rollout >= {T['panda']['mujoco']:g}x")
        dev7 = p7.get("max_abs_dev_rad", float("inf"))
        v(dev7 <= ACCURACY_RAD, f"panda accuracy {dev7:.2e} rad <= 1e-4 rad"
          + (f" (run {p7['status']})" if p7.get("status") else ""))
    for robot, r in (("puma3", p3), ("puma560", p6), ("panda", p7)):
        for key in ("pinocchio_vs_manipctl_max_dq_rad", "rtb_vs_manipctl_max_dq_rad", "mujoco_vs_pinocchio_torque_max_dq_rad"):
            if key in r:
                v(r[key] <= AGREE_RAD, f"{robot} same trajectory: {key} = {r[key]:.1e} rad <= {AGREE_RAD:g}")
    return out


_README = """## Performance

`make bench` (`benchmarks/run.py`) builds the same arm in each available peer, checks that every peer
simulates the same trajectory, times each over several repetitions in one run and writes
`benchmarks/results.json`. Scenario: a 5 s run, 1 ms control period, one RK4 step of 1 ms per sample,
plant model A (links, reflected rotor inertia, viscous friction and the armature circuit), payload
10 kg, the `local` decentralized robust controller. Times are medians; manipctl and its peers are timed in
turn, round after round, and "x manipctl" is the median over the rounds of the peer's time over manipctl's
compiled loop in the same round (this machine's speed changes within minutes, so a ratio compares times taken
seconds apart).

Machine: {machine}; {versions}.

{table}

* **Same trajectory.** The Pinocchio and Robotics Toolbox loops run manipctl's plant *and* its control
  law (the design's arrays, sampled and held, with the acceleration-sensor reading): their joint
  trajectories equal manipctl's to {agree_pin:.0e} rad (largest |dq| over all samples). MuJoCo has no
  motor states: it runs the same arm (inertials, `armature = J_r`, `damping = B_r`) under PD + gravity
  compensation (actuators and body `gravcomp`) and reproduces that torque-level system integrated with
  Pinocchio to {agree_mj:.0e} rad. Of the Pinocchio loop's {pin3:.0f} ms, {law3:.0f} ms are the control law
  in numpy.
* **Accuracy.** manipctl's 1 ms run agrees with a 0.1 ms reference run of the same scenario to
  {dev3:.1e} rad (puma3) and {dev6:.1e} rad (puma560), well inside the 1e-4 rad requirement.
* **How.** The hot path is one compiled loop: measurement, controller, ZOH and RK4 run on borrowed
  array views (no reference counting per step), and the plant's joint acceleration comes from a C
  callback generated for the robot's geometry (`manipctl.dynamics.codegen`): sympy closed forms of
  M(q) and the bias (puma3: the expanded regressor over {np3} grouped inertial parameters; puma560 and the
  URDF arm panda: the unrolled Newton-Euler / composite-rigid-body recursion, D-H or joint placements), with
  the inertial parameters as runtime
  inputs, so payloads and parameter scalings reuse one compiled kernel. The general recursive kernels
  remain the fallback and the reference (`simulate(..., dynamics="recursive")`:
  {rec3:.1f} ms / {rec6:.1f} ms).
* **Batches.** `simulate_batch` of {nb:,} puma3 scenarios (payload and link-mass scale sampled),
  metrics only, end to end, in a fresh process: {bps:,.0f} scenarios/s on {bthreads} threads, {bps1:,.0f}/s on
  one thread (parallel speed-up {bsp:.2f}: one and two threads in turn, the median of {brounds} rounds' ratios).
  The same batch in the benchmark's own process, after the peers ran there: {aps:,.0f}/s on {bthreads} threads, {aps1:,.0f}/s on one (speed-up {asp:.2f}).
  The two-thread figure varies between runs on this machine (3,004-4,767/s seen for the same code).
  10,000 scenarios peak at {rss:.0f} MiB resident. Model-A batches run
  in lane blocks of 64 scenarios (`manipctl.simulation.lanes`: the generated dynamics and the
  linear / robust sample phase vectorised across scenarios), {lsp:.2f} x the one-scenario-per-thread
  path ({pps:,.0f}/s) in the same run. Of each scenario's {bper:.3f} ms (all threads), {prep:.3f} ms is
  the Python preparation and the result rows (`manipctl.simulation.batchprep`: the single run's formulas
  on stacked arrays), the rest compiled. Vector width: {vw} (`manipctl._jit.simd`; `MANIPCTL_SIMD=256`
  keeps LLVM's default).
* **Start-up.** numba's compiled code and the generated kernels are cached on disk. A new process
  with a saved design has its first 5 s simulation done {st_total:.2f} s after launch ({st_imp:.2f} s of it
  importing, {st_first:.2f} s the first `simulate`); with empty caches the first `simulate` compiles
  for {cold}.
"""


def readme_section(res: dict) -> str:
    p3, p6, b, m, s = res["puma3"], res.get("puma560") or {}, res["batch"], res["memory"], res["startup"]
    v = res["versions"]
    vers = ", ".join(f"{k} {val}" for k, val in v.items() if val)
    cold = f"{s['cold_first_simulate_s']:.0f} s" if "cold_first_simulate_s" in s else "(not measured in this run)"
    return _README.format(
        machine=res["machine"], versions=vers, table=table(res),
        agree_pin=max(p3.get("pinocchio_vs_manipctl_max_dq_rad", 0), p6.get("pinocchio_vs_manipctl_max_dq_rad", 0),
                      p3.get("rtb_vs_manipctl_max_dq_rad", 0), p6.get("rtb_vs_manipctl_max_dq_rad", 0), 1e-16),
        agree_mj=max(p3.get("mujoco_vs_pinocchio_torque_max_dq_rad", 0),
                     p6.get("mujoco_vs_pinocchio_torque_max_dq_rad", 0), 1e-16),
        pin3=p3.get("pinocchio_loop_ms", float("nan")), law3=p3.get("peer_law_share_ms", float("nan")),
        dev3=p3["max_abs_dev_rad"], dev6=p6.get("max_abs_dev_rad", float("nan")),
        rec3=p3["manipctl_recursive_ms"], rec6=p6.get("manipctl_recursive_ms", float("nan")),
        np3=p3.get("dynamics_params", "?"), nb=b["n_scenarios"], bps=b["scenarios_per_s"], bthreads=b["threads"], bps1=b["single_thread_scenarios_per_s"],
        bsp=b["parallel_speedup"], brounds=b["timing_rounds"], rss=m["peak_rss_mib"], lsp=b["lanes_speedup"],
        pps=b["per_scenario_path_scenarios_per_s"], vw=b.get("vector_width", "?"),
        aps=b.get("after_peers_in_process", {}).get("scenarios_per_s", float("nan")),
        aps1=b.get("after_peers_in_process", {}).get("single_thread_scenarios_per_s", float("nan")),
        asp=b.get("after_peers_in_process", {}).get("parallel_speedup", float("nan")), bper=1e3 / b["scenarios_per_s"], prep=b["prep_ms_per_scenario"], st_total=s["second_process_total_s"],
        st_imp=s["second_process_import_s"], st_first=s["second_process_first_simulate_s"], cold=cold)


def _panda(b7, traj7, reps, log):
    if b7 is None:
        return None
    log("panda ...")
    # the Robotics Toolbox peer is built from a D-H table: a URDF arm has none
    return case("panda", b7, b7.design, traj7, reps, log, with_rtb=False, payload=PAYLOADS["panda"])


def _single_runs(results: dict, args, reps, log):
    """The single closed-loop runs against their peers (puma3, puma3 with the linear law, puma560 when its
    design builds, panda) into ``results``; returns puma3's design bundle (the batch sections use it)."""
    b3, b3lin, b6, traj6, b7, traj7 = build_designs(log)
    log("puma3 ...")
    results["puma3"] = case("puma3", b3, b3.design, None, reps, log, with_rtb=not args.no_rtb)
    lin = case("puma3-linear", b3lin, b3lin.design, None, max(5, reps // 3), log, with_rtb=False)
    results["puma3_linear"] = {k: lin[k] for k in ("manipctl_ms", "manipctl_simulate_ms", "manipctl_recursive_ms",
                                                   "max_abs_dev_rad", "pinocchio_loop_ms", "pinocchio_loop_ratio",
                                                   "pinocchio_vs_manipctl_max_dq_rad") if k in lin}
    if b6 is not None:
        log("puma560 ...")
        results["puma560"] = case("puma560", b6, b6.design, traj6, reps, log, with_rtb=not args.no_rtb)
    results["panda"] = _panda(b7, traj7, reps, log)
    return b3


def _arms_section(args, reps, log) -> int:
    """``--section arms``: the single closed-loop runs of puma3, puma560 and panda in one run (the other keys of
    --json are kept; the verdicts are recomputed)."""
    from manipctl._jit import simd

    path = Path(args.json)
    results = json.loads(path.read_text()) if path.exists() else {}
    c0 = time.process_time()
    load0 = os.getloadavg()[0]
    _single_runs(results, args, reps, log)
    results["arms_conditions"] = {"machine": machine(), "versions": versions(), "vector_width": simd.status(),
                                  "load_average_1min": [load0, os.getloadavg()[0]],
                                  "cpu_s": time.process_time() - c0,
                                  "note": "puma3, puma560 and panda in one run (benchmarks/run.py --section arms)"}
    results["targets"] = TARGETS
    results["verdicts"] = verdicts(results)
    path.write_text(json.dumps(results, indent=2) + "\n")
    log("")
    log(table(results))
    for line in results["verdicts"]:
        log(line)
    log(f"wrote {args.json} (puma3, puma3_linear, puma560, panda)")
    return 0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="fewer repetitions, no cold-compile measurement")
    ap.add_argument("--reps", type=int, default=None, help="repetitions of the fast timings (default 21)")
    ap.add_argument("--batch", type=int, default=1000, help="scenarios in the timed batch (default 1000)")
    ap.add_argument("--memory-batch", type=int, default=10000, help="scenarios in the memory batch (default 10000)")
    ap.add_argument("--no-cold", action="store_true", help="skip the cold-compile measurement")
    ap.add_argument("--no-rtb", action="store_true", help="skip the Robotics Toolbox (slowest peer)")
    ap.add_argument("--json", default=str(HERE / "results.json"), help="output file")
    ap.add_argument("--readme", default=str(HERE / "README_SECTION.md"), help="README 'Performance' section")
    ap.add_argument("--section", choices=("batch_by_law", "arms"), default=None,
                    help="run only this section and update its key in --json (the other keys are kept)")
    args = ap.parse_args(argv)
    reps = args.reps or (7 if args.quick else 21)

    def log(msg):
        sys.stdout.write(msg + "\n")
        sys.stdout.flush()

    if args.section == "batch_by_law":
        from manipctl.design import design_for_robot
        from manipctl.design.options import DesignOptions

        b3 = design_for_robot("puma3", DesignOptions(controller="local", bounds="ratio", error_scaling=100.0,
                                                     boundary_layer="sampled"))
        path = Path(args.json)
        results = json.loads(path.read_text()) if path.exists() else {}
        nb = args.batch if not args.quick else min(args.batch, 400)
        results["batch_by_law"] = batch_by_law(b3, nb, 3, log)
        from manipctl._jit import simd

        # this section may run on another machine than the rest of the file: say where and how
        results["batch_by_law_conditions"] = {"machine": machine(), "vector_width": simd.status(),
                                              "load_average_1min": os.getloadavg()[0],
                                              "note": "section run alone (benchmarks/run.py --section batch_by_law)"}
        path.write_text(json.dumps(results, indent=2) + "\n")
        log(f"wrote {args.json} (batch_by_law)")
        return 0

    if args.section == "arms":
        return _arms_section(args, reps, log)

    results = {"machine": machine(), "versions": versions(),
               "note": "medians over repetitions in one run; *_ratio = the median over timing rounds of (peer time / "
                       "manipctl time in the same round): manipctl and its peers are timed in turn, round after round"}
    log(f"machine: {results['machine']}")
    b3 = _single_runs(results, args, reps, log)
    results.setdefault("puma560", None)  # no puma560 design: its row stays empty
    log("batch ...")
    nb = args.batch if not args.quick else min(args.batch, 400)
    results["batch"] = batch_isolated(b3, nb, 5, log)
    after = batch(b3, b3.design, nb, 3, log)  # the same in this process, after the peers
    results["batch"]["after_peers_in_process"] = {k: after[k] for k in (
        "scenarios_per_s", "single_thread_scenarios_per_s", "parallel_speedup")}
    log("batch by law ...")
    results["batch_by_law"] = batch_by_law(b3, nb, 3, log)
    log("memory (10,000 scenarios, metrics only) ...")
    results["memory"] = memory(b3, b3.design, args.memory_batch if not args.quick else 2000)
    log("start-up ...")
    results["startup"] = start_up(b3, b3.design, cold=not (args.quick or args.no_cold), log=log)
    results["targets"] = TARGETS
    results["verdicts"] = verdicts(results)
    Path(args.json).write_text(json.dumps(results, indent=2) + "\n")
    Path(args.readme).write_text(readme_section(results))
    log("")
    log(table(results))
    log("")
    b = results["batch"]
    log(f"batch of {b['n_scenarios']} puma3 scenarios: {b['scenarios_per_s']:,.0f}/s on {b['threads']} threads, "
        f"{b['single_thread_scenarios_per_s']:,.0f}/s on one (speed-up {b['parallel_speedup']:.2f})")
    for line in results["verdicts"]:
        log(line)
    log(f"wrote {args.json} and {args.readme}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
