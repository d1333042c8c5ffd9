"""Timing of the exported C laws: nanoseconds per ``step`` call of each law (compiled with -O2, double).

For each law (linear, pd, local, global, centralized, hier1, hier2) on puma3 the export is compiled with
the strict flags at -O2 together with a small C timing driver. The driver replays 10,000 random inputs
(the tests' distribution: errors mostly up to 0.05 rad, 1 rad/s, 30 rad/s^2 around the desired state, a tenth
tiny and a tenth huge) through every joint's ``step``:

* mean: the whole set, repeated, divided by the number of calls;
* worst case: each input's call repeated 100 times in a row, timed as a block, the best of 3 blocks (an
  interrupt is the machine's, not the input's), the largest per-call time over the 10,000 inputs
  (input-dependent paths: boundary layer, saturation).

Both include resetting the sample counter before each call. Results go to benchmarks/export_results.json.

Usage: python benchmarks/export_bench.py [--inputs 10000]
"""

from __future__ import annotations

import argparse
import json
import platform
import subprocess
import sys
import tempfile
import warnings
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
LAWS = ("linear", "pd", "local", "global", "centralized", "hier1", "hier2")
TUNED = dict(bounds="ratio", error_scaling=100.0, boundary_layer="sampled")
TARGET_LOCAL_NS = 200.0

DRIVER = r"""
#define _POSIX_C_SOURCE 200809L
#include <stdio.h>
#include <stdlib.h>
#include <time.h>
#include <stdint.h>
@INCLUDES@

static double now_ns(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec * 1e9 + (double)ts.tv_nsec;
}

int main(int argc, char **argv)
{
    FILE *f;
    long count, r, rep;
    int width = @WIDTH@, n = @N@, j;
    double *data;
    volatile mc_real sink = 0;
    if (argc < 3) return 2;
    count = atol(argv[2]);
    data = malloc(sizeof(double) * (size_t)(count * width));
    f = fopen(argv[1], "rb");
    if (!f || fread(data, sizeof(double), (size_t)(count * width), f) != (size_t)(count * width)) return 3;
    fclose(f);
    printf("{");
    for (j = 0; j < n; ++j) {
        double t0, best = 1e300, worst = 0.0, mean;
@SETUP@
        /* mean over the whole set, 20 passes (the best pass: the least disturbed by the machine) */
        for (rep = 0; rep < 20; ++rep) {
            t0 = now_ns();
            for (r = 0; r < count; ++r) {
                const double *row = data + r * width;
@CALL@
            }
            mean = (now_ns() - t0) / (double)count;
            if (mean < best) best = mean;
        }
        /* worst case: each input 100 times in a row, the best of 3 such blocks (an interrupt inside a
           block is the machine, not the input), the largest over the inputs */
        for (r = 0; r < count; ++r) {
            const double *row = data + r * width;
            double per = 1e300;
            int b;
            for (b = 0; b < 3; ++b) {
                double blk;
                t0 = now_ns();
                for (rep = 0; rep < 100; ++rep) {
@CALL@
                }
                blk = (now_ns() - t0) / 100.0;
                if (blk < per) per = blk;
            }
            if (per > worst) worst = per;
        }
        printf("%s\"%d\": {\"mean_ns\": %.3f, \"worst_ns\": %.3f}", j ? ", " : "", j, best, worst);
    }
    printf("}\n");
    free(data);
    return (int)(sink != sink);
}
"""


def driver_source(laws) -> str:
    n = laws.n
    width = 1 + 3 * n + n  # k, x (3N), message (N)
    includes = "\n".join(f'#include "joint_{c}.h"' for c in laws.c_names)
    calls = ["                switch (j) {"]
    for j, c in enumerate(laws.c_names):
        fill = (f"for (int m = 0; m < {3 * n}; ++m) in_{c}.x[m] = row[1 + m];" if laws.needs_all else
                f"in_{c}.q = row[{1 + 3 * j}]; in_{c}.qd = row[{2 + 3 * j}]; in_{c}.qdd = row[{3 + 3 * j}];")
        msg = ", &msg" if laws.hierarchical else ""
        calls.append(f"                case {j}: st_{c}.k = (uint32_t)row[0]; {fill} "
                     f"sink = mc_{c}_step(&st_{c}, &in_{c}{msg}); break;")
    calls.append("                default: break;\n                }")
    decl = [f"        mc_{c}_state st_{c}; mc_{c}_input in_{c};" for c in laws.c_names]
    decl += [f"        mc_{c}_init(&st_{c}, 0, 0);" for c in laws.c_names]
    if laws.hierarchical:
        decl.append("        mc_message msg;")
        decl.append(f"        for (int m = 0; m < {n}; ++m) msg.value[m] = data[1 + {3 * n} + m];")
    src = DRIVER.replace("@INCLUDES@", includes).replace("@WIDTH@", str(width)).replace("@N@", str(n))
    src = src.replace("@SETUP@", "\n".join(decl)).replace("@CALL@", "\n".join(calls))
    return src


def inputs(laws, count: int, seed: int = 20261223) -> np.ndarray:
    rng = np.random.default_rng(seed)
    n = laws.n
    k = rng.integers(0, laws.n_samples, count)
    err = rng.uniform(-1, 1, (count, n, 3)) * [0.05, 1.0, 30.0]
    err[: count // 10] *= 1e-4
    err[count // 10: count // 5] *= 1e5
    x = (laws.xd[k].transpose(0, 2, 1) + err).reshape(count, 3 * n)
    msg = rng.uniform(-3.0, 3.0, (count, n))
    return np.ascontiguousarray(np.column_stack([k.astype(float), x, msg]))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--inputs", type=int, default=10_000)
    ap.add_argument("--out", default=str(HERE / "export_results.json"))
    args = ap.parse_args(argv)
    from manipctl.decomposition import decompose, region_from_trajectory
    from manipctl.description import load_robot
    from manipctl.design import design
    from manipctl.dynamics.integrated import build_model
    from manipctl.export import exported_laws, write_export
    from manipctl.export.build import find_compiler
    from manipctl.export.writer import STRICT_FLAGS
    from manipctl.simulation import Scenario
    from manipctl.trajectory import thesis_move

    robot = load_robot("puma3")
    model = build_model(robot)
    traj = thesis_move()
    dec = decompose(model, region_from_trajectory(robot, traj), samples=3000, seed=1, trajectory=traj)
    cc = find_compiler()
    results = {"machine": platform.processor() or platform.machine(), "compiler": " ".join(cc),
               "flags": " ".join(("-O2", *STRICT_FLAGS)), "inputs": args.inputs, "laws": {}}
    with tempfile.TemporaryDirectory() as tmp, warnings.catch_warnings():
        warnings.simplefilter("ignore")
        tmp = Path(tmp)
        for law in LAWS:
            d = design(dec, law, traj, **TUNED)
            laws = exported_laws(model, d, Scenario(payload=2.5, duration=2.0, voltage_limit=40.0), traj)
            folder = write_export(laws, tmp / law, "double")
            (folder / "bench.c").write_text(driver_source(laws))
            srcs = [str(folder / f"joint_{c}.c") for c in laws.c_names]
            exe = tmp / f"{law}.bench"
            subprocess.run([*cc, "-O2", *STRICT_FLAGS, "-I", str(folder), *srcs, "-c"], cwd=folder, check=True)
            objs = [str(folder / f"joint_{c}.o") for c in laws.c_names]
            subprocess.run([*cc, "-O2", "-std=c99", "-I", str(folder), str(folder / "bench.c"), *objs, "-o", str(exe),
                            "-lm"], cwd=folder, check=True)
            data = tmp / f"{law}.bin"
            inputs(laws, args.inputs).tofile(data)
            out = subprocess.run([str(exe), str(data), str(args.inputs)], check=True, capture_output=True, text=True)
            per_joint = json.loads(out.stdout)
            results["laws"][law] = {laws.joint_names[int(j)]: v for j, v in per_joint.items()}
            row = "  ".join(f"{nm} {v['mean_ns']:6.1f} / {v['worst_ns']:6.1f}" for nm, v in results["laws"][law].items())
            print(f"{law:12s} ns per step, mean / worst: {row}", flush=True)
    local_mean = max(v["mean_ns"] for v in results["laws"]["local"].values())
    results["verdict"] = (f"local law step {local_mean:.1f} ns (slowest joint, mean) against the 200 ns target: "
                          + ("met" if local_mean < TARGET_LOCAL_NS else "NOT met"))
    print(results["verdict"])
    Path(args.out).write_text(json.dumps(results, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
