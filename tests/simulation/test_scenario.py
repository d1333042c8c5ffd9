"""Scenario validation: every invalid field class raises ConfigError naming the field."""

from __future__ import annotations

import dataclasses
import re

import numpy as np
import pytest

from manipctl.errors import ConfigError
from manipctl.simulation.scenario import (
    CURRENT_SANITY_FACTOR,
    VELOCITY_SANITY_FACTOR,
    ParameterScale,
    Scenario,
)


@pytest.mark.parametrize("kwargs, message", [
    ({"payload": -1.0}, "scenario: payload: must be >= 0"),
    ({"payload": float("nan")}, "scenario: payload: must be a finite number"),
    ({"payload": "heavy"}, "scenario: payload: must be a finite number"),
    ({"duration": 0.0}, "scenario: duration: must be > 0"),
    ({"step": -1e-4}, "scenario: step: must be > 0"),
    ({"step": 5.0, "duration": 3.0}, "scenario: step: must not exceed the duration"),
    ({"control_period": 1.5e-4}, "scenario: control_period: must be an integer multiple of step"),
    ({"control_period": 1e-3, "duration": 3.0005}, "scenario: duration: must be an integer multiple of control_period"),
    ({"control_period": 1e-3, "coordinator_period": 2.5e-3},
     "scenario: coordinator_period: must be an integer multiple of control_period"),
    ({"voltage_limit": 0.0}, "scenario: voltage_limit: must be > 0"),
    ({"voltage_limit": [40.0, -1.0, 40.0]}, "scenario: voltage_limit[1]: must be > 0"),
    ({"noise_q": -1e-3}, "scenario: noise_q: must be >= 0"),
    ({"noise_qdd": [0.0, float("inf")]}, "scenario: noise_qdd[1]: must be a finite number"),
    ({"quantization": 0.0}, "scenario: quantization: must be > 0"),
    ({"delay": 1}, "scenario: delay: must be true or false"),
    ({"perturbation": [[1.0, 0.5]]}, "scenario: perturbation: must be a scalar or a square"),
    ({"perturbation": [[1.0, "x"], [0.0, 1.0]]}, "scenario: perturbation[0][1]: must be a finite number"),
    ({"payload_change": (1.0,)}, "scenario: payload_change: must be (time, new_mass)"),
    ({"payload_change": (5.0, 1.0)}, "scenario: payload_change.time: must lie within the run"),
    ({"payload_change": (1.0, -2.0)}, "scenario: payload_change.new_mass: must be >= 0"),
    ({"seed": -1}, "scenario: seed: must be an integer"),
    ({"seed": 1.5}, "scenario: seed: must be an integer"),
    ({"initial_state": [0.0, 0.0]}, "scenario: initial_state: must be a model-A state"),
    ({"divergence_error": 0.0}, "scenario: divergence_error: must be > 0"),
    ({"divergence_velocity": -3.0}, "scenario: divergence_velocity: must be > 0"),
    ({"divergence_current": float("nan")}, "scenario: divergence_current: must be a finite number"),
    ({"parameter_scale": 3.0}, "scenario: parameter_scale: must be a ParameterScale"),
    ({"name": 3}, "scenario: name: must be a string"),
])
def test_invalid_fields_raise_config_error_naming_the_field(kwargs, message):
    with pytest.raises(ConfigError, match=re.escape(message)):
        Scenario(**kwargs)


def _fields(sc):
    return {f.name: getattr(sc, f.name) for f in dataclasses.fields(sc)}


@pytest.mark.parametrize("changes", [
    {},
    {"payload": 3, "seed": 7, "name": "s-7"},
    {"parameter_scale": ParameterScale(link_mass=(1.05, 0.95, 1.0), resistance=np.float64(1.1))},
    {"parameter_scale": ParameterScale()},
    {"noise_q": np.array([1e-4, 0.0, 2e-4]), "control_period": 2e-3},
    {"perturbation": 0.5},
])
def test_with_equals_dataclasses_replace(changes):
    """Scenario.with_ copies the fields itself (no dataclasses.replace): the same normalised fields, the same
    types, and the same errors."""
    base = Scenario(payload=2.0, voltage_limit=[30.0, 40.0, 20.0], noise_q=1e-4, control_period=1e-3, seed=3,
                    parameter_scale=ParameterScale(inductance=0.9))
    fast, ref = base.with_(**changes), dataclasses.replace(base, **changes)
    assert type(fast) is Scenario and fast == ref
    assert {k: (type(v), v) for k, v in _fields(fast).items()} == {k: (type(v), v) for k, v in _fields(ref).items()}


def test_with_rejects_what_replace_rejects():
    base = Scenario()
    with pytest.raises(ConfigError, match=re.escape("scenario: payload: must be >= 0")):
        base.with_(payload=-1.0)
    with pytest.raises(ConfigError, match=re.escape("scenario: parameter_scale: must be a ParameterScale")):
        base.with_(parameter_scale=3.0)
    with pytest.raises(TypeError, match="paylod"):
        base.with_(paylod=1.0)
    assert base == Scenario()  # the original is untouched


def test_parameter_scale_rejects_non_positive():
    with pytest.raises(ConfigError, match=r"scenario: parameter_scale.link_mass: must be > 0"):
        ParameterScale(link_mass=0.0)
    with pytest.raises(ConfigError, match=r"scenario: parameter_scale.resistance\[2\]: must be > 0"):
        ParameterScale(resistance=(1.0, 1.0, -1.0))


def test_robot_dependent_sizes_are_checked_at_resolve(puma3):
    robot = puma3.robot
    with pytest.raises(ConfigError, match="scenario: voltage_limit: must have 3 entries"):
        Scenario(voltage_limit=[40.0, 40.0]).resolve(robot, 1e-3, None)
    with pytest.raises(ConfigError, match="scenario: perturbation: must be 3 x 3"):
        Scenario(perturbation=np.ones((2, 2))).resolve(robot, 1e-3, None)
    with pytest.raises(ConfigError, match="scenario: initial_state: must have 3N = 9 entries"):
        Scenario(initial_state=[0.0] * 6).resolve(robot, 1e-3, None)
    with pytest.raises(ConfigError, match="scenario: parameter_scale.link_mass: must have 3 entries"):
        Scenario(parameter_scale=ParameterScale(link_mass=(1.0, 2.0))).resolve(robot, 1e-3, None)
    with pytest.raises(ConfigError, match="scenario: control_period: not given"):
        Scenario().resolve(robot, None, None)
    with pytest.raises(ConfigError, match="scenario: control_period: must be an integer multiple of step"):
        Scenario().resolve(robot, 1.25e-4, None)
    with pytest.raises(ConfigError, match="scenario: coordinator_period: must be an integer multiple of control_period"):
        Scenario().resolve(robot, 1e-3, 0.0105)


def test_resolve_fixes_ticks_periods_and_limits(puma3):
    robot = puma3.robot
    rs = Scenario(duration=3.0, step=1e-4, perturbation=0.5, payload_change=(1.23456, 5.0)).resolve(robot, 1e-3, 0.05)
    assert rs.ratio == 10 and rs.n_samples == 3001 and rs.n_ticks == 30000
    assert rs.cratio == 50 and rs.n_coord == 61
    np.testing.assert_array_equal(rs.sample_times[:3], [0.0, 1e-3, 2e-3])
    np.testing.assert_allclose(rs.coordinator_times[1], 0.05, rtol=1e-15)
    # scalar E: off-diagonal 0.5, diagonal forced to 1 (E_ii is ignored, methods §7.4)
    np.testing.assert_array_equal(rs.perturbation, [[1, .5, .5], [.5, 1, .5], [.5, .5, 1]])
    assert rs.change_tick == 12346 and rs.new_mass == 5.0
    # default sanity limits: 10 x the 3 rad/s joint-speed limit; 20 x the 25 A stall current at 40 V
    assert rs.divergence_velocity == VELOCITY_SANITY_FACTOR * 3.0
    assert rs.divergence_current == pytest.approx(CURRENT_SANITY_FACTOR * 40.0 / 1.6)
    # a scenario's own control period wins over the design's
    assert Scenario(control_period=2e-3).resolve(robot, 1e-3, None).ratio == 20


def test_dict_round_trip_and_identity_scale():
    sc = Scenario(payload=12.5, voltage_limit=[30.0, 40.0, 20.0], noise_q=1e-4, quantization=1e-5, delay=True,
                  perturbation=[[1.0, 0.2, 0.0], [0.2, 1.0, 0.3], [0.0, 0.3, 1.0]], payload_change=(1.0, 0.0),
                  seed=42, parameter_scale=ParameterScale(link_mass=1.1, resistance=(1.0, 1.2, 0.9)), name="x")
    back = Scenario.from_dict(sc.to_dict())
    assert back == sc
    assert Scenario(parameter_scale=ParameterScale()).parameter_scale is None
    with pytest.raises(ConfigError, match="unknown field"):
        Scenario.from_dict({"payload": 1.0, "paylod": 2.0})


def test_parameter_scale_changes_only_the_named_parameters(puma3):
    robot = puma3.robot
    ps = ParameterScale(link_mass=(1.0, 2.0, 1.0), motor_constant=0.9, inductance=1.5)
    r2 = ps.apply(robot)
    assert r2.joints[1].link.mass == 2.0 * robot.joints[1].link.mass
    assert r2.joints[2].link.mass == robot.joints[2].link.mass
    np.testing.assert_array_equal(r2.joints[1].link.inertia, robot.joints[1].link.inertia)
    for j0, j1 in zip(robot.joints, r2.joints):
        assert j1.motor.torque_constant == 0.9 * j0.motor.torque_constant
        assert j1.motor.back_emf_constant == 0.9 * j0.motor.back_emf_constant
        assert j1.motor.inductance == 1.5 * j0.motor.inductance
        assert j1.motor.resistance == j0.motor.resistance
        assert j1.motor.gear_ratio == j0.motor.gear_ratio
