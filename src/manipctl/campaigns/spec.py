"""Campaign files: a strict YAML schema, parsed into a frozen :class:`Campaign`.

A campaign is a robot, one or more controller designs (each designed once), a scenario space, the
simulation settings shared by every run, and the metrics to keep. See docs/campaigns.md for the full
reference; in short::

    robot: puma3                      # catalog name, or a path (relative to the campaign file)
    designs:
      - name: local
        controller: local
        options: {bounds: ratio, error_scaling: 100, boundary_layer: sampled}   # DesignOptions fields
      - {name: linear, controller: linear}
    design_samples: 20000             # region samples of the decomposition (default 20000)
    scenarios:
      samples: 10000                  # random draws (per grid point when there are grid axes)
      seed: 7
      payload: {uniform: [0.0, 20.0]} # kg
      scale:                          # multiplies the nominal value, per joint
        motor.resistance: {normal: [1.0, 0.05]}
        link.mass: {uniform: [0.9, 1.1]}
    simulation: {duration: 3.0, control_period: 0.001}
    metrics: [max_abs_error, rms_error, max_abs_voltage, status]

Every problem is a :class:`~manipctl.errors.ConfigError` line naming the file and the field; all
problems of a file are reported at once.

Values of the scenario space
----------------------------
A value is a number (a constant), or a mapping with exactly one distribution key and, for per-joint
quantities, an optional ``independent`` flag:

==============================  ===========================================================
``{uniform: [lo, hi]}``         uniform on [lo, hi), lo < hi
``{normal: [mean, std]}``       Gaussian, std > 0
``{lognormal: [mu, sigma]}``    exp of a Gaussian N(mu, sigma^2), sigma > 0
``{choice: [v1, v2, ...]}``     one of the values, equally likely
``{grid: [v1, v2, ...]}``       a grid axis: every value, crossed with the other grid axes
``{linspace: [lo, hi, n]}``     a grid axis of n evenly spaced values
==============================  ===========================================================

``independent: true`` (the default for ``scale`` entries and ``noise``) draws one value per joint;
``false`` draws one value shared by all joints. For ``perturbation`` the default is one value for
every off-diagonal E_ij; ``independent: true`` draws each E_ij (i != j) separately.
"""

from __future__ import annotations

import copy
import hashlib
import json
import math
import numbers
import re
import zlib
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

import numpy as np

from manipctl.checks import Problems, boolean, integer, show, unknown
from manipctl.errors import ConfigError, RobotFileError, ScenarioFieldError
from manipctl.limits import MAX_CAMPAIGN_SCENARIOS, MAX_GRID_POINTS, MAX_REGION_SAMPLES
from manipctl.serialization import plain
from manipctl.yamlio import parse_config_yaml

__all__ = [
    "DEFAULT_CHUNK_SIZE",
    "DEFAULT_DESIGN_SAMPLES",
    "DEFAULT_METRICS",
    "DISTRIBUTIONS",
    "FORMAT",
    "METRIC_ALIASES",
    "SCALE_PARAMETERS",
    "SIMULATION_FIELDS",
    "Axis",
    "Campaign",
    "DesignEntry",
    "Distribution",
    "MetricSpec",
    "ScenarioSpace",
    "campaign_from_dict",
    "load_campaign",
    "parse_campaign_text",
    "stream",
]

#: Format tag of campaign manifests (bumped when the layout changes).
FORMAT = "manipctl-campaign/1"

#: Campaign-file name of a parameter scaling -> :class:`~manipctl.simulation.ParameterScale` field.
SCALE_PARAMETERS: dict[str, str] = {
    "link.mass": "link_mass",
    "link.inertia": "link_inertia",
    "motor.rotor_inertia": "rotor_inertia",
    "motor.viscous_friction": "viscous_friction",
    "motor.constant": "motor_constant",
    "motor.resistance": "resistance",
    "motor.inductance": "inductance",
}

#: Metric names of the campaign file that are aliases of :data:`manipctl.results.metrics.METRIC_NAMES`.
METRIC_ALIASES: dict[str, str] = {"max_abs_error": "max_e_q", "rms_error": "rms_e_q", "max_abs_voltage": "max_u"}

DISTRIBUTIONS = ("uniform", "normal", "lognormal", "choice", "grid", "linspace")

#: Scenario fields the ``simulation`` block may set (shared by every run of the campaign).
SIMULATION_FIELDS = ("duration", "step", "control_period", "coordinator_period", "voltage_limit", "quantization",
                     "delay", "payload_change", "divergence_error", "divergence_velocity", "divergence_current",
                     "noise_q", "noise_qd", "noise_qdd", "perturbation", "payload", "sensing", "encoder_counts",
                     "encoder_side", "observer", "observer_cutoff", "observer_jerk", "current_sensing",
                     "current_resolution", "observer_current_bias", "measurement_delay", "start", "current_limit")

DEFAULT_METRICS = ("max_e_q", "rms_e_q", "max_u", "status")
#: Scenarios per chunk by default: two lane blocks (manipctl.simulation.lanes runs model-A batches in blocks of
#: manipctl.dynamics.codegen.LANES = 64 scenarios; a chunk that is not a multiple of 64 pads its last block).
DEFAULT_CHUNK_SIZE = 128
DEFAULT_DESIGN_SAMPLES = 20000
DEFAULT_MAX_RESAMPLE = 100

_TOP_KEYS = ("name", "description", "robot", "designs", "design_samples", "design_seed", "scenarios", "simulation",
             "metrics", "chunk_size")
_DESIGN_KEYS = ("name", "controller", "options", "payload_range", "samples", "seed")
_SPACE_KEYS = ("samples", "seed", "invalid", "max_resample", "payload", "control_period", "scale", "perturbation",
               "noise")
_NOISE_KEYS = ("q", "qd", "qdd")
_NAME_RE = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]*$")


# ------------------------------------------------------------------------------------------------
# YAML (YAML 1.2 exponent floats such as 1e-3, duplicate keys are errors)
# ------------------------------------------------------------------------------------------------
_parse_yaml = parse_config_yaml


# ------------------------------------------------------------------------------------------------
# distributions and axes
# ------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Distribution:
    """One value of the scenario space: a constant, a random distribution or a grid axis.

    Attributes
    ----------
    kind : {'constant', 'uniform', 'normal', 'lognormal', 'choice', 'grid'}
        (``linspace`` is stored as ``grid`` with its values.)
    params : tuple of float
        constant: (value,); uniform: (lo, hi); normal: (mean, std); lognormal: (mu, sigma);
        choice / grid: the values.
    independent : bool
        One draw per joint (or per off-diagonal element of E) instead of one shared draw.
    """

    kind: str
    params: tuple[float, ...]
    independent: bool = False

    @property
    def is_grid(self) -> bool:
        return self.kind == "grid"

    @property
    def is_random(self) -> bool:
        return self.kind in ("uniform", "normal", "lognormal", "choice")

    def draw(self, rng: np.random.Generator, size: int) -> np.ndarray:
        """``size`` draws (float64, shape (size,)) from ``rng`` (random kinds only)."""
        p = self.params
        if self.kind == "uniform":
            return rng.uniform(p[0], p[1], size)
        if self.kind == "normal":
            return rng.normal(p[0], p[1], size)
        if self.kind == "lognormal":
            return rng.lognormal(p[0], p[1], size)
        if self.kind == "choice":
            return np.asarray(p, dtype=float)[rng.integers(0, len(p), size)]
        raise ValueError(f"draw: {self.kind} is not random")  # pragma: no cover - guarded by callers

    def to_dict(self) -> Any:
        if self.kind == "constant":
            return self.params[0]
        return {self.kind: list(self.params), "independent": self.independent}


@dataclass(frozen=True)
class Axis:
    """A named quantity of the scenario space (see :meth:`ScenarioSpace.axis_size` for its draw size).

    ``name`` is the column prefix in the results: ``payload``, ``control_period``,
    ``scale.<parameter>``, ``perturbation``, ``noise.q``, ``noise.qd``, ``noise.qdd``.
    ``domain`` is the physical range: ``nonneg`` (>= 0), ``positive`` (> 0) or ``real``.
    """

    name: str
    dist: Distribution
    domain: str

    @property
    def stream_key(self) -> int:
        """The axis's key in the random-stream derivation (CRC-32 of its name)."""
        return zlib.crc32(self.name.encode("utf-8"))

    def in_domain(self, values: np.ndarray) -> bool:
        v = np.asarray(values, dtype=float)
        if not np.isfinite(v).all():  # the array methods: np.all's dispatch costs more than these few values
            return False
        if self.domain == "positive":
            return bool((v > 0.0).all())
        if self.domain == "nonneg":
            return bool((v >= 0.0).all())
        return True


def stream(*words: int) -> np.random.Generator:
    """``numpy.random.default_rng(list(words))``: the random stream of a (seed, scenario id, key) triple.

    numpy's SeedSequence reads each Python int of a list as its 32-bit words (one word below 2**32), so when
    every word fits in 32 bits the same entropy goes in as one uint32 array: the same stream, without the
    per-int conversion (a generator in ~12 us instead of ~17 us; a campaign makes four per scenario)."""
    if all(0 <= w < 2**32 for w in words):
        return np.random.default_rng(np.array(words, dtype=np.uint32))
    return np.random.default_rng(list(words))


#: Stream key of the measurement-noise seed of a scenario (``Scenario.seed``).
NOISE_SEED_KEY = zlib.crc32(b"noise_seed")

_DOMAIN_TEXT = {"positive": "> 0", "nonneg": ">= 0", "real": "finite"}


@dataclass(frozen=True)
class ScenarioSpace:
    """The scenario space: axes, the number of random samples, the seed and the invalid-draw policy.

    Scenario ids run ``0 .. n_scenarios - 1`` with ``id = grid_point * samples + k`` (grid points in C
    order of the grid axes, in axis order). The draws of axis ``a`` for scenario ``s`` come from
    ``numpy.random.default_rng([seed, s, a.stream_key])``: deterministic per (seed, id, axis), independent
    of chunking and of the other axes (adding an axis does not change the draws of the others). The
    measurement-noise seed of scenario s comes the same way from the key :data:`NOISE_SEED_KEY`.

    Attributes
    ----------
    samples : int
        Random draws per grid point (>= 1).
    seed : int
    invalid : {'resample', 'reject'}
        What to do with a draw outside its axis's physical domain (negative mass or payload, a scale
        <= 0 that would make an inertia non-positive-definite, a negative noise level): draw again
        from the same stream (up to ``max_resample`` times, then reject) or reject the scenario (kept in
        the results with status ``"rejected"`` and no metrics).
    axes : tuple of Axis
        In canonical order (payload, control_period, scale.* in :data:`SCALE_PARAMETERS` order,
        perturbation, noise.q, noise.qd, noise.qdd).
    """

    samples: int
    seed: int
    invalid: str
    max_resample: int
    axes: tuple[Axis, ...]

    @property
    def grid_axes(self) -> tuple[Axis, ...]:
        return tuple(a for a in self.axes if a.dist.is_grid)

    @property
    def grid_shape(self) -> tuple[int, ...]:
        return tuple(len(a.dist.params) for a in self.grid_axes)

    @property
    def n_grid(self) -> int:
        return int(np.prod(self.grid_shape, dtype=np.int64)) if self.grid_axes else 1

    @property
    def n_scenarios(self) -> int:
        return self.n_grid * self.samples

    def axis(self, name: str) -> Axis | None:
        for a in self.axes:
            if a.name == name:
                return a
        return None

    @staticmethod
    def axis_size(axis: Axis, n: int) -> int:
        """Number of values one scenario draws for ``axis`` on an ``n``-joint robot."""
        if not axis.dist.independent:
            return 1
        if axis.name == "perturbation":
            return n * (n - 1)
        return n

    def draw(self, scenario_id: int, n: int) -> Draw:
        """The values of scenario ``scenario_id`` for an ``n``-joint robot.

        Raises
        ------
        ConfigError
            If the id is outside ``0 .. n_scenarios - 1``.
        """
        if not 0 <= scenario_id < self.n_scenarios:
            raise ConfigError(f"scenario id {scenario_id} outside 0 .. {self.n_scenarios - 1}")
        g = scenario_id // self.samples
        gpos = self._grid_position(g)
        values: dict[str, np.ndarray] = {}
        resampled = 0
        reason = ""
        for a in self.axes:
            v, tries, why = self._draw_axis(a, int(scenario_id), n, gpos)
            values[a.name] = v
            resampled += tries
            if why and not reason:
                reason = why
        noise_seed = int(stream(self.seed, int(scenario_id), NOISE_SEED_KEY).integers(0, 2**63))
        return Draw(scenario=int(scenario_id), grid_point=int(g), values=values, resampled=resampled,
                    valid=not reason, reason=reason, noise_seed=noise_seed)

    def _grid_position(self, grid_point: int) -> dict[str, int]:
        if not self.grid_axes:
            return {}
        gidx = np.unravel_index(int(grid_point), self.grid_shape)
        return {a.name: int(i) for a, i in zip(self.grid_axes, gidx)}

    def _draw_axis(self, a: Axis, scenario_id: int, n: int, gpos: dict[str, int]) -> tuple[np.ndarray, int, str]:
        """Values of axis ``a`` for one scenario, the number of redraws, and a rejection reason ("")."""
        size = self.axis_size(a, n)
        d = a.dist
        if d.kind == "constant":
            return np.full(size, d.params[0]), 0, ""
        if d.is_grid:
            return np.full(size, d.params[gpos[a.name]]), 0, ""
        rng = stream(self.seed, scenario_id, a.stream_key)
        v = d.draw(rng, size)
        tries = 0
        while not a.in_domain(v):
            if self.invalid == "reject" or tries >= self.max_resample:
                why = ("outside its physical range" if self.invalid == "reject" else
                       f"still outside its physical range after {self.max_resample} redraws")
                return v, tries, f"rejected: {a.name} = {np.round(v, 6).tolist()} {why} ({_DOMAIN_TEXT[a.domain]})"
            v = d.draw(rng, size)
            tries += 1
        return v, tries, ""

    def axis_value(self, name: str, scenario_id: int, n: int) -> np.ndarray:
        """The values of one axis for one scenario (as :meth:`draw` gives them, without the other axes)."""
        a = self.axis(name)
        if a is None:
            raise KeyError(name)
        v, _, _ = self._draw_axis(a, int(scenario_id), n, self._grid_position(int(scenario_id) // self.samples))
        return v

    def to_dict(self) -> dict:
        out: dict[str, Any] = {"samples": self.samples, "seed": self.seed, "invalid": self.invalid,
                               "max_resample": self.max_resample}
        for a in self.axes:
            out[a.name] = a.dist.to_dict()
        return out


@dataclass(frozen=True)
class Draw:
    """The drawn values of one scenario: ``values[axis.name]`` is a float array of the axis's size."""

    scenario: int
    grid_point: int
    values: dict
    resampled: int
    valid: bool
    reason: str
    noise_seed: int


# ------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class MetricSpec:
    """A kept metric: ``name`` as written in the campaign file (the column name), ``metric`` its
    :data:`~manipctl.results.metrics.METRIC_NAMES` entry (``"status"`` for the status)."""

    name: str
    metric: str


@dataclass(frozen=True)
class DesignEntry:
    """One design of a campaign (designed once, then simulated on every scenario).

    Attributes
    ----------
    name : str
        Label in the results (letters, digits, ``_ . -``), unique in the campaign.
    controller : str
    options : dict
        DesignOptions fields (validated), JSON-ready.
    payload_range : (float, float) or None
        Design payload range, kg (None: the robot file's).
    samples, seed : int
        Region samples and seed of the decomposition.
    """

    name: str
    controller: str
    options: dict
    payload_range: tuple[float, float] | None
    samples: int
    seed: int

    def design_options(self):
        """The :class:`~manipctl.design.DesignOptions` of this entry."""
        from manipctl.design.options import DesignOptions

        return DesignOptions(controller=self.controller, **_as_option_values(self.options))

    def decomposition_key(self) -> tuple:
        """Designs with the same key share one decomposition (it does not depend on the options)."""
        return (self.payload_range, self.samples, self.seed)

    def to_dict(self) -> dict:
        return {"name": self.name, "controller": self.controller, "options": dict(self.options),
                "payload_range": None if self.payload_range is None else list(self.payload_range),
                "samples": self.samples, "seed": self.seed}


def _as_option_values(options: dict) -> dict:
    return {k: (tuple(v) if isinstance(v, list) else v) for k, v in options.items()}


@dataclass(frozen=True)
class Campaign:
    """A validated campaign file (frozen).

    Attributes
    ----------
    name : str
    robot : Robot
        The loaded robot.
    robot_ref : str
        The ``robot`` field as given.
    designs : tuple of DesignEntry
    space : ScenarioSpace
    simulation : dict
        Scenario fields shared by every run.
    metrics : tuple of MetricSpec
    chunk_size : int
        Scenarios per chunk (one compiled batch, one task, one Parquet file).
    source : str
        The file path (or ``"<dict>"``).
    text : str
        The file's text ("" for a dict).
    """

    name: str
    description: str
    robot: Any
    robot_ref: str
    designs: tuple[DesignEntry, ...]
    space: ScenarioSpace
    simulation: dict
    metrics: tuple[MetricSpec, ...]
    chunk_size: int
    source: str = "<dict>"
    text: str = field(default="", compare=False)

    @property
    def n_scenarios(self) -> int:
        return self.space.n_scenarios

    @property
    def n_rows(self) -> int:
        """Rows of the result table: one per (design, scenario)."""
        return self.space.n_scenarios * len(self.designs)

    @property
    def joint_names(self) -> tuple[str, ...]:
        return tuple(self.robot.joint_names)

    def design(self, name: str) -> DesignEntry:
        for d in self.designs:
            if d.name == name:
                return d
        raise ConfigError(f"campaign has no design named {name!r} ({', '.join(d.name for d in self.designs)})")

    def to_dict(self) -> dict:
        """Canonical, JSON-ready description (the robot as its full description)."""
        from manipctl.description import robot_to_dict

        return {"name": self.name, "description": self.description, "robot": self.robot_ref,
                "robot_description": robot_to_dict(self.robot),
                "designs": [d.to_dict() for d in self.designs], "scenarios": self.space.to_dict(),
                "simulation": plain(self.simulation, nonfinite="keep"), "metrics": [m.name for m in self.metrics],
                "chunk_size": self.chunk_size}

    @property
    def sha256(self) -> str:
        """Hash of :meth:`to_dict` (what determines the results; comments and layout do not count)."""
        text = json.dumps(plain(self.to_dict(), nonfinite="keep"), sort_keys=True, separators=(",", ":"),
                          allow_nan=False)
        return hashlib.sha256(text.encode("utf-8")).hexdigest()

    def base_scenario(self):
        """The :class:`~manipctl.simulation.Scenario` of the ``simulation`` block."""
        from manipctl.simulation.scenario import Scenario

        return Scenario.from_dict(copy.deepcopy(self.simulation))



# ------------------------------------------------------------------------------------------------
# parsing
# ------------------------------------------------------------------------------------------------
_ABSENT = object()


def _is_number(v: Any) -> bool:
    return isinstance(v, numbers.Real) and not isinstance(v, bool) and math.isfinite(float(v))


def _int_field(pr, path, v, lo, default=None, hi=None):
    """An integer in [lo, hi] (hi None: no upper bound); ``_ABSENT`` gives ``default`` (an explicit null is an
    error)."""
    return default if v is _ABSENT else integer(v, path, pr, lo, hi, default)


def _parse_value(pr: Problems, path: str, v: Any, domain: str, *, per_joint: bool, default_independent: bool,
                 allow_random: bool = True) -> Distribution | None:
    dom = _DOMAIN_TEXT[domain]

    def check_fixed(x, where):
        ok = (domain == "real") or (domain == "positive" and x > 0) or (domain == "nonneg" and x >= 0)
        if not ok:
            pr.add(where, f"must be {dom} (physical range)", x)
        return ok

    if _is_number(v):
        return Distribution("constant", (float(v),)) if check_fixed(float(v), path) else None
    if not isinstance(v, dict):
        pr.add(path, f"must be a number or a distribution mapping ({', '.join(DISTRIBUTIONS)})", v)
        return None
    keys = [k for k in v if k != "independent"]
    extra = [k for k in keys if k not in DISTRIBUTIONS]
    if extra:
        pr.add(path, f"unknown distribution {', '.join(map(repr, extra))} (allowed: {', '.join(DISTRIBUTIONS)}, "
                     "and 'independent')")
        return None
    if len(keys) != 1:
        pr.add(path, f"needs exactly one distribution key ({', '.join(DISTRIBUTIONS)}) (got {keys or 'none'})")
        return None
    kind = keys[0]
    args = v[kind]
    where = f"{path}.{kind}"
    independent = boolean(v.get("independent", default_independent), f"{path}.independent", pr)
    if independent is None:
        return None
    if "independent" in v and not per_joint:
        pr.add(f"{path}.independent", "applies only to per-joint quantities (scale, noise, perturbation)")
        return None
    if not isinstance(args, list) or not all(_is_number(a) for a in args):
        pr.add(where, "must be a list of finite numbers", args)
        return None
    args = [float(a) for a in args]
    if kind in ("uniform", "normal", "lognormal"):
        if not allow_random:
            pr.add(where, "a random continuous draw is not allowed here (use a number, choice, grid or linspace)")
            return None
        if len(args) != 2:
            names = {"uniform": "[lo, hi]", "normal": "[mean, std]", "lognormal": "[mu, sigma]"}[kind]
            pr.add(where, f"expects {names} (got {len(args)} values)")
            return None
        a, b = args
        if kind == "uniform":
            if not a < b:
                pr.add(where, f"needs lo < hi (got [{a}, {b}])")
                return None
            if (domain == "positive" and b <= 0) or (domain == "nonneg" and b < 0):
                pr.add(where, f"support [{a}, {b}] lies outside the physical range ({dom})")
                return None
        elif not b > 0:
            pr.add(where, f"the second parameter (spread) must be > 0 (got {b})")
            return None
        return Distribution(kind, (a, b), independent)
    if kind == "linspace":
        if len(args) != 3 or not float(args[2]).is_integer() or args[2] < 1:
            pr.add(where, "expects [lo, hi, n] with an integer n >= 1", v[kind])
            return None
        if args[2] > MAX_GRID_POINTS:
            pr.add(where, f"n must be <= {MAX_GRID_POINTS} grid points", v[kind][2])
            return None
        vals = np.linspace(args[0], args[1], int(args[2])).tolist()
        kind = "grid"
    else:
        vals = args
        if not vals:
            pr.add(where, "must not be empty")
            return None
        if len(vals) > MAX_GRID_POINTS:
            pr.add(where, f"must list at most {MAX_GRID_POINTS} values (got {len(vals)})")
            return None
    if kind == "grid" and "independent" in v and independent:
        pr.add(f"{path}.independent", "a grid axis is one value shared by all joints")
        return None
    if not all(check_fixed(x, where) for x in vals):
        return None
    return Distribution(kind, tuple(vals), independent if kind == "choice" else False)


def _parse_space(pr: Problems, data: Any, simulation: dict) -> ScenarioSpace | None:
    if not isinstance(data, dict):
        pr.add("scenarios", "must be a mapping", data)
        return None
    unknown(data, _SPACE_KEYS, "scenarios", pr)
    samples = _int_field(pr, "scenarios.samples", data.get("samples", _ABSENT), 1, None, hi=MAX_CAMPAIGN_SCENARIOS)
    seed = _int_field(pr, "scenarios.seed", data.get("seed", _ABSENT), 0, 0)
    if seed is not None and seed >= 2**63:
        pr.add("scenarios.seed", "must be < 2^63")
    max_resample = _int_field(pr, "scenarios.max_resample", data.get("max_resample", _ABSENT), 0, DEFAULT_MAX_RESAMPLE)
    invalid = data.get("invalid", "resample")
    if invalid not in ("resample", "reject"):
        pr.add("scenarios.invalid", "must be 'resample' or 'reject'", invalid)
    axes: list[Axis] = []

    def add(name, value, domain, *, per_joint, default_independent=False, allow_random=True):
        d = _parse_value(pr, f"scenarios.{name}", value, domain, per_joint=per_joint,
                         default_independent=default_independent, allow_random=allow_random)
        if d is not None:
            axes.append(Axis(name, d, domain))

    if "payload" in data:
        add("payload", data["payload"], "nonneg", per_joint=False)
    if "control_period" in data:
        add("control_period", data["control_period"], "positive", per_joint=False, allow_random=False)
    scale = data.get("scale")
    if scale is not None:
        if not isinstance(scale, dict) or not scale:
            pr.add("scenarios.scale", "must be a non-empty mapping of parameter: value", scale)
        else:
            for k in scale:
                if k not in SCALE_PARAMETERS:
                    pr.add(f"scenarios.scale.{k}", f"unknown parameter (allowed: {', '.join(SCALE_PARAMETERS)})")
            for k in SCALE_PARAMETERS:
                if k in scale:
                    add(f"scale.{k}", scale[k], "positive", per_joint=True, default_independent=True)
    if "perturbation" in data:
        add("perturbation", data["perturbation"], "nonneg", per_joint=True, default_independent=False)
    noise = data.get("noise")
    if noise is not None:
        if not isinstance(noise, dict) or not noise:
            pr.add("scenarios.noise", f"must be a mapping with keys among {', '.join(_NOISE_KEYS)}", noise)
        else:
            unknown(noise, _NOISE_KEYS, "scenarios.noise", pr)
            for k in _NOISE_KEYS:
                if k in noise:
                    add(f"noise.{k}", noise[k], "nonneg", per_joint=True, default_independent=True)
    clash = {"payload": "payload", "control_period": "control_period", "perturbation": "perturbation",
             "noise.q": "noise_q", "noise.qd": "noise_qd", "noise.qdd": "noise_qdd"}
    for a in axes:
        if a.name in clash and clash[a.name] in simulation:
            pr.add(f"simulation.{clash[a.name]}", f"also given as scenarios.{a.name}: give it in one place only")
    has_grid = any(a.dist.is_grid for a in axes)
    has_random = any(a.dist.is_random for a in axes)
    if "samples" not in data:
        if has_random or not has_grid:
            pr.add("scenarios.samples", "required (the number of random draws"
                   + (" per grid point)" if has_grid else ")"))
            return None
        samples = 1  # a pure grid: one scenario per grid point
    if samples is None or seed is None or max_resample is None or invalid not in ("resample", "reject"):
        return None
    n_grid = 1
    for a in axes:
        if a.dist.is_grid:
            n_grid *= len(a.dist.params)
    if n_grid * samples > MAX_CAMPAIGN_SCENARIOS:
        pr.add("scenarios", f"{n_grid} grid points x {samples} samples = {n_grid * samples} scenarios; at most "
                            f"{MAX_CAMPAIGN_SCENARIOS} are allowed")
        return None
    return ScenarioSpace(samples=samples, seed=seed, invalid=invalid, max_resample=max_resample, axes=tuple(axes))


def _parse_simulation(pr: Problems, data: Any) -> dict | None:
    if data is None:
        return {}
    if not isinstance(data, dict):
        pr.add("simulation", "must be a mapping", data)
        return None
    unknown(data, SIMULATION_FIELDS, "simulation", pr)
    sim = {k: v for k, v in data.items() if k in SIMULATION_FIELDS}
    from manipctl.simulation.scenario import Scenario

    try:
        Scenario.from_dict(copy.deepcopy(sim))
    except ScenarioFieldError as exc:
        pr.add(f"simulation.{exc.field}", exc.rule)
        return None
    except ConfigError as exc:
        for text in str(exc).splitlines():
            pr.add("simulation", text)
        return None
    except (TypeError, ValueError) as exc:
        pr.add("simulation", str(exc))
        return None
    return sim


def _parse_metrics(pr: Problems, data: Any) -> tuple[MetricSpec, ...] | None:
    from manipctl.results.metrics import METRIC_NAMES

    if data is None:
        data = list(DEFAULT_METRICS)
    if not isinstance(data, list) or not data:
        pr.add("metrics", "must be a non-empty list of metric names", data)
        return None
    allowed = list(METRIC_NAMES) + list(METRIC_ALIASES) + ["status"]
    out: list[MetricSpec] = []
    seen: dict[str, str] = {}
    for j, m in enumerate(data):
        if not isinstance(m, str) or m not in allowed:
            pr.add(f"metrics[{j}]", f"unknown metric {show(m)} (allowed: {', '.join(allowed)})")
            continue
        canon = METRIC_ALIASES.get(m, m)
        if canon in seen:
            pr.add(f"metrics[{j}]", f"{m!r} repeats {seen[canon]!r}")
            continue
        seen[canon] = m
        out.append(MetricSpec(name=m, metric=canon))
    if "status" not in seen:
        out.append(MetricSpec(name="status", metric="status"))  # the status is always kept
    return tuple(out)


def _parse_designs(pr: Problems, data: Any, default_samples: int, default_seed: int,
                   simulation: dict) -> tuple[DesignEntry, ...] | None:
    from manipctl.design.options import CONTROLLERS, DesignOptions

    if not isinstance(data, list) or not data:
        pr.add("designs", "must be a non-empty list of designs", data)
        return None
    option_fields = [f.name for f in fields(DesignOptions) if f.name not in ("controller", "extra")]
    out: list[DesignEntry] = []
    names: set[str] = set()
    for j, d in enumerate(data):
        p = f"designs[{j}]"
        if not isinstance(d, dict):
            pr.add(p, "must be a mapping with name and controller", d)
            continue
        n0 = len(pr)
        unknown(d, _DESIGN_KEYS, p, pr)
        name = d.get("name")
        if not isinstance(name, str) or not _NAME_RE.match(name):
            pr.add(f"{p}.name", f"required: letters, digits, '_', '.', '-' (got {show(name)})")
        elif name in names:
            pr.add(f"{p}.name", f"duplicate design name {name!r}")
        else:
            names.add(name)
        controller = d.get("controller")
        if controller not in CONTROLLERS:
            pr.add(f"{p}.controller", f"must be one of {', '.join(CONTROLLERS)}", controller)
        options = d.get("options", {}) or {}
        if not isinstance(options, dict):
            pr.add(f"{p}.options", "must be a mapping of design options", options)
            options = {}
        for k in options:
            if k not in option_fields:
                pr.add(f"{p}.options.{k}", f"unknown design option (allowed: {', '.join(option_fields)})")
        options = {k: v for k, v in options.items() if k in option_fields}
        if "control_period_s" not in options and "control_period" in simulation:
            options["control_period_s"] = float(simulation["control_period"])
        pr_range = d.get("payload_range")
        payload_range = None
        if pr_range is not None:
            if (not isinstance(pr_range, list) or len(pr_range) != 2 or not all(_is_number(x) for x in pr_range)
                    or not 0 <= pr_range[0] <= pr_range[1]):
                pr.add(f"{p}.payload_range", "must be [lo, hi] kg with 0 <= lo <= hi", pr_range)
            else:
                payload_range = (float(pr_range[0]), float(pr_range[1]))
        samples = _int_field(pr, f"{p}.samples", d.get("samples", _ABSENT), 100, default_samples,
                             hi=MAX_REGION_SAMPLES)
        seed = _int_field(pr, f"{p}.seed", d.get("seed", _ABSENT), 0, default_seed)
        if len(pr) > n0:
            continue
        try:
            opts = DesignOptions(controller=controller, **_as_option_values(options))
        except ConfigError as exc:
            for line in str(exc).splitlines():
                pr.add(f"{p}.options", line)
            continue
        except TypeError as exc:
            pr.add(f"{p}.options", str(exc))
            continue
        clean = {k: v for k, v in opts.to_dict().items() if k in options}
        out.append(DesignEntry(name=name, controller=controller, options=plain(clean, nonfinite="keep"),
                               payload_range=payload_range, samples=samples, seed=seed))
    return tuple(out)


def campaign_from_dict(data: Any, source: str = "<dict>", base_dir: str | Path | None = None,
                       text: str = "", robot=None) -> Campaign:
    """Validate a campaign mapping (as read from YAML) into a :class:`Campaign`.

    Parameters
    ----------
    data : dict
    source : str
        Named in the error messages.
    base_dir : path, optional
        Directory a relative robot path is resolved against (default: the working directory).
    text : str
        The file's text (kept in the manifest).
    robot : Robot, optional
        Use this robot instead of loading the ``robot`` field (re-reading a campaign from its manifest).

    Raises
    ------
    ConfigError
        One line per problem, each naming the field (``robot``, ``designs[1].controller``,
        ``scenarios.scale.link.mass.uniform``, ``metrics[2]``, ...).
    """
    pr = Problems()
    if not isinstance(data, dict):
        pr.add("campaign", "must be a mapping", data)
        pr.raise_for(source)
    unknown(data, _TOP_KEYS, "", pr)
    for req in ("robot", "designs", "scenarios"):
        if req not in data:
            pr.add(req, "required field is missing")
    name = data.get("name", Path(source).stem if source != "<dict>" else "campaign")
    if not isinstance(name, str):
        pr.add("name", "must be a string", name)
    description = data.get("description", "")
    if not isinstance(description, str):
        pr.add("description", "must be a string", description)
    robot_ref = data.get("robot")
    if robot is None and "robot" in data:
        if not isinstance(robot_ref, str) or not robot_ref:
            pr.add("robot", "must be a catalog name or a path", robot_ref)
        else:
            robot = _load_robot(pr, robot_ref, base_dir)
    design_samples = _int_field(pr, "design_samples", data.get("design_samples", _ABSENT), 100, DEFAULT_DESIGN_SAMPLES,
                                hi=MAX_REGION_SAMPLES)
    design_seed = _int_field(pr, "design_seed", data.get("design_seed", _ABSENT), 0, 0)
    chunk_size = _int_field(pr, "chunk_size", data.get("chunk_size", _ABSENT), 1, DEFAULT_CHUNK_SIZE)
    simulation = _parse_simulation(pr, data.get("simulation"))
    sim_for_checks = simulation if simulation is not None else {}
    space = _parse_space(pr, data["scenarios"], sim_for_checks) if "scenarios" in data else None
    metrics = _parse_metrics(pr, data.get("metrics"))
    designs = None
    if "designs" in data:
        designs = _parse_designs(pr, data["designs"], design_samples or DEFAULT_DESIGN_SAMPLES,
                                 design_seed or 0, sim_for_checks)
    if space is not None and simulation is not None:
        _check_periods(pr, space, simulation)
    pr.raise_for(source)
    return Campaign(name=name, description=description, robot=robot, robot_ref=robot_ref, designs=designs,
                    space=space, simulation=simulation, metrics=metrics, chunk_size=chunk_size, source=source,
                    text=text)


def _check_periods(pr: Problems, space: ScenarioSpace, simulation: dict) -> None:
    """Every control period of the space must fit the simulation's step and duration."""
    ax = space.axis("control_period")
    if ax is None:
        return
    from manipctl.simulation.scenario import Scenario

    for v in ax.dist.params:
        try:
            Scenario.from_dict(dict(copy.deepcopy(simulation), control_period=v))
        except ConfigError as exc:
            pr.add("scenarios.control_period", f"value {v}: {str(exc).splitlines()[0]}")


def _load_robot(pr: Problems, ref: str, base_dir):
    from manipctl.description import load_robot

    target: Any = ref
    looks_like_path = "/" in ref or "\\" in ref or ref.endswith((".yaml", ".yml"))
    if looks_like_path and base_dir is not None and not Path(ref).is_absolute():
        target = Path(base_dir) / ref
    try:
        return load_robot(target)
    except RobotFileError as exc:
        for p in exc.problems:
            pr.add("robot", p)
    except (OSError, TypeError, ValueError) as exc:
        pr.add("robot", str(exc))
    return None


def parse_campaign_text(text: str, source: str = "<text>", base_dir: str | Path | None = None, robot=None) -> Campaign:
    """Validate a campaign given as YAML text (see :func:`campaign_from_dict`)."""
    return campaign_from_dict(_parse_yaml(text, source), source=source, base_dir=base_dir, text=text, robot=robot)


def load_campaign(path: str | Path) -> Campaign:
    """Read and validate a campaign YAML file.

    Raises
    ------
    ConfigError
        If the file is missing, not YAML, or any field is invalid (all problems listed, one per line).
    """
    path = Path(path)
    source = str(path)
    from manipctl.yamlio import InputFileError, read_input_text

    try:
        text = read_input_text(path)
    except InputFileError as exc:
        reason = "campaign file not found" if exc.reason == "file not found" else exc.reason
        raise ConfigError(f"{source}: {reason}") from None
    return parse_campaign_text(text, source=source, base_dir=path.resolve().parent)
