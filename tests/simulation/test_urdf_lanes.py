"""A URDF arm (ur5, joint placements) runs its batches in lane blocks on its generated kernels, and the lanes
equal single runs to round-off (the per-scenario batch bit for bit), as for the D-H arms.

Before the generated placement kernels, URDF arms had only the recursive kernels, which have no lane kernel,
so their batches ran one scenario per thread."""

from __future__ import annotations

import numpy as np
from simulation_support import assert_batches_match_single_runs, linear_design_for

from manipctl.description import load_robot
from manipctl.trajectory import robot_default_trajectory
from manipctl.dynamics import codegen
from manipctl.dynamics.integrated import build_model
from manipctl.dynamics.params import rigid_body_params
from manipctl.simulation import Scenario


def test_ur5_batches_run_in_lanes_on_generated_kernels_and_equal_single_runs():
    robot = load_robot("ur5")
    kern = codegen.dynamics_kernels(rigid_body_params(robot, 0.0))
    assert kern.method == "unrolled" and kern.accel_lanes is not None
    model = build_model(robot)
    traj = robot_default_trajectory(robot)
    design = linear_design_for(model, traj, payload_range=(0.0, 5.0), n_points=200)
    scs = [Scenario(payload=m, duration=0.3, step=5e-4, control_period=1e-3, voltage_limit=48.0)
           for m in (0.0, 1.0, 2.5, 4.0, 5.0)]
    per = assert_batches_match_single_runs(model, design, scs, traj)
    errs = np.array([np.max(np.abs(np.asarray(r["max_e_q"], float))) for r in per])
    assert np.all(np.isfinite(errs)) and np.ptp(errs) > 0  # the payload reaches the runs
