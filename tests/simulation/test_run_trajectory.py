"""A run without a trajectory follows the move its design was made for, else the robot's default move
(manipctl.trajectory.run_trajectory); before, every such run took the thesis move, which exists for three
joints only (and ignored a design's own move)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pytest
from simulation_support import LinearDesign

from manipctl.description import load_robot
from manipctl.errors import ConfigError
from manipctl.simulation import Scenario, simulate, simulate_batch
from manipctl.trajectory import Trajectory, cycloidal, robot_default_trajectory, run_trajectory, thesis_move

SC = Scenario(duration=0.05, payload=1.0)
OWN = cycloidal([0.1, -0.2, 0.3], [0.3, 0.2, -0.1], 0.04)  # not the thesis move


@dataclass(frozen=True)
class MovingDesign(LinearDesign):
    """A design that carries the move it was made for (as ControllerDesign does)."""

    trajectory: Trajectory | None = None


def _q(result) -> bytes:
    return np.asarray(result.dataset["q"].values).tobytes()


def test_the_rule():
    panda = load_robot("panda")
    d = MovingDesign(K_blocks=np.zeros((3, 3)), trajectory=OWN)
    assert run_trajectory(panda, d, OWN) is OWN  # given: used
    assert run_trajectory(panda, d) is OWN  # the design's own move
    no_move = LinearDesign(K_blocks=np.zeros((7, 3)))
    # the arm's default move
    assert run_trajectory(panda, no_move).content_hash() == robot_default_trajectory(panda).content_hash()
    assert run_trajectory(panda, None).n == 7
    assert run_trajectory(load_robot("puma3"), no_move) is thesis_move(3)


def test_a_run_without_trajectory_follows_the_design_s_move(puma3, puma_design):
    d = MovingDesign(K_blocks=puma_design.K_blocks, trajectory=OWN)
    a = simulate(puma3, d, SC)
    assert a.status == "ok"
    assert _q(a) == _q(simulate(puma3, d, SC, OWN))
    assert _q(a) != _q(simulate(puma3, d, SC, thesis_move(3)))
    np.testing.assert_array_equal(a.dataset["q"].values[0], OWN.q_start)  # the plant starts on the move
    # a design without a move runs the robot's default (the thesis move on puma3)
    assert _q(simulate(puma3, puma_design, SC)) == _q(simulate(puma3, puma_design, SC, thesis_move(3)))


def test_a_batch_without_trajectory_follows_the_design_s_move(puma3, puma_design):
    d = MovingDesign(K_blocks=puma_design.K_blocks, trajectory=OWN)
    scs = [SC.with_(payload=p, seed=j) for j, p in enumerate((0.0, 2.0, 5.0))]
    rows = simulate_batch(puma3, d, scs)
    assert rows == simulate_batch(puma3, d, scs, trajectory=OWN)
    assert rows != simulate_batch(puma3, d, scs, trajectory=thesis_move(3))


def test_a_design_s_move_for_other_joints_is_refused(puma3, puma_design):
    d = MovingDesign(K_blocks=puma_design.K_blocks, trajectory=cycloidal([0.0, 0.0], [0.1, 0.1], 0.04))
    with pytest.raises(ConfigError, match="trajectory has 2 joints"):
        simulate(puma3, d, SC)
