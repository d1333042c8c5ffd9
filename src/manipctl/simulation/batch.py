"""Batches of scenarios on threads over the single run's compiled kernels, metrics on the fly.

Batches on model-A plants with generated dynamics run in lane blocks, whatever the law (linear, pd,
local, global, centralized, hier1, hier2: :mod:`manipctl.simulation.lanes`, plant and sample phase
vectorised across :data:`~manipctl.simulation.lanes.LANES` scenarios); the others (structural
perturbation: model B, recursive kernels) run one scenario per thread through the single run's
:func:`~manipctl.simulation.engine.closed_loop`.

No time series are kept: only each scenario's metric accumulator (:mod:`manipctl.simulation.metrics`),
status and divergence data are stored, so memory is O(n_scenarios) beyond the inputs shared by all
scenarios (the desired trajectory and the design's schedules on the common sample grid).

Bits: on the one-scenario-per-thread path every scenario's computation is exactly the single run's
(same kernel, same inputs, noise keyed by seed and sample), so its metrics equal the single runs' bit
for bit. The lane path runs the same closed loop with a vectorised sine and vector FMAs: equal to the
single runs to round-off (tests/simulation/test_lanes.py), and a scenario's lane result does not depend
on its lane, block, batch or thread count. Either way serial and parallel give the same bits.

All scenarios of a batch share the design and the time grid: the same step, control period,
coordinator period and duration (a ConfigError says which field differs). Their kernel inputs are built
in array form by :mod:`manipctl.simulation.batchprep` (equal, bit for bit, to the single runs').
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import replace

import numpy as np

from manipctl.description.robot import Robot
from manipctl.dynamics.integrated import IntegratedModel
from manipctl.errors import ConfigError
from manipctl.simulation.batchprep import batch_rows, prepare_batch
from manipctl.simulation.engine import LOG_VARS, DesignLike, as_model, closed_loop
from manipctl.simulation.lanes import LANE_KINDS, run_blocks
from manipctl.simulation.metrics import N_ACC
from manipctl.simulation.plant import PLANT_A
from manipctl.simulation.records import OutputRecord
from manipctl.simulation.scenario import ParameterScale, Scenario
from manipctl._jit.threads import for_each
from manipctl.trajectory import Trajectory, run_trajectory

__all__ = ["simulate_batch"]

_NV = len(LOG_VARS)


def _as_scenarios(scenarios, base_scenario: Scenario | None, parameter_scales) -> list[Scenario]:
    if isinstance(scenarios, np.ndarray) or (isinstance(scenarios, Sequence) and len(scenarios) > 0
                                             and not isinstance(scenarios[0], Scenario)):
        payloads = np.asarray(scenarios, dtype=float).ravel()
        base = Scenario() if base_scenario is None else base_scenario
        out = [replace(base, payload=float(p)) for p in payloads]
    else:
        out = list(scenarios)
        for j, sc in enumerate(out):
            if not isinstance(sc, Scenario):
                raise ConfigError(f"scenarios[{j}]: must be a Scenario, got {type(sc).__name__}")
    if len(out) == 0:
        raise ConfigError("scenarios: the batch is empty")
    if parameter_scales is not None:
        ps = list(parameter_scales)
        if len(ps) != len(out):
            raise ConfigError(f"parameter_scales: {len(ps)} entries for {len(out)} scenarios")
        for j, p in enumerate(ps):
            if p is not None and not isinstance(p, (ParameterScale, dict)):
                raise ConfigError(f"parameter_scales[{j}]: must be a ParameterScale, a mapping or None")
        out = [replace(sc, parameter_scale=p) for sc, p in zip(out, ps)]
    return out


def simulate_batch(model_or_robot: IntegratedModel | Robot | str, design: DesignLike,
                   scenarios: Sequence[Scenario] | np.ndarray, trajectory: Trajectory | None = None,
                   parameter_scales: Sequence[ParameterScale | None] | None = None, *,
                   base_scenario: Scenario | None = None, parallel: bool = True,
                   dynamics: str = "auto", lanes: bool | None = None) -> list[dict]:
    """Run many scenarios of one design in one compiled call and return their metrics.

    Parameters
    ----------
    model_or_robot : IntegratedModel, Robot or str
    design : DesignLike
    scenarios : list of Scenario, or array of payloads (kg)
        With payloads, each scenario is ``base_scenario`` (default ``Scenario()``) with that payload.
    trajectory : Trajectory, optional
        Desired motion; default: the one the design was made for (its ``trajectory``), else the robot's
        default move (:func:`manipctl.trajectory.run_trajectory`; the thesis move on three joints).
    parameter_scales : list of ParameterScale or None, optional
        Per-scenario plant scalings (replace the scenarios' own ``parameter_scale``).
    parallel : bool
        Run the scenarios (or lane blocks) on numba's thread count of Python threads
        (:func:`manipctl._jit.threads.for_each`; the kernels run without the GIL), or one after the other.
        Both call the same compiled kernel: the results are identical.
    dynamics : {'auto', 'expanded', 'unrolled', 'recursive'}
        Compiled plant dynamics (as :func:`manipctl.simulation.engine.simulate`).
    lanes : bool, optional
        Run blocks of :data:`manipctl.simulation.lanes.LANES` scenarios with the plant vectorised across
        them (:mod:`manipctl.simulation.lanes`), or one scenario per thread (False). Default: lanes
        whenever possible (any law on model-A plants, i.e. no structural perturbation, with generated
        dynamics kernels). Lane metrics equal the single runs' to round-off, the
        per-scenario path's bit for bit.

    Returns
    -------
    list of dict
        One per scenario, in order: ``index``, ``name``, ``payload``, ``status``, ``message``,
        ``diverged_at``, ``seed`` and the per-joint metrics of
        :func:`manipctl.results.metrics.compute_metrics` (``metrics_table`` turns it into a table).

    Raises
    ------
    ConfigError
        If the scenarios do not share step, control period, coordinator period and duration, a
        scenario does not fit the robot or design, or ``lanes=True`` is asked of a batch that cannot
        run in lanes.
    """
    model = as_model(model_or_robot)
    scs = _as_scenarios(scenarios, base_scenario, parameter_scales)
    traj = run_trajectory(model.robot, design, trajectory)
    b = prepare_batch(model, design, scs, traj, dynamics)
    ca = b.ca
    lane_ok = (b.kernels is not None and b.kernels.accel_lanes is not None and bool(np.all(b.plant.model == PLANT_A))
               and int(ca.kind) in LANE_KINDS)
    if lanes and not lane_ok:
        if int(ca.kind) not in LANE_KINDS:
            raise ConfigError(f"lanes: the {design.controller} law has no lane form (it evaluates the nominal arm "
                              "model at the measured state every sample); its batches run one scenario per thread")
        raise ConfigError("lanes: this batch cannot run in lanes (it needs model-A plants -- no structural "
                          "perturbation -- and generated dynamics kernels; dynamics='recursive' has none)")
    use_lanes = lane_ok if lanes is None else bool(lanes)
    S = len(scs)
    n = model.n
    accS = np.zeros((S, N_ACC, n))
    statusS = np.zeros((S, 4), dtype=np.int64)
    valueS = np.zeros((S, 1))
    if use_lanes:
        run_blocks(b.kernels.accel_lanes, b.plant, b.sensors, b.limits, b.schedule, b.control, accS, statusS, valueS,
                   parallel=parallel)
    else:
        def one(s: int) -> None:
            # the single run's compiled closed_loop on scenario s's single-run records (the same argument
            # types: no second specialisation), metrics into row s
            out = OutputRecord(False, np.zeros((1, _NV, n)), np.zeros((1, n)), accS[s], statusS[s], valueS[s])
            closed_loop(b.dyn_accel, *b.row(s), out)

        for_each(one, S, parallel=parallel)
    return batch_rows(b, model.robot.joint_names, accS, statusS, valueS)
