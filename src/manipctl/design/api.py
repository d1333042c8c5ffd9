"""One entry point for every design: ``design(decomposition, options, trajectory)``.

``design_for_robot`` runs the whole front of the pipeline (robot -> model -> region -> decomposition ->
design) for callers that start from a robot.
"""

from __future__ import annotations

from dataclasses import dataclass

from manipctl.decomposition import decompose, region_from_limits, region_from_trajectory
from manipctl.decomposition.bounds import Decomposition
from manipctl.description import load_robot
from manipctl.design.baselines import check_model_baseline, design_computed_torque, design_pd_gravity
from manipctl.design.centralized import design_centralized
from manipctl.design.decentralized import design_global, design_linear, design_local, design_matched_linear
from manipctl.design.hierarchical import design_hier1, design_hier2
from manipctl.design.options import DesignOptions
from manipctl.design.types import ControllerDesign
from manipctl.dynamics.integrated import IntegratedModel, build_model
from manipctl.errors import ConfigError
from manipctl.trajectory import default_trajectory, robot_default_trajectory

__all__ = ["design", "design_for_robot", "DesignBundle"]


_BUILDERS = {
    "linear": design_linear, "pd": design_linear, "local": design_local, "global": design_global,
    "centralized": design_centralized, "hier1": design_hier1, "hier2": design_hier2,
    "matched-linear": design_matched_linear,
}
#: The model-based baselines (manipctl.design.baselines): their builders take the robot's model.
_MODEL_BUILDERS = {"pd-gravity": design_pd_gravity, "computed-torque": design_computed_torque}


def design(decomposition: Decomposition, options: DesignOptions | str, trajectory=None, *, model=None,
           **option_changes) -> ControllerDesign:
    """Design the controller named by ``options`` on ``decomposition`` for ``trajectory``.

    Parameters
    ----------
    decomposition : Decomposition
    options : DesignOptions or str
        A controller name is shorthand for ``DesignOptions(controller=name, **option_changes)``.
    trajectory : Trajectory, optional
        The desired motion the time-varying bound terms follow (default: the thesis move).
    model : IntegratedModel, optional
        The robot's model: needed by ``feedforward_model='inverse-dynamics'`` and the model-based baselines
        ``pd-gravity`` and ``computed-torque``.

    Returns
    -------
    ControllerDesign
        Frozen, with its :class:`~manipctl.design.types.Certificate` (an answer: it may not hold).

    Raises
    ------
    DesignError
        If the design cannot be built (b_min <= 0, delta_bar >= 1, a non-Hurwitz nominal loop).
    ConfigError
        For invalid options.
    """
    if isinstance(options, str):
        options = DesignOptions(controller=options, **option_changes)
    elif option_changes:
        options = options.with_changes(**option_changes)
    if trajectory is None:
        trajectory = (robot_default_trajectory(model.robot) if model is not None and model.n == decomposition.n
                      else default_trajectory(decomposition.n))
    if trajectory.n != decomposition.n:
        raise ConfigError(f"trajectory has {trajectory.n} joints, the decomposition {decomposition.n}")
    from manipctl.trajectory import check_jerk

    if options.controller in _MODEL_BUILDERS:  # bad options before any warning about the trajectory
        check_model_baseline(decomposition, options, model)
    # the robust laws read the desired jerk (trajectory term of rho, centralized n(t)); so does the feed-forward
    needs_jerk = options.controller not in ("linear", "pd", "matched-linear", "pd-gravity") or options.feedforward
    check_jerk(trajectory, needs_jerk, stacklevel=3)
    if options.controller in _MODEL_BUILDERS:  # evaluate the nominal model at the measured state (methods §9.3)
        return _MODEL_BUILDERS[options.controller](decomposition, options, trajectory, model=model)
    if options.feedforward and options.feedforward_model == "inverse-dynamics":
        if options.controller == "centralized":
            raise ConfigError("feedforward_model: 'inverse-dynamics' is built for the decentralized and "
                              "hierarchical laws (the centralized law has its own nominal feed-forward)")
        if model is None:
            raise ConfigError("feedforward_model: 'inverse-dynamics' needs the robot's model "
                              "(design(..., model=...))")
        from manipctl.design.feedforward import InverseDynamicsFeedforward

        pr = decomposition.region.payload
        iff = InverseDynamicsFeedforward.for_model(model, 0.5 * (float(pr[0]) + float(pr[1])))
        return _BUILDERS[options.controller](decomposition, options, trajectory, inverse_ff=iff)
    return _BUILDERS[options.controller](decomposition, options, trajectory)


@dataclass(frozen=True)
class DesignBundle:
    """The pipeline front for one robot: model, decomposition and the design."""

    model: IntegratedModel
    decomposition: Decomposition
    design: ControllerDesign


def design_for_robot(robot, options: DesignOptions | str, trajectory=None, *, payload_range=None,
                     samples: int = 20000, seed: int = 0, polish: bool = True, decomposition: Decomposition | None = None,
                     region: str = "trajectory", **option_changes) -> DesignBundle:
    """Robot (catalog name, path or Robot) -> model -> region -> decomposition -> design.

    ``region`` is 'trajectory' (the desired trajectory's envelope + margin, methods §3.2, default) or 'limits'
    (the whole joint-limit box and velocity limits: bounds over the workspace).
    """
    robot = load_robot(robot)
    model = build_model(robot)
    traj = robot_default_trajectory(robot) if trajectory is None else trajectory
    if decomposition is None:
        if region == "trajectory":
            reg = region_from_trajectory(robot, traj, payload_range=payload_range)
        elif region == "limits":
            reg = region_from_limits(robot, payload_range=payload_range)
        else:
            raise ConfigError(f"region: must be 'trajectory' or 'limits' (got {region!r})")
        decomposition = decompose(model, reg, samples=samples, seed=seed, polish=polish, trajectory=traj)
    d = design(decomposition, options, traj, model=model, **option_changes)
    return DesignBundle(model=model, decomposition=decomposition, design=d)
