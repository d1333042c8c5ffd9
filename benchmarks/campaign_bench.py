"""Benchmark: a payload + parameter campaign for puma3 / local, on a local Dask cluster versus one direct
``simulate_batch`` call on the same scenarios, in one run.

    .venv/bin/python benchmarks/campaign_bench.py                  # 10 000 scenarios, the reference campaign
    .venv/bin/python benchmarks/campaign_bench.py --samples 1000 --step 1e-3 --json out.json

Targets: 10 000 scenarios in < 30 s with the local cluster (2 workers x 1 thread on 2 cores), within
1.5 x of the direct call, and the stricter 1.2 x. Measured:

* ``direct_s``: one ``simulate_batch(model, design, scenarios, parallel=True)`` call (threads over
  all cores), scenarios built beforehand (``build_scenarios_s``), design made beforehand (``design_s``,
  timed warm: a second design after the warm-up).
* ``campaign_s``: ``run_campaign`` end to end: local cluster start, decomposition + design on a worker,
  every chunk (draws, scenarios, serial kernel per worker, Parquet), atomic writes, manifest, shutdown.
* ``ratio`` = campaign_s / direct_s; ``ratio_incl_design`` = campaign_s / (design_s + build_scenarios_s + direct_s).
* ``campaign_fixed_s`` = campaign_s - (sum of the chunks' compute times) / workers: what the campaign spends
  besides its chunks (cluster start, imports, design, kernel loads, waiting, shutdown), per worker.
* ``identical``: the campaign's metric columns equal the direct call's, bit for bit.

``--running-cluster``: the campaigns go to a local cluster started before the rounds (the same one the
campaign starts for itself) and warmed by a small campaign, as campaigns sent to a running scheduler are;
``campaign_s`` then counts the design (on a worker), the chunks and the writes, not the cluster's start.

The direct call and the campaign run in turn, ``--rounds`` times (default 2): every figure above is the
median over the rounds (each round's own figures are under ``rounds``), and the ratios are medians of each
round's ratio, since this machine's speed changes by up to 2x from one minute to the next.

Warm-up: both paths use numba's on-disk cache. This process first designs and runs a 2-scenario batch
with each kernel (``warmup_s``: compilation if the cache is stale, else loading it), so the direct number
is pure compute and the campaign's workers load the kernels from the cache, as in an installed package;
the campaign's number includes its cluster start, its own design, the workers' imports and cache loads.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import tempfile
import time
from pathlib import Path

import numpy as np


def campaign_dict(samples: int, duration: float, step: float | None, design_samples: int, chunk_size: int) -> dict:
    sim = {"duration": duration, "control_period": 0.001}
    if step is not None:
        sim["step"] = step
    return {
        "name": "bench-puma3-local",
        "robot": "puma3",
        "design_samples": design_samples,
        "chunk_size": chunk_size,
        "designs": [{"name": "local", "controller": "local",
                     "options": {"bounds": "ratio", "error_scaling": 100, "boundary_layer": "sampled"}}],
        "scenarios": {"samples": samples, "seed": 7, "payload": {"uniform": [0.0, 20.0]},
                      "scale": {"motor.resistance": {"normal": [1.0, 0.05]}, "link.mass": {"uniform": [0.9, 1.1]}}},
        "simulation": sim,
        "metrics": ["max_abs_error", "rms_error", "max_abs_voltage", "status"],
    }


def _round(args, campaign, ctx, base, n, traj, tmp: Path, design_s: float, client=None) -> dict:
    """One direct call and one campaign on the same scenarios, one after the other (the campaign on
    ``client``'s cluster if given, else on its own local cluster); ``design_s`` is the direct call's warm design
    time (for ``ratio_incl_design``)."""
    from manipctl.simulation import simulate_batch
    from manipctl.campaigns.engine import read_results, run_campaign, scenario_for_draw

    out: dict = {}
    if not args.skip_direct:
        # -- direct: one simulate_batch on the same scenarios -------------------------------
        t0 = time.perf_counter()
        scenarios = [scenario_for_draw(campaign, campaign.space.draw(i, n), base) for i in range(args.samples)]
        out["build_scenarios_s"] = time.perf_counter() - t0
        t0 = time.perf_counter()
        rows = simulate_batch(ctx.model, ctx.design, scenarios, traj, parallel=True)
        out["direct_s"] = time.perf_counter() - t0
        out["direct_per_scenario_ms"] = 1e3 * out["direct_s"] / args.samples
        direct = np.array([list(r["max_e_q"]) for r in rows], dtype=float)
        del rows, scenarios

    # -- campaign on the local cluster (end to end) ------------------------------------------
    marks = {}

    def progress(p):
        if p.phase == "chunk" and "first_chunk" not in marks:
            marks["first_chunk"] = p.elapsed_s

    folder = tmp / f"out-{time.monotonic_ns()}"
    t0 = time.perf_counter()
    if client is None:
        outcome = run_campaign(campaign, folder, workers=args.workers, progress=progress)
    else:
        outcome = run_campaign(campaign, folder, client=client, progress=progress)
    out["campaign_s"] = time.perf_counter() - t0
    out["campaign_first_chunk_s"] = float(marks.get("first_chunk", float("nan")))
    out["campaign_complete"] = outcome.complete
    out["campaign_diverged"] = outcome.diverged
    chunk_walls = [c["wall_s"] for c in outcome.manifest["chunks"]]
    out["chunk_compute_s_sum"] = float(np.sum(chunk_walls))
    out["chunks"] = len(chunk_walls)
    out["worker_per_scenario_ms"] = 1e3 * out["chunk_compute_s_sum"] / args.samples
    # what the campaign spends besides its chunks' compute, spread over the workers
    out["campaign_fixed_s"] = out["campaign_s"] - out["chunk_compute_s_sum"] / args.workers
    table = read_results(folder)
    if not args.skip_direct:
        out["ratio"] = out["campaign_s"] / out["direct_s"]
        out["ratio_incl_design"] = out["campaign_s"] / (design_s + out["build_scenarios_s"] + out["direct_s"])
        camp = table[[f"max_abs_error[{j}]" for j in campaign.joint_names]].to_numpy(dtype=float)
        out["identical"] = bool(np.array_equal(direct, camp, equal_nan=True))
    out["campaign_per_scenario_ms"] = 1e3 * out["campaign_s"] / args.samples
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--samples", type=int, default=10000)
    ap.add_argument("--duration", type=float, default=3.0)
    ap.add_argument("--step", type=float, default=None, help="RK4 step, s (default: the Scenario default, 1e-4)")
    ap.add_argument("--design-samples", type=int, default=20000)
    ap.add_argument("--chunk-size", type=int, default=128)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--skip-direct", action="store_true")
    ap.add_argument("--rounds", type=int, default=2,
                    help="direct call and campaign in turn, this many times (the ratios are per round)")
    ap.add_argument("--running-cluster", action="store_true",
                    help="send the campaigns to a local cluster started beforehand, as the campaign starts its own, "
                         "and warmed by a small campaign (its start, imports and first kernel loads not timed): "
                         "campaigns sent to a running scheduler")
    ap.add_argument("--json", help="also write the result here")
    args = ap.parse_args(argv)

    import yaml

    from manipctl.simulation import simulate_batch
    from manipctl.campaigns.engine import make_design, scenario_for_draw
    from manipctl.campaigns.spec import load_campaign

    out: dict = {"samples": args.samples, "duration_s": args.duration, "step_s": args.step,
                 "workers": args.workers, "chunk_size": args.chunk_size, "design_samples": args.design_samples,
                 "cpus": os.cpu_count(), "python": platform.python_version(),
                 "loadavg_1min_at_start": os.getloadavg()[0]}
    with tempfile.TemporaryDirectory(prefix="campaign-bench-") as tmp:
        path = Path(tmp) / "bench.yaml"
        path.write_text(yaml.safe_dump(campaign_dict(args.samples, args.duration, args.step, args.design_samples,
                                                     args.chunk_size), sort_keys=False))
        campaign = load_campaign(path)
        out["step_s"] = campaign.base_scenario().step

        # -- warm-up: numba compiles (or loads from its on-disk cache) both kernels once, so the
        # workers started below load them from the cache, as they do in an installed package
        t0 = time.perf_counter()
        ctx = make_design(campaign, campaign.designs[0])
        base = campaign.base_scenario()
        n = campaign.robot.n
        traj = ctx.design.trajectory
        warm = [scenario_for_draw(campaign, campaign.space.draw(i, n), base) for i in range(2)]
        simulate_batch(ctx.model, ctx.design, warm, traj, parallel=True)
        simulate_batch(ctx.model, ctx.design, warm, traj, parallel=False)
        out["warmup_s"] = time.perf_counter() - t0
        # the design once more, warm (the first one above loaded or compiled its kernels)
        t0 = time.perf_counter()
        ctx = make_design(campaign, campaign.designs[0])
        out["design_s"] = time.perf_counter() - t0

        client = cluster = None
        if args.running_cluster:
            from manipctl.campaigns.engine import _close, _connect, run_campaign

            # the same cluster as run_campaign's own (engine._connect), started once, then a small campaign of
            # the same design (its workers import, load the kernels and make the design once)
            client, cluster, out["cluster"] = _connect(None, args.workers, 30.0)
            small = Path(tmp) / "small.yaml"
            small.write_text(yaml.safe_dump(campaign_dict(2 * args.chunk_size * args.workers, args.duration, args.step,
                                                          args.design_samples, args.chunk_size), sort_keys=False))
            t0 = time.perf_counter()
            run_campaign(load_campaign(small), Path(tmp) / "warm", client=client)
            out["running_cluster_warmup_s"] = time.perf_counter() - t0
        rounds = []
        try:
            for _ in range(max(1, args.rounds)):
                rounds.append(_round(args, campaign, ctx, base, n, traj, Path(tmp), out["design_s"], client))
        finally:
            if client is not None:
                _close(client, cluster)
    keys = [k for k in rounds[0] if isinstance(rounds[0][k], float) and "ratio" not in k]
    for k in keys:  # medians over the rounds
        out[k] = float(np.median([r[k] for r in rounds]))
    out["rounds"] = rounds
    out["identical"] = all(r.get("identical", True) for r in rounds)
    out["campaign_complete"] = all(r["campaign_complete"] for r in rounds)
    out["campaign_diverged"] = max(r["campaign_diverged"] for r in rounds)
    out["chunks"] = rounds[0]["chunks"]
    out["loadavg_1min_at_end"] = os.getloadavg()[0]  # > workers: other processes shared the cores
    out["target_30s_met"] = out["campaign_s"] < 30.0
    if not args.skip_direct:
        # the median over rounds of each round's campaign / direct (one round: the two timed one after the other)
        out["ratio"] = float(np.median([r["ratio"] for r in rounds]))
        out["ratio_incl_design"] = float(np.median([r["ratio_incl_design"] for r in rounds]))
        out["target_1_5x_met"] = out["ratio"] <= 1.5
        # the stricter target (the second key counts the direct call's design and scenarios, which
        # the campaign makes itself)
        out["target_1_2x_met"] = out["ratio"] <= 1.2
        out["target_1_2x_met_incl_design"] = out["ratio_incl_design"] <= 1.2
    text = json.dumps(out, indent=2)
    print(text)
    if args.json:
        Path(args.json).write_text(text + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
