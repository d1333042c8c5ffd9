"""Simulation scenarios: everything about one closed-loop run that is *not* the design.

A :class:`Scenario` is frozen and validated on construction; every invalid field raises
:class:`~manipctl.errors.ConfigError` with a one-line message naming the field. Fields whose size
depends on the robot (per-joint vectors, the N x N perturbation matrix, the initial state) are
checked against N when the scenario meets a model (:meth:`Scenario.resolve`).

The plant a scenario describes is the *truth*: the robot file's model with the true payload,
optionally a multiplicative :class:`ParameterScale` (link masses / inertias / motor constants),
a structural perturbation E of the interconnections (spec §7.4), and a payload change at a given
time. The controller never sees any of it; it sees only the measured joint states (with the
scenario's noise, quantisation and delay), the desired trajectory and its own arrays.
"""

from __future__ import annotations

import math
import numbers
from dataclasses import asdict, dataclass, field, fields, replace
from typing import Any

import numpy as np

from manipctl.description.robot import Link, Motor, Robot
from manipctl.errors import ConfigError

__all__ = [
    "CURRENT_SANITY_FACTOR",
    "DEFAULT_DIVERGENCE_ERROR",
    "VELOCITY_SANITY_FACTOR",
    "ParameterScale",
    "ResolvedScenario",
    "Scenario",
]

#: Default tracking-error divergence limit, rad. The spec's moves span at most 1 rad per joint
#: (§8: delta = 1.0 / 0.8 / -0.8 rad) and the worst controller of the spec (the linear baseline at
#: 20 kg) tracks within 0.04 rad; an error of 1 rad (57 deg) is a full move's worth: tracking is
#: lost and the arm is heading for its joint limits. Any run that reaches it has failed.
DEFAULT_DIVERGENCE_ERROR = 1.0
#: |qd| above this multiple of the robot's joint-speed limit is physically impossible for the drive
#: (for puma3: 30 rad/s at the joint is ~3200 rad/s at motor 2, whose back-emf would be ~740 V).
VELOCITY_SANITY_FACTOR = 10.0
#: |i_a| above this multiple of the stall current at the supply limit (u_lim / R_a; 100 V when the
#: robot gives no limit) is beyond any sane drive (for puma3: 20 x 40 V / 1.6 ohm = 500 A).
CURRENT_SANITY_FACTOR = 20.0
_DEFAULT_SUPPLY_V = 100.0

# relative tolerance for "integer multiple" checks of periods
_MULTIPLE_RTOL = 1e-9


def _fail(name: str, problem: str, value: Any = None, show: bool = True) -> ConfigError:
    text = repr(value).replace("\n", " ")
    if len(text) > 60:
        text = text[:57] + "..."
    return ConfigError(f"scenario field '{name}': {problem}" + (f", got {text}" if show else ""))


def _is_real(x: Any) -> bool:
    return isinstance(x, numbers.Real) and not isinstance(x, (bool, np.bool_))


def _real(value: Any, name: str, *, positive: bool = False, nonneg: bool = False) -> float:
    if isinstance(value, np.ndarray) and value.ndim == 0:
        value = value.item()
    if not _is_real(value):
        raise _fail(name, "must be a real number", value)
    x = float(value)
    if not math.isfinite(x):
        raise _fail(name, "must be finite", value)
    if positive and not x > 0.0:
        raise _fail(name, "must be > 0", value)
    if nonneg and not x >= 0.0:
        raise _fail(name, "must be >= 0", value)
    return x


def _scalar_or_vector(value: Any, name: str, *, positive: bool = False, nonneg: bool = False):
    """A float, or a tuple of floats (one per joint; length checked later against N)."""
    if isinstance(value, np.ndarray) and value.ndim == 0:
        value = value.item()
    if _is_real(value):
        return _real(value, name, positive=positive, nonneg=nonneg)
    if isinstance(value, (list, tuple, np.ndarray)):
        arr = list(np.asarray(value, dtype=object).ravel()) if isinstance(value, np.ndarray) else list(value)
        if isinstance(value, np.ndarray) and value.ndim != 1:
            raise _fail(name, f"must be a scalar or a 1-D per-joint vector, got shape {value.shape}", show=False)
        if len(arr) == 0:
            raise _fail(name, "must not be empty", value)
        return tuple(_real(v, f"{name}[{j}]", positive=positive, nonneg=nonneg) for j, v in enumerate(arr))
    raise _fail(name, "must be a number or a list of per-joint numbers", value)


def _per_joint(value, n: int, name: str) -> np.ndarray:
    if isinstance(value, tuple):
        if len(value) != n:
            raise _fail(name, f"must have {n} entries (one per joint), has {len(value)}", value)
        return np.array(value, dtype=float)
    return np.full(n, float(value))


# ------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class ParameterScale:
    """Multiplicative scalings of the *plant's* parameters (the design keeps the robot file's).

    Every field is a positive scalar (all joints) or a per-joint tuple; 1 leaves the value as is.

    Attributes
    ----------
    link_mass
        Link masses m_i (COM position and the inertia about the COM unchanged).
    link_inertia
        Inertia tensors about the COM.
    rotor_inertia
        Motor-side rotor + gear inertia J_m.
    viscous_friction
        Motor-side viscous friction B_m.
    motor_constant
        Torque and back-emf constants K_a and K_b together (equal in SI for a PM motor).
    resistance, inductance
        Armature R_a and L_a.
    """

    link_mass: float | tuple[float, ...] = 1.0
    link_inertia: float | tuple[float, ...] = 1.0
    rotor_inertia: float | tuple[float, ...] = 1.0
    viscous_friction: float | tuple[float, ...] = 1.0
    motor_constant: float | tuple[float, ...] = 1.0
    resistance: float | tuple[float, ...] = 1.0
    inductance: float | tuple[float, ...] = 1.0

    def __post_init__(self):
        for f in fields(self):
            object.__setattr__(self, f.name,
                               _scalar_or_vector(getattr(self, f.name), f"parameter_scale.{f.name}",
                                                 positive=True))

    @property
    def is_identity(self) -> bool:
        return all(np.all(np.asarray(getattr(self, f.name)) == 1.0) for f in fields(self))

    def apply(self, robot: Robot) -> Robot:
        """The robot with its parameters scaled (a new frozen :class:`Robot`).

        Raises
        ------
        ConfigError
            If a per-joint tuple does not have N entries.
        """
        n = robot.n
        s = {f.name: _per_joint(getattr(self, f.name), n, f"parameter_scale.{f.name}") for f in fields(self)}
        out = robot
        for i, jt in enumerate(robot.joints):
            lk, mo = jt.link, jt.motor
            link = Link(mass=lk.mass * s["link_mass"][i], com=lk.com, inertia=lk.inertia * s["link_inertia"][i])
            motor = Motor(rotor_inertia=mo.rotor_inertia * s["rotor_inertia"][i],
                          viscous_friction=mo.viscous_friction * s["viscous_friction"][i],
                          torque_constant=mo.torque_constant * s["motor_constant"][i],
                          back_emf_constant=mo.back_emf_constant * s["motor_constant"][i],
                          resistance=mo.resistance * s["resistance"][i],
                          inductance=mo.inductance * s["inductance"][i],
                          gear_ratio=mo.gear_ratio, voltage_limit=mo.voltage_limit)
            out = out.with_joint_changes(i, link=link, motor=motor)
        return out

    def to_dict(self) -> dict:
        return {k: (list(v) if isinstance(v, tuple) else v) for k, v in asdict(self).items()}

    @classmethod
    def from_dict(cls, data: dict) -> ParameterScale:
        unknown = set(data) - {f.name for f in fields(cls)}
        if unknown:
            raise _fail("parameter_scale", f"unknown keys {sorted(unknown)}", show=False)
        return cls(**{k: (tuple(v) if isinstance(v, list) else v) for k, v in data.items()})


# ------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Scenario:
    """One closed-loop run's plant, sensors, actuator limits and numerics (frozen, validated).

    Attributes
    ----------
    payload : float
        True payload mass, kg (>= 0; may lie outside the design range).
    duration : float
        Simulated time, s (> 0); an integer multiple of the control period.
    step : float
        Base RK4 step h, s (default 1e-4 = 0.1 ms, spec §11). Time is counted in integer ticks of it.
    control_period : float or None
        Control sampling period, s, an integer multiple of ``step``; None: the design's.
    coordinator_period : float or None
        Coordinator period, s, an integer multiple of the control period; None: the design's.
    voltage_limit : None, float or tuple (N,)
        Supply limit |u_i| <= limit, V (saturation of the applied voltage). None: no saturation (the
        thesis reports none, spec §10.2). Use ``model.motors.voltage_limit`` for the robot file's.
    noise_q, noise_qd, noise_qdd : float or tuple (N,)
        Standard deviations of additive Gaussian measurement noise on q (rad), qd (rad/s) and the
        acceleration-sensor reading qdd (rad/s^2); 0 = none. Drawn from a counter-based generator
        keyed by (``seed``, sample, channel), so a run is reproducible bit for bit, in any thread.
    quantization : None, float or tuple (N,)
        Encoder resolution, rad: the controller sees ``res * round(q_noisy / res)``.
    delay : bool
        One-sample computation delay: the output computed at t_k is applied on [t_{k+1}, t_{k+2});
        on [t_0, t_1) the static holding voltage ``R_a i_a(0) + K_b n qd(0)`` is applied.
    perturbation : None, float or N x N nested tuple
        Structural perturbation E (spec §7.4): the plant's interconnections A_ij, B_ij (i != j) are
        scaled by E_ij (the diagonal is ignored, E_ii = 1). A scalar means E_ij = value for all
        i != j. When set, the plant is model B in factorised form; None: model A (the default).
    payload_change : None or (time, new_mass)
        At ``time`` (s, rounded to the nearest tick) the payload becomes ``new_mass`` kg (picked up or
        dropped; q, qd and i_a are continuous through the change).
    seed : int
        Seed of the measurement noise (>= 0).
    initial_state : None or tuple (3N,)
        Model-A state (q, qd, i_a per joint, subsystem-major). None: spec §11, q(0) = q_d(0),
        qd(0) = 0, i_a(0) = K_r^{-1} G(q(0)) of the TRUE plant (static equilibrium).
    divergence_error : float
        Stop as diverged when some |q_i - q_di| exceeds this, rad (default 1.0, see
        :data:`DEFAULT_DIVERGENCE_ERROR`).
    divergence_velocity : float or None
        Stop when some |qd_i| exceeds this, rad/s. None: ``VELOCITY_SANITY_FACTOR`` x the robot's
        largest joint-speed limit.
    divergence_current : float or None
        Stop when some |i_a| exceeds this, A. None: ``CURRENT_SANITY_FACTOR`` x the largest stall
        current at the supply limit.
    parameter_scale : ParameterScale or None
        Scalings of the plant's parameters (the design does not see them).
    name : str
        Free label for reports.
    """

    payload: float = 0.0
    duration: float = 3.0
    step: float = 1e-4
    control_period: float | None = None
    coordinator_period: float | None = None
    voltage_limit: float | tuple[float, ...] | None = None
    noise_q: float | tuple[float, ...] = 0.0
    noise_qd: float | tuple[float, ...] = 0.0
    noise_qdd: float | tuple[float, ...] = 0.0
    quantization: float | tuple[float, ...] | None = None
    delay: bool = False
    perturbation: float | tuple[tuple[float, ...], ...] | None = None
    payload_change: tuple[float, float] | None = None
    seed: int = 0
    initial_state: tuple[float, ...] | None = None
    divergence_error: float = DEFAULT_DIVERGENCE_ERROR
    divergence_velocity: float | None = None
    divergence_current: float | None = None
    parameter_scale: ParameterScale | None = None
    name: str = ""

    def __post_init__(self):
        set_ = lambda k, v: object.__setattr__(self, k, v)
        set_("payload", _real(self.payload, "payload", nonneg=True))
        set_("duration", _real(self.duration, "duration", positive=True))
        set_("step", _real(self.step, "step", positive=True))
        if self.step > self.duration:
            raise _fail("step", f"must not exceed the duration ({self.duration} s)", self.step)
        if self.control_period is not None:
            set_("control_period", _real(self.control_period, "control_period", positive=True))
            _ratio(self.control_period, self.step, "control_period", "step")
            _ratio(self.duration, self.control_period, "duration", "control_period")
        else:
            _ratio(self.duration, self.step, "duration", "step")
        if self.coordinator_period is not None:
            set_("coordinator_period", _real(self.coordinator_period, "coordinator_period", positive=True))
            if self.control_period is not None:
                _ratio(self.coordinator_period, self.control_period, "coordinator_period", "control_period")
            else:
                _ratio(self.coordinator_period, self.step, "coordinator_period", "step")
        if self.voltage_limit is not None:
            set_("voltage_limit", _scalar_or_vector(self.voltage_limit, "voltage_limit", positive=True))
        for nm in ("noise_q", "noise_qd", "noise_qdd"):
            set_(nm, _scalar_or_vector(getattr(self, nm), nm, nonneg=True))
        if self.quantization is not None:
            set_("quantization", _scalar_or_vector(self.quantization, "quantization", positive=True))
        if not isinstance(self.delay, (bool, np.bool_)):
            raise _fail("delay", "must be true or false", self.delay)
        set_("delay", bool(self.delay))
        if self.perturbation is not None:
            set_("perturbation", _perturbation(self.perturbation))
        if self.payload_change is not None:
            pc = self.payload_change
            if not isinstance(pc, (list, tuple, np.ndarray)) or len(pc) != 2:
                raise _fail("payload_change", "must be (time, new_mass)", pc)
            t = _real(pc[0], "payload_change.time", nonneg=True)
            if t > self.duration:
                raise _fail("payload_change.time", f"must lie within the run (<= {self.duration} s)", t)
            set_("payload_change", (t, _real(pc[1], "payload_change.new_mass", nonneg=True)))
        if not isinstance(self.seed, numbers.Integral) or isinstance(self.seed, bool) or self.seed < 0 \
                or self.seed >= 2**63:
            raise _fail("seed", "must be an integer in [0, 2^63)", self.seed)
        set_("seed", int(self.seed))
        if self.initial_state is not None:
            v = self.initial_state
            if _is_real(v) or not isinstance(v, (list, tuple, np.ndarray)) or np.ndim(v) != 1 or len(v) % 3:
                raise _fail("initial_state", "must be a model-A state (q, qd, i_a per joint), length 3N", v)
            set_("initial_state", tuple(_real(x, f"initial_state[{j}]") for j, x in enumerate(v)))
        set_("divergence_error", _real(self.divergence_error, "divergence_error", positive=True))
        for nm in ("divergence_velocity", "divergence_current"):
            if getattr(self, nm) is not None:
                set_(nm, _real(getattr(self, nm), nm, positive=True))
        if self.parameter_scale is not None:
            ps = self.parameter_scale
            if isinstance(ps, dict):
                ps = ParameterScale.from_dict(ps)
            if not isinstance(ps, ParameterScale):
                raise _fail("parameter_scale", "must be a ParameterScale or a mapping", ps)
            set_("parameter_scale", None if ps.is_identity else ps)
        if not isinstance(self.name, str):
            raise _fail("name", "must be a string", self.name)

    # -- combination with a model and a design ------------------------------------------------
    def resolve(self, robot: Robot, design_control_period: float | None,
                design_coordinator_period: float | None) -> ResolvedScenario:
        """Check the robot-dependent fields against ``robot`` and fix the periods and tick counts.

        Raises
        ------
        ConfigError
            Naming the field, for a per-joint vector of the wrong length, a period that is not an
            integer multiple of its base, or a missing control period.
        """
        n = robot.n
        tc = self.control_period if self.control_period is not None else design_control_period
        if tc is None:
            raise _fail("control_period", "not given by the scenario nor by the design", show=False)
        tc = _real(tc, "control_period", positive=True)
        ratio = _ratio(tc, self.step, "control_period", "step")
        n_samples_m1 = _ratio(self.duration, tc, "duration", "control_period")
        tco = self.coordinator_period if self.coordinator_period is not None else design_coordinator_period
        cratio = 0
        if tco is not None:
            tco = _real(tco, "coordinator_period", positive=True)
            cratio = _ratio(tco, tc, "coordinator_period", "control_period")
        vl = None if self.voltage_limit is None else _per_joint(self.voltage_limit, n, "voltage_limit")
        noise = np.stack([_per_joint(getattr(self, nm), n, nm) for nm in ("noise_q", "noise_qd", "noise_qdd")])
        quant = None if self.quantization is None else _per_joint(self.quantization, n, "quantization")
        E = None
        if self.perturbation is not None:
            E = _perturbation_matrix(self.perturbation, n)
        x0 = None
        if self.initial_state is not None:
            if len(self.initial_state) != 3 * n:
                raise _fail("initial_state", f"must have 3N = {3 * n} entries, has {len(self.initial_state)}",
                            show=False)
            x0 = np.array(self.initial_state, dtype=float)
        plant_robot = robot if self.parameter_scale is None else self.parameter_scale.apply(robot)
        vmax = self.divergence_velocity
        if vmax is None:
            vmax = VELOCITY_SANITY_FACTOR * float(np.abs(robot.qd_limits()).max())
        imax = self.divergence_current
        if imax is None:
            lim = plant_robot.motor_array("voltage_limit") if all(
                j.motor.voltage_limit is not None for j in plant_robot.joints) else np.full(n, _DEFAULT_SUPPLY_V)
            if vl is not None:
                lim = vl
            imax = CURRENT_SANITY_FACTOR * float(np.max(lim / plant_robot.motor_array("resistance")))
        change_tick = -1
        new_mass = self.payload
        if self.payload_change is not None:
            change_tick = round(self.payload_change[0] / self.step)
            new_mass = self.payload_change[1]
        return ResolvedScenario(
            scenario=self, n=n, plant_robot=plant_robot, control_period=tc, ratio=ratio,
            n_ticks=ratio * n_samples_m1, n_samples=n_samples_m1 + 1, coordinator_period=tco,
            cratio=cratio, voltage_limit=vl, noise=noise, quantization=quant, perturbation=E,
            initial_state=x0, divergence_velocity=float(vmax), divergence_current=float(imax),
            change_tick=change_tick, new_mass=float(new_mass))

    # -- serialisation --------------------------------------------------------------------------
    def to_dict(self) -> dict:
        """JSON-serialisable dict (:meth:`from_dict` inverts it)."""
        out = {}
        for f in fields(self):
            v = getattr(self, f.name)
            if isinstance(v, ParameterScale):
                v = v.to_dict()
            elif isinstance(v, tuple):
                v = [list(r) if isinstance(r, tuple) else r for r in v]
            out[f.name] = v
        return out

    @classmethod
    def from_dict(cls, data: dict) -> Scenario:
        """Build a scenario from a mapping (unknown keys are a ConfigError naming them)."""
        if not isinstance(data, dict):
            raise ConfigError(f"scenario: must be a mapping, got {type(data).__name__}")
        names = {f.name for f in fields(cls)}
        unknown = sorted(set(data) - names)
        if unknown:
            raise ConfigError(f"scenario: unknown field(s) {', '.join(map(repr, unknown))} "
                              f"(allowed: {', '.join(sorted(names))})")
        kw = {}
        for k, v in data.items():
            if k == "parameter_scale" and isinstance(v, dict):
                v = ParameterScale.from_dict(v)
            elif isinstance(v, list):
                v = tuple(tuple(r) if isinstance(r, list) else r for r in v)
            kw[k] = v
        return cls(**kw)

    def with_(self, **changes) -> Scenario:
        """A copy with some fields changed (validated again)."""
        return replace(self, **changes)


def _ratio(value: float, base: float, name: str, base_name: str) -> int:
    r = value / base
    k = round(r)
    if k < 1 or abs(r - k) > _MULTIPLE_RTOL * max(1.0, r):
        raise _fail(name, f"must be an integer multiple of {base_name} ({base!r} s)", value)
    return k


def _perturbation(value):
    if isinstance(value, np.ndarray) and value.ndim == 0:
        value = value.item()
    if _is_real(value):
        return _real(value, "perturbation")
    arr = np.asarray(value, dtype=object)
    if arr.ndim != 2 or arr.shape[0] != arr.shape[1] or arr.shape[0] < 1:
        raise _fail("perturbation", "must be a scalar or a square N x N matrix", value)
    return tuple(tuple(_real(arr[i, j], f"perturbation[{i}][{j}]") for j in range(arr.shape[1]))
                 for i in range(arr.shape[0]))


def _perturbation_matrix(value, n: int) -> np.ndarray:
    if isinstance(value, float):
        E = np.full((n, n), value)
    else:
        E = np.array(value, dtype=float)
        if E.shape != (n, n):
            raise _fail("perturbation", f"must be {n} x {n} for this robot, is {E.shape[0]} x {E.shape[1]}",
                        show=False)
    E = E.copy()
    np.fill_diagonal(E, 1.0)
    return E


@dataclass(frozen=True)
class ResolvedScenario:
    """A scenario checked against one robot and design: flat per-joint arrays and tick counts.

    ``n_ticks = ratio * (n_samples - 1)`` ticks of ``step``; control sample k is at tick
    ``k * ratio``; coordinator samples are control samples with ``k % cratio == 0`` (``cratio = 0``:
    no coordinator).
    """

    scenario: Scenario
    n: int
    plant_robot: Robot
    control_period: float
    ratio: int
    n_ticks: int
    n_samples: int
    coordinator_period: float | None
    cratio: int
    voltage_limit: np.ndarray | None
    noise: np.ndarray  # (3, N)
    quantization: np.ndarray | None
    perturbation: np.ndarray | None
    initial_state: np.ndarray | None
    divergence_velocity: float
    divergence_current: float
    change_tick: int
    new_mass: float
    extra: dict = field(default_factory=dict)

    @property
    def sample_times(self) -> np.ndarray:
        """Control sample times t_k = k * control_period (n_samples,), s (computed from integer ticks)."""
        return np.arange(self.n_samples) * self.ratio * self.scenario.step

    @property
    def n_coord(self) -> int:
        return 0 if self.cratio == 0 else (self.n_samples - 1) // self.cratio + 1

    @property
    def coordinator_times(self) -> np.ndarray:
        if self.cratio == 0:
            return np.zeros(0)
        return np.arange(self.n_coord) * self.cratio * self.ratio * self.scenario.step
