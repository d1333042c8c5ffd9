"""Simulation scenarios: everything about one closed-loop run that is *not* the design.

A :class:`Scenario` is frozen and validated on construction; every invalid field raises
:class:`~manipctl.errors.ConfigError` with a one-line message naming the field. Fields whose size
depends on the robot (per-joint vectors, the N x N perturbation matrix, the initial state) are
checked against N when the scenario meets a model (:meth:`Scenario.resolve`).

The plant a scenario describes is the *truth*: the robot file's model with the true payload,
optionally a multiplicative :class:`ParameterScale` (link masses / inertias / motor constants),
a structural perturbation E of the interconnections (methods §7.4), and a payload change at a given
time. The controller never sees any of it; it sees only the measured joint states (with the
scenario's noise, quantisation and delay), the desired trajectory and its own arrays.
"""

from __future__ import annotations

import math
import numbers
import operator
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field, fields, replace
from typing import Any

import numpy as np

from manipctl.description.robot import Link, Robot
from manipctl.checks import boolean, choice, first_problem, integer, line, number
from manipctl.errors import ConfigError, ScenarioFieldError

__all__ = [
    "CURRENT_SANITY_FACTOR",
    "DEFAULT_DIVERGENCE_ERROR",
    "PLANT_ARRAYS",
    "VELOCITY_SANITY_FACTOR",
    "ParameterScale",
    "ResolvedScenario",
    "ResolvedSettings",
    "Scenario",
    "default_divergence_current",
    "plant_base_arrays",
    "scale_plant_arrays",
    "stack_parameter_scales",
]

#: Default tracking-error divergence limit, rad. The thesis moves span at most 1 rad per joint
#: (§8: delta = 1.0 / 0.8 / -0.8 rad) and the worst controller of methods §13 (the linear baseline at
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


def _fail(name: str, problem: str, value: Any = None, show: bool = True) -> ScenarioFieldError:
    """The error of field ``name``: ``<rule> (got <value>)`` as every configuration file's problems read
    (:func:`manipctl.checks.line`)."""
    return ScenarioFieldError(name, line("", problem, value) if show else problem)


def _is_real(x: Any) -> bool:
    t = type(x)
    if t is float or t is int:  # the common case, without the ABC check
        return True
    return isinstance(x, numbers.Real) and not isinstance(x, (bool, np.bool_))


def _checked(name: str, check, value: Any, **kwargs: Any) -> Any:
    """``value`` through one of :mod:`manipctl.checks`' field checks (its other arguments by name); its first
    problem raised as field ``name``'s :class:`ScenarioFieldError` (the messages of every configuration file)."""
    out, problem = first_problem(check, value, **kwargs)
    if problem is not None:
        raise ScenarioFieldError(name, problem)
    return out


def _real(value: Any, name: str, *, positive: bool = False, nonneg: bool = False) -> float:
    """:func:`manipctl.checks.number` of ``value`` (a 0-d array as its item), as :func:`_checked` (called
    directly: a Scenario checks about twenty numbers)."""
    if type(value) is float and math.isfinite(value) and not (positive and value <= 0.0) \
            and not (nonneg and value < 0.0):
        return value  # what number() gives a valid float: the common case first
    if isinstance(value, np.ndarray) and value.ndim == 0:
        value = value.item()
    problems: list[str] = []
    x = number(value, "", problems, positive=positive, nonneg=nonneg)
    if problems:
        raise ScenarioFieldError(name, problems[0])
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


def default_divergence_current(supply_limit: np.ndarray, resistance: np.ndarray) -> np.ndarray | float:
    """The default current divergence limit: :data:`CURRENT_SANITY_FACTOR` x the largest stall current.

    Parameters
    ----------
    supply_limit : ndarray, shape (N,)
        Supply limits, V (the scenario's voltage limit, else the robot file's, else 100 V).
    resistance : ndarray, shape (..., N)
        The plant's armature resistances R_a, ohm (one row per scenario for a batch).

    Returns
    -------
    float64 or ndarray, shape (...)
        ``CURRENT_SANITY_FACTOR * max_i(supply_limit_i / R_a,i)``, A.
    """
    return CURRENT_SANITY_FACTOR * np.max(supply_limit / resistance, axis=-1)


#: The plant arrays a :class:`ParameterScale` multiplies: ``(array name, scale field)``. Link arrays are
#: ``link_mass`` (N,) and ``link_inertia`` (N, 3, 3) (about the COM); the others are the motors' (N,).
PLANT_ARRAYS: tuple[tuple[str, str], ...] = (
    ("link_mass", "link_mass"), ("link_inertia", "link_inertia"), ("rotor_inertia", "rotor_inertia"),
    ("viscous_friction", "viscous_friction"), ("torque_constant", "motor_constant"),
    ("back_emf_constant", "motor_constant"), ("resistance", "resistance"), ("inductance", "inductance"))


def plant_base_arrays(robot: Robot) -> dict[str, np.ndarray]:
    """The robot file's values of the :data:`PLANT_ARRAYS` (float64; ``link_inertia`` (N, 3, 3))."""
    out = {"link_mass": np.array([j.link.mass for j in robot.joints], dtype=float),
           "link_inertia": np.array([j.link.inertia for j in robot.joints], dtype=float)}
    for name, _ in PLANT_ARRAYS[2:]:
        out[name] = robot.motor_array(name)
    return out


def scale_plant_arrays(base: dict[str, np.ndarray], factors: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """The scaled plant arrays: every :data:`PLANT_ARRAYS` entry of ``base`` times its scale field.

    Parameters
    ----------
    base : dict
        :func:`plant_base_arrays` of the robot (each (N,), ``link_inertia`` (N, 3, 3)).
    factors : dict
        Per-joint factors of every :class:`ParameterScale` field, each (..., N): (N,) for one scale, (S, N)
        for a batch (:func:`stack_parameter_scales`).

    Returns
    -------
    dict
        The products, each (..., N) (``link_inertia`` (..., N, 3, 3)); elementwise, so a batch row equals
        the one scale's result bit for bit.
    """
    out = {}
    for name, fld in PLANT_ARRAYS:
        f = np.asarray(factors[fld], dtype=float)
        out[name] = base[name] * (f[..., None, None] if name == "link_inertia" else f)
    return out


def stack_parameter_scales(scales: Sequence[ParameterScale | None], n: int
                           ) -> tuple[dict[str, np.ndarray], list[int]]:
    """Per-joint factors of many scalings, stacked: one (S, N) array per :class:`ParameterScale` field.

    ``None`` is the identity (factors 1). Row s holds exactly the values :meth:`ParameterScale.apply`
    multiplies with (a scalar repeated, or the per-joint tuple).

    Returns
    -------
    factors : dict
        Field name -> (S, N) float64.
    bad : list of int
        Indices of the scalings with a per-joint tuple of another length than ``n`` (their rows are
        left at 1; :meth:`ParameterScale.apply` raises the ConfigError naming the field).
    """
    S = len(scales)
    bad: set[int] = set()
    out = {}
    for f in _SCALE_FIELDS:
        arr = np.ones((S, n))
        s_idx, s_val, t_idx, t_val = [], [], [], []
        for j, ps in enumerate(scales):
            if ps is None:
                continue
            v = getattr(ps, f)
            if isinstance(v, tuple):
                if len(v) != n:
                    bad.add(j)
                else:
                    t_idx.append(j)
                    t_val.append(v)
            elif v != 1.0:
                s_idx.append(j)
                s_val.append(v)
        if s_idx:
            arr[s_idx] = np.array(s_val, dtype=float)[:, None]
        if t_idx:
            arr[t_idx] = np.array(t_val, dtype=float)
        out[f] = arr
    return out, sorted(bad)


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
        for name in _SCALE_FIELDS:
            object.__setattr__(self, name,
                               _scalar_or_vector(getattr(self, name), f"parameter_scale.{name}", positive=True))

    @property
    def is_identity(self) -> bool:
        # every field is a float or a tuple of floats (__post_init__)
        return all(v == 1.0 if type(v) is float else all(x == 1.0 for x in v)
                   for v in (getattr(self, name) for name in _SCALE_FIELDS))

    def apply(self, robot: Robot) -> Robot:
        """The robot with its parameters scaled (a new frozen :class:`Robot`).

        Raises
        ------
        ConfigError
            If a per-joint tuple does not have N entries.
        """
        v = scale_plant_arrays(plant_base_arrays(robot), self.factors(robot.n))
        out = robot
        for i, jt in enumerate(robot.joints):
            lk, mo = jt.link, jt.motor
            link = Link(mass=v["link_mass"][i], com=lk.com, inertia=v["link_inertia"][i])
            motor = replace(  # the ratings and limits stay the robot file's
                mo, rotor_inertia=v["rotor_inertia"][i], viscous_friction=v["viscous_friction"][i],
                torque_constant=v["torque_constant"][i], back_emf_constant=v["back_emf_constant"][i],
                resistance=v["resistance"][i], inductance=v["inductance"][i])
            out = out.with_joint_changes(i, link=link, motor=motor)
        return out

    def factors(self, n: int) -> dict[str, np.ndarray]:
        """Per-joint factors of every field, each (n,) float64.

        Raises
        ------
        ConfigError
            If a per-joint tuple does not have ``n`` entries (naming the field).
        """
        return {f.name: _per_joint(getattr(self, f.name), n, f"parameter_scale.{f.name}") for f in fields(self)}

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
        Base RK4 step h, s (default 1e-4 = 0.1 ms, methods §11). Time is counted in integer ticks of it.
    control_period : float or None
        Control sampling period, s, an integer multiple of ``step``; None: the design's.
    coordinator_period : float or None
        Coordinator period, s, an integer multiple of the control period; None: the design's.
    voltage_limit : None, float or tuple (N,)
        Supply limit |u_i| <= limit, V (saturation of the applied voltage). None: no saturation (the
        thesis reports none, methods §10.2). Use ``model.motors.voltage_limit`` for the robot file's.
    current_limit : "robot", None, float or tuple (N,)
        The drives' armature-current limit |i_a| <= limit, A (docs/methods.md, "Drive current limits"): the
        current saturates (model A). ``"robot"`` (the default): the robot file's
        (:attr:`~manipctl.description.robot.Motor.effective_current_limit`; none for a joint without a
        rating); None (or ``"none"``): no limit. Model B (``perturbation``) has no current state: a finite
        limit is refused there.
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
        Structural perturbation E (methods §7.4): the plant's interconnections A_ij, B_ij (i != j) are
        scaled by E_ij (the diagonal is ignored, E_ii = 1). A scalar means E_ij = value for all
        i != j. When set, the plant is model B in factorised form; None: model A (the default).
    payload_change : None or (time, new_mass)
        At ``time`` (s, rounded to the nearest tick) the payload becomes ``new_mass`` kg (picked up or
        dropped; q, qd and i_a are continuous through the change).
    seed : int
        Seed of the measurement noise (>= 0).
    initial_state : None or tuple (3N,)
        Model-A state (q, qd, i_a per joint, subsystem-major). None: methods §11, q(0) = q_d(0),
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
    sensing : {"ideal", "encoder"}
        ``ideal`` (the default): the controller reads q, qd and the acceleration sensor's qdd (with the
        noise, ``quantization`` and delays above). ``encoder``: only the joint angle is measured, by an
        encoder of ``encoder_counts`` counts per revolution (quantised to its resolution); qd and qdd
        come from the ``observer`` (docs/methods.md, "Sensing and estimators").
    encoder_counts : int
        Counts per revolution of the encoder shaft (default 8000 = 2,000 lines x 4), in [1, 1e9].
    encoder_side : {"motor", "link"}
        Where the encoder sits: on the motor shaft (link-angle resolution ``2 pi / (counts x gear_ratio)``,
        the robot file's gear ratios; the default) or on the link (``2 pi / counts``).
    observer : None or {"none", "filtered-difference", "kalman", "kalman-disturbance"}
        Each joint's estimator of (q, qd, qdd) from its own measured angle (and the voltage it applied):
        :mod:`manipctl.simulation.sensing`. None: :data:`~manipctl.simulation.sensing.DEFAULT_OBSERVER` with
        encoder sensing, ``none`` with ideal sensing. With an observer the measured qd and qdd are not read
        (``noise_qd`` / ``noise_qdd`` must be 0).
    observer_cutoff : float or None
        The filtered-difference estimator's low-pass cutoff, Hz (None: 300 Hz).
    observer_jerk : float or None
        The Kalman observers' process-noise std on the jerk per sample, rad/s^3 (None: their default).
    current_sensing : bool
        Each drive also measures its armature current (model A), quantised to ``current_resolution``; a Kalman
        observer (``kalman``, ``kalman-disturbance``) reads it as a second measurement, with a current-bias
        state for the load (docs/methods.md, "Sensing and estimators"). Default False.
    current_resolution : float, tuple (N,) or None
        The current sensor's resolution, A (>= 0; 0: exact). None: a 12-bit converter over +-10 A (4.9 mA).
    observer_current_bias : float or None
        The current-bias state's random-walk std per sample, A (None: 3e-3 A).
    start : {"rest", "bumpless"}
        ``rest`` (the default, as before): the law's output is applied from t = 0 as it is, against the
        plant's static holding current. ``bumpless``: the controller reads the drives' currents once at
        t = 0 and offsets its output by the voltage that held the arm, ``u0 = R_a i_a(0) + K_b n qd(0)``
        (the robot file's R_a, K_b), for the whole run; a disturbance observer starts at the jerk the
        nominal model sees at rest (d = -b u0), every other estimator state at the measured state.
    measurement_delay : float
        Sensor delay d, s (default 0): the measurement used at t_k is the plant's at t_k - d (before t = 0:
        the initial state). An integer multiple of ``step`` (the RK4 grid holds the past states exactly),
        at most the duration.
    """

    payload: float = 0.0
    duration: float = 3.0
    step: float = 1e-4
    control_period: float | None = None
    coordinator_period: float | None = None
    voltage_limit: float | tuple[float, ...] | None = None
    current_limit: str | float | tuple[float, ...] | None = "robot"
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
    sensing: str = "ideal"
    encoder_counts: int = 8000
    encoder_side: str = "motor"
    observer: str | None = None
    observer_cutoff: float | None = None
    observer_jerk: float | None = None
    current_sensing: bool = False
    current_resolution: float | tuple[float, ...] | None = None
    observer_current_bias: float | None = None
    measurement_delay: float = 0.0
    start: str = "rest"

    def __post_init__(self):
        from manipctl.limits import MAX_DURATION_S, MAX_PAYLOAD_KG, MAX_RK4_STEPS, MAX_RUN_SAMPLES

        set_ = lambda k, v: object.__setattr__(self, k, v)
        set_("payload", _real(self.payload, "payload", nonneg=True))
        if self.payload > MAX_PAYLOAD_KG:
            raise _fail("payload", f"must be <= {MAX_PAYLOAD_KG:g} kg", self.payload)
        set_("duration", _real(self.duration, "duration", positive=True))
        if self.duration > MAX_DURATION_S:
            raise _fail("duration", f"must be <= {MAX_DURATION_S:g} s", self.duration)
        set_("step", _real(self.step, "step", positive=True))
        if self.step > self.duration:
            raise _fail("step", f"must not exceed the duration ({self.duration} s)", self.step)
        if self.duration / self.step > MAX_RK4_STEPS:
            raise _fail("step", f"gives more than {MAX_RK4_STEPS:g} RK4 steps over {self.duration:g} s", self.step)
        if self.control_period is not None and _is_real(self.control_period) and self.control_period > 0 \
                and self.duration / float(self.control_period) > MAX_RUN_SAMPLES:
            raise _fail("control_period", f"gives more than {MAX_RUN_SAMPLES:g} samples over {self.duration:g} s",
                        self.control_period)
        if self.control_period is not None:
            set_("control_period", _real(self.control_period, "control_period", positive=True))
            _ratio(self.control_period, self.step, "control_period", "step")
            _ratio(self.duration, self.control_period, "duration", "control_period")
        else:
            _ratio(self.duration, self.step, "duration", "step")
        if self.coordinator_period is not None:
            set_("coordinator_period", _real(self.coordinator_period, "coordinator_period", positive=True))
            if self.coordinator_period > self.duration:
                raise _fail("coordinator_period", f"must not exceed the duration ({self.duration:g} s): the "
                            "coordinator would never sample", self.coordinator_period)
            if self.control_period is not None:
                _ratio(self.coordinator_period, self.control_period, "coordinator_period", "control_period")
            else:
                _ratio(self.coordinator_period, self.step, "coordinator_period", "step")
        if self.voltage_limit is not None:
            set_("voltage_limit", _scalar_or_vector(self.voltage_limit, "voltage_limit", positive=True))
        set_("current_limit", _current_limit_field(self.current_limit))
        for nm in ("noise_q", "noise_qd", "noise_qdd"):
            set_(nm, _scalar_or_vector(getattr(self, nm), nm, nonneg=True))
        if self.quantization is not None:
            set_("quantization", _scalar_or_vector(self.quantization, "quantization", positive=True))
        set_("delay", _checked("delay", boolean, self.delay))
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
        set_("seed", _checked("seed", integer, self.seed, lo=0, hi=2**63 - 1))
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
        self._check_sensing(set_)

    def _check_sensing(self, set_) -> None:
        from manipctl.simulation.sensing import ENCODER_SIDES, OBSERVERS, SENSING

        names = [("sensing", SENSING), ("encoder_side", ENCODER_SIDES), ("start", ("rest", "bumpless"))]
        if self.observer is not None:
            names.append(("observer", OBSERVERS))
        for nm, allowed in names:
            v = getattr(self, nm)
            set_(nm, _checked(nm, choice, v.strip().lower() if isinstance(v, str) else v, allowed=allowed))
        c = self.encoder_counts
        if isinstance(c, float) and c.is_integer():
            c = int(c)
        set_("encoder_counts", _checked("encoder_counts", integer, c, lo=1, hi=10**9))  # counts per revolution
        set_("current_sensing", _checked("current_sensing", boolean, self.current_sensing))
        if self.current_resolution is not None:
            set_("current_resolution", _scalar_or_vector(self.current_resolution, "current_resolution", nonneg=True))
        for nm in ("observer_cutoff", "observer_jerk", "observer_current_bias"):
            if getattr(self, nm) is not None:
                x = _real(getattr(self, nm), nm, positive=True)
                if x > 1e9:
                    raise _fail(nm, "must be <= 1e9", x)
                set_(nm, x)
        d = _real(self.measurement_delay, "measurement_delay", nonneg=True)
        if d > self.duration:
            raise _fail("measurement_delay", f"must not exceed the duration ({self.duration:g} s)", d)
        if d > 0.0:
            r = d / self.step
            if abs(r - round(r)) > 1e-6 * max(1.0, r):
                raise _fail("measurement_delay", f"must be an integer multiple of the step ({self.step!r} s): "
                            "the delayed measurement is a past state of the RK4 grid", d)
        set_("measurement_delay", d + 0.0)  # no negative zero
        obs = self.resolved_observer()
        if self.sensing == "encoder":
            if self.quantization is not None:
                raise _fail("quantization", "is set by the encoder with sensing 'encoder' (encoder_counts, "
                            "encoder_side); give one of them", self.quantization)
            if obs == "none":
                raise _fail("observer", "sensing 'encoder' measures the angle only: qd and qdd need an "
                            "observer (filtered-difference, kalman or kalman-disturbance)", self.observer)
        if self.current_sensing:
            if obs not in ("kalman", "kalman-disturbance"):
                raise _fail("current_sensing", "the measured current is read by a Kalman observer: give observer "
                            f"kalman or kalman-disturbance (this scenario's is {obs!r})", show=False)
            if self.perturbation is not None:
                raise _fail("current_sensing", "a structural perturbation runs model B, which has no armature "
                            "current to measure", show=False)
        else:
            for nm in ("current_resolution", "observer_current_bias"):
                if getattr(self, nm) is not None:
                    raise _fail(nm, "is a setting of current sensing: give current_sensing true",
                                getattr(self, nm))
        if obs != "none":
            for nm in ("noise_qd", "noise_qdd"):
                if np.any(np.asarray(getattr(self, nm)) > 0.0):
                    raise _fail(nm, f"there is no velocity or acceleration sensor with observer {obs!r} (only "
                                "the angle is read): leave it 0", getattr(self, nm))

    def resolved_observer(self) -> str:
        """The observer this scenario runs: ``observer``, else the default of its ``sensing``."""
        from manipctl.simulation.sensing import DEFAULT_OBSERVER

        if self.observer is not None:
            return self.observer
        return DEFAULT_OBSERVER if self.sensing == "encoder" else "none"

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
        st = self.resolve_settings(robot, design_control_period, design_coordinator_period)
        plant_robot = robot if self.parameter_scale is None else self.parameter_scale.apply(robot)
        imax = st.divergence_current
        if imax is None:
            imax = default_divergence_current(st.supply_limit, plant_robot.motor_array("resistance"))
        return ResolvedScenario(
            scenario=self, n=robot.n, plant_robot=plant_robot, control_period=st.control_period, ratio=st.ratio,
            n_ticks=st.n_ticks, n_samples=st.n_samples, coordinator_period=st.coordinator_period,
            cratio=st.cratio, voltage_limit=st.voltage_limit, noise=st.noise, quantization=st.quantization,
            perturbation=st.perturbation, initial_state=st.initial_state,
            divergence_velocity=st.divergence_velocity, divergence_current=float(imax),
            change_tick=st.change_tick, new_mass=float(self.payload if st.new_mass is None else st.new_mass),
            current_limit=st.current_limit, current_reference=st.current_reference, observer=st.observer,
            measurement_ticks=st.measurement_ticks, measurement_variance=st.measurement_variance,
            encoder_resolution=st.encoder_resolution, current_resolution=st.current_resolution)

    def resolve_settings(self, robot: Robot, design_control_period: float | None,
                         design_coordinator_period: float | None) -> ResolvedSettings:
        """The part of :meth:`resolve` that does not depend on the plant (``payload``, ``parameter_scale``),
        the ``seed`` or the ``name``: a function of :meth:`settings_key`, the robot and the design's periods.

        Raises
        ------
        ConfigError
            As :meth:`resolve` (every check but the parameter scale's).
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
        ilim, iref = self._current_limits(robot)
        noise = np.stack([_per_joint(getattr(self, nm), n, nm) for nm in ("noise_q", "noise_qd", "noise_qdd")])
        quant = None if self.quantization is None else _per_joint(self.quantization, n, "quantization")
        enc_res = None
        if self.sensing == "encoder":
            from manipctl.simulation.sensing import encoder_resolution

            quant = enc_res = encoder_resolution(self.encoder_counts, self.encoder_side,
                                                 robot.motor_array("gear_ratio"))
        observer = self.resolved_observer()
        cur_res = None
        if self.current_sensing:
            from manipctl.simulation.sensing import DEFAULT_CURRENT_RESOLUTION

            cur_res = (np.full(n, DEFAULT_CURRENT_RESOLUTION) if self.current_resolution is None
                       else _per_joint(self.current_resolution, n, "current_resolution"))
        mvar = None
        if observer != "none":
            from manipctl.simulation.sensing import measurement_variance

            mvar = measurement_variance(quant, noise[0])
        E = None
        if self.perturbation is not None:
            E = _perturbation_matrix(self.perturbation, n)
            if np.isfinite(ilim).any():
                j = int(np.flatnonzero(np.isfinite(ilim))[0])
                src = "the robot file's" if self.current_limit == "robot" else "the"
                raise _fail("current_limit", f"{src} current limit ({ilim[j]:g} A on joint "
                            f"{robot.joints[j].name!r}) applies to the model-A plant (state q, qd, i_a); a "
                            "structural perturbation runs model B, which has no current state: give "
                            "current_limit none with a perturbation", show=False)
        x0 = None
        if self.initial_state is not None:
            if len(self.initial_state) != 3 * n:
                raise _fail("initial_state", f"must have 3N = {3 * n} entries, has {len(self.initial_state)}",
                            show=False)
            x0 = np.array(self.initial_state, dtype=float)
        vmax = self.divergence_velocity
        if vmax is None:
            vmax = VELOCITY_SANITY_FACTOR * float(np.abs(robot.qd_limits()).max())
        lim = None
        if self.divergence_current is None:  # the supply limits of the stall currents (the plant keeps them)
            lim = robot.motor_array("voltage_limit") if all(
                j.motor.voltage_limit is not None for j in robot.joints) else np.full(n, _DEFAULT_SUPPLY_V)
            if vl is not None:
                lim = vl
        change_tick = -1
        new_mass = None
        if self.payload_change is not None:
            change_tick = round(self.payload_change[0] / self.step)
            new_mass = self.payload_change[1]
        return ResolvedSettings(
            control_period=tc, ratio=ratio, n_ticks=ratio * n_samples_m1, n_samples=n_samples_m1 + 1,
            coordinator_period=tco, cratio=cratio, voltage_limit=vl, noise=noise, quantization=quant,
            perturbation=E, initial_state=x0, divergence_velocity=float(vmax),
            divergence_current=self.divergence_current, supply_limit=lim, change_tick=change_tick,
            new_mass=new_mass, current_limit=ilim, current_reference=iref, observer=observer,
            measurement_ticks=int(round(self.measurement_delay / self.step)), measurement_variance=mvar,
            encoder_resolution=enc_res, current_resolution=cur_res)

    def _current_limits(self, robot: Robot) -> tuple[np.ndarray, np.ndarray]:
        """``(limit, reference)`` (N,), A, inf where none: the drives' current limits of this scenario, and the
        current its reports compare with (the limit where there is one, else the robot file's rating).

        The robot file's values are the nominal robot's (a drive's current limit is a setting in A: a
        parameter scale of the motor constant does not move it)."""
        n = robot.n
        rating = np.array([np.inf if j.motor.effective_current_limit is None else j.motor.effective_current_limit
                           for j in robot.joints], dtype=float)
        cl = self.current_limit
        if cl == "robot":
            ilim = rating.copy()
        elif cl is None:
            ilim = np.full(n, np.inf)
        else:
            ilim = _per_joint(cl, n, "current_limit")
        iref = np.where(np.isfinite(ilim), ilim, rating)
        return ilim, iref

    def settings_key(self) -> tuple | None:
        """Hashable key of the fields :meth:`resolve_settings` reads (all but ``payload``,
        ``parameter_scale``, ``seed`` and ``name``): scenarios with equal keys have equal settings, bit for
        bit, for one robot and design. None for a scenario holding a negative zero (-0.0 == 0.0 and hashes
        alike, but its arrays carry the sign) or an unhashable value: resolve it on its own."""
        key = _SETTINGS_GETTER(self)
        for v in (self.noise_q, self.noise_qd, self.noise_qdd, self.payload_change, self.initial_state,
                  self.perturbation):  # the fields that admit a zero (the others are > 0 or not floats)
            if v is not None and _has_negative_zero(v):
                return None
        try:
            hash(key)
        except TypeError:
            return None
        return key

    # -- serialisation --------------------------------------------------------------------------
    def to_dict(self) -> dict:
        """JSON-serialisable dict (:meth:`from_dict` inverts it)."""
        out = {}
        for f in fields(self):
            v = getattr(self, f.name)
            if f.name in _SENSING_DEFAULTS and v == _SENSING_DEFAULTS[f.name]:
                continue  # the records of runs with today's sensors stay as they were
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
            raise ConfigError(f"scenario: must be a mapping (got {type(data).__name__})")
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
        """A copy with some fields changed (validated again).

        ``dataclasses.replace`` without its per-field bookkeeping (a campaign makes one scenario per draw):
        the fields, the changes over them, then the same ``__post_init__``; an unknown name goes through
        ``replace`` itself, for its ``TypeError``."""
        if not (_WITH_COPIES and changes.keys() <= _FIELD_SET):
            return replace(self, **changes)
        values = {name: getattr(self, name) for name in _FIELD_NAMES}
        values.update(changes)
        new = object.__new__(type(self))
        new.__dict__.update(values)
        new.__post_init__()
        return new


def _current_limit_field(value):
    """The ``current_limit`` field: ``"robot"``, None (``"none"``), a positive number or a per-joint tuple."""
    if isinstance(value, str):
        v = value.strip().lower()
        if v == "robot":
            return "robot"
        if v == "none":
            return None
        raise _fail("current_limit", "must be 'robot' (the robot file's), 'none', a current in A (> 0) or a list "
                    "of per-joint currents", value)
    if value is None:
        return None
    return _scalar_or_vector(value, "current_limit", positive=True)


def _ratio(value: float, base: float, name: str, base_name: str) -> int:
    r = value / base
    k = round(r)
    if k < 1 or abs(r - k) > _MULTIPLE_RTOL * max(1.0, r):
        raise _fail(name, f"must be an integer multiple of {base_name} ({base!r} s)", value)
    return k


def _has_negative_zero(v) -> bool:
    if isinstance(v, float):
        return v == 0.0 and math.copysign(1.0, v) < 0.0
    if isinstance(v, tuple):
        return any(_has_negative_zero(x) for x in v)
    return False


_SCALE_FIELDS: tuple[str, ...] = tuple(f.name for f in fields(ParameterScale))
#: Scenario's fields, for :meth:`Scenario.with_` (which copies them itself while every one is an __init__ field).
_FIELD_NAMES: tuple[str, ...] = tuple(f.name for f in fields(Scenario))
_FIELD_SET = frozenset(_FIELD_NAMES)
_WITH_COPIES = all(f.init for f in fields(Scenario))
#: The sensing fields and their defaults: :meth:`Scenario.to_dict` leaves them out at these values.
_SENSING_DEFAULTS: dict[str, Any] = {"sensing": "ideal", "encoder_counts": 8000, "encoder_side": "motor",
                                     "observer": None, "observer_cutoff": None, "observer_jerk": None,
                                     "current_sensing": False, "current_resolution": None,
                                     "observer_current_bias": None, "measurement_delay": 0.0, "start": "rest"}
#: Scenario fields :meth:`Scenario.resolve_settings` depends on.
_SETTINGS_FIELDS: tuple[str, ...] = tuple(f.name for f in fields(Scenario)
                                          if f.name not in ("payload", "parameter_scale", "seed", "name"))
_SETTINGS_GETTER = operator.attrgetter(*_SETTINGS_FIELDS)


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


@dataclass(frozen=True, eq=False)
class ResolvedSettings:
    """The plant-independent part of a resolved scenario (:meth:`Scenario.resolve_settings`).

    The fields of :class:`ResolvedScenario` that do not depend on the payload, the parameter scale, the
    seed or the name, plus what the plant-dependent ones are made of: ``divergence_current`` is the
    scenario's (None: :func:`default_divergence_current` of ``supply_limit`` (N,), V, and the plant's R_a),
    ``new_mass`` the payload after the change (None: no change; the payload stays).
    """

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
    divergence_current: float | None
    supply_limit: np.ndarray | None
    change_tick: int
    new_mass: float | None
    current_limit: np.ndarray  # (N,), A, inf: none
    current_reference: np.ndarray  # (N,), A, inf: none (the limit, else the robot file's rating)
    observer: str = "none"  # the estimator (sensing.OBSERVERS)
    measurement_ticks: int = 0  # the measurement delay in ticks of the step
    measurement_variance: np.ndarray | None = None  # (N,), rad^2, for the observer
    encoder_resolution: np.ndarray | None = None  # (N,), rad (sensing 'encoder')
    current_resolution: np.ndarray | None = None  # (N,), A (current sensing; None: off)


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
    current_limit: np.ndarray = None  # (N,), A, inf: none (set by Scenario.resolve)
    current_reference: np.ndarray = None  # (N,), A, inf: none
    observer: str = "none"
    measurement_ticks: int = 0
    measurement_variance: np.ndarray | None = None
    encoder_resolution: np.ndarray | None = None
    current_resolution: np.ndarray | None = None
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
