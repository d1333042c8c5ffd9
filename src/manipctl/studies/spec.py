"""Study files: a strict YAML schema for a case study, parsed into a frozen :class:`Study`.

A study is a robot, a trajectory, a set of *cases* (a controller with its options, the loads it is
tested at and at most one varied parameter), the figures to draw, the claims to decide and
optional tables. The 17 case studies of the thesis (methods §9.2) ship as package data
(``manipctl/studies/thesis/*.yaml``, see :func:`thesis_study_files`); docs/reproduce.md is the
full reference of the format. In short::

    id: 4
    name: local_load
    title: Local controller under payload change
    thesis: {section: "4.5.3.1", figures: "4.12-4.19"}
    robot: puma3                      # catalog name or path (relative to this file)
    payload_range: [0, 20]            # design range, kg (default: the robot file's)
    horizon: 3.0                      # s
    step: 1.0e-4                      # RK4 base step, s
    control_period: 1.0e-3            # s
    scenario: {voltage_limit: 40}     # Scenario fields shared by every run
    quick: {loads: [0, 20], step: 2.0e-4}
    cases:
      linear: {controller: linear, loads: [0, 10, 20], label: linear baseline}
      local:  {controller: local, preset: documented, loads: [0, 10, 20]}
      eps:    {controller: local, preset: documented, options: {boundary_layer: constant},
               loads: [20], vary: {eps_scale: [1, 0.1, 0.01]}}
    figures:
      - {file: fig4_13_local_error_joint1, thesis: "4.13", kind: timeseries, variable: e_q,
         select: {case: local}, joints: [waist]}
    claims:
      - id: 4a
        text: the local law keeps the error at or below 0.1 x the linear baseline's
        source: manipctl behaviour target
        expect: holds
        rule: {type: ratio, num: {case: local}, den: {case: linear}, value: max_e_q, op: "<=", threshold: 0.1}

Every problem is reported at once as a :class:`~manipctl.errors.ConfigError`, one line per problem,
naming the file and the field path (``cases.local.options.bounds: must be one of ...``).
"""

from __future__ import annotations

import importlib.resources
import math
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, fields, replace
from pathlib import Path
from typing import Any


from manipctl.checks import Problems, boolean, number, string, unknown
from manipctl.errors import ConfigError, ScenarioFieldError
from manipctl.limits import MAX_DURATION_S, MAX_PAYLOAD_KG
from manipctl.yamlio import parse_config_yaml
from manipctl.studies.presets import OPTION_PRESETS, PERTURBATION_PRESETS
from manipctl.studies.rules import Rule, Selection, parse_rule, parse_selection, rename_cases, rule_selections

__all__ = [
    "CASE_KINDS",
    "FIGURE_KINDS",
    "FIGURE_VARIABLES",
    "TRAJECTORY_METRICS",
    "Case",
    "Claim",
    "FigureSpec",
    "QuickSettings",
    "Study",
    "TableColumn",
    "TableSpec",
    "load_study",
    "load_thesis_studies",
    "study_from_dict",
    "thesis_study_files",
]

CASE_KINDS = ("simulation", "design", "trajectory")
FIGURE_KINDS = ("timeseries", "response", "trajectory", "trend", "bar", "eta_ratio", "envelope")
#: Time-series variables a figure can plot (SimResult dataset names; ``q``/``qd``/``qdd`` with the desired
#: motion for ``response`` figures, ``q_d``/``qd_d``/``qdd_d`` for ``trajectory`` figures).
FIGURE_VARIABLES = ("e_q", "e_qd", "e_qdd", "u", "q", "qd", "qdd", "i_a", "coord", "q_d", "qd_d", "qdd_d")
#: Metrics of a ``trajectory`` case (per joint): peaks of the desired velocity, acceleration and jerk
#: (rad/s, rad/s^2, rad/s^3); ``continuity_x`` = max |x(t+h) - x(t)| / (h max |dx/dt|) on a grid of
#: step h (<= 1 for a continuous x, huge across a jump); ``final_qd``/``final_qdd`` = |qd|, |qdd| at the
#: end of the horizon; ``travel`` = |q(end) - q(0)| (rad).
TRAJECTORY_METRICS = ("peak_qd", "peak_qdd", "peak_qddd", "continuity_q", "continuity_qd", "continuity_qdd",
                      "final_qd", "final_qdd", "travel")

_THESIS_PACKAGE = "manipctl.studies"
_THESIS_DIR = "thesis"
_BEYOND_DIR = "beyond"
_NAME_RE = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]*$")
_FILE_RE = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]*$")

_TOP_KEYS = ("id", "name", "title", "thesis", "summary", "notes", "robot", "payload_range", "trajectory",
             "horizon", "step", "control_period", "scenario", "quick", "cases", "figures", "claims", "tables")
_CASE_KEYS = ("kind", "controller", "label", "preset", "options", "robot", "payload_range", "loads", "vary",
              "scenario", "quick", "note", "certify")
_CERTIFY_KEYS = ("certificate", "bounds_method", "quick_bounds_method", "margins", "control_period", "form",
                 "envelope")
_FIG_KEYS = ("file", "thesis", "kind", "variable", "select", "joints", "title", "caption", "x", "metrics",
             "log_x", "log_y", "quick")
_CLAIM_KEYS = ("id", "text", "source", "expect", "rule", "note", "ideal")
#: Scenario fields of realistic sensing: an ideal-sensing twin case drops them (docs/reproduce.md, "Ideal lines").
_SENSING_FIELDS = ("sensing", "encoder_counts", "encoder_side", "observer", "observer_cutoff", "observer_jerk",
                   "current_sensing", "current_resolution", "observer_current_bias")
#: Suffixes of an ideal line: its twin cases' names and its claim's id.
IDEAL_CASE_SUFFIX = "_ideal"
IDEAL_CLAIM_SUFFIX = "-ideal"
_TABLE_KEYS = ("name", "title", "rows", "columns", "note")
_COLUMN_KEYS = ("label", "select", "values")
_EXPECT = ("holds", "fails", "none")
#: Scenario fields a study or case may set (payload comes from ``loads``, duration from ``horizon``).
_SCENARIO_EXCLUDE = ("payload", "duration", "name", "step", "control_period")


# ------------------------------------------------------------------------------------------------
# YAML with YAML 1.2 exponent floats and duplicate-key detection
# ------------------------------------------------------------------------------------------------
_parse_yaml = parse_config_yaml


# ------------------------------------------------------------------------------------------------
# frozen study
# ------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class QuickSettings:
    """Overrides of the quick mode: ``loads`` (kept where a case lists them; None: all), ``step`` and
    ``horizon`` (None: the full mode's)."""

    loads: tuple[float, ...] | None = None
    step: float | None = None
    horizon: float | None = None


@dataclass(frozen=True)
class Case:
    """One controller configuration of a study, tested at ``loads`` and over its ``vary`` values.

    ``kind`` is ``simulation`` (design + runs), ``design`` (the design and its certificate only, no
    runs) or ``trajectory`` (the desired motion only). ``options`` are
    :class:`~manipctl.design.options.DesignOptions` fields on top of ``preset``; ``scenario`` are
    :class:`~manipctl.simulation.Scenario` fields on top of the study's. ``vary`` is ``(key, values)``:
    a DesignOptions field, ``eps_scale`` (a factor on the case's eps) or a Scenario field
    (``perturbation`` takes S0..S4, a number or an N x N matrix).
    """

    name: str
    kind: str
    controller: str | None
    label: str
    preset: str | None
    options: Mapping[str, Any]
    robot: str | None
    payload_range: tuple[float, float] | None
    loads: tuple[float, ...]
    vary: tuple[str, tuple[Any, ...]] | None
    scenario: Mapping[str, Any]
    quick: bool = True
    note: str = ""
    certify: Mapping[str, Any] | None = None

    @property
    def vary_key(self) -> str | None:
        return None if self.vary is None else self.vary[0]

    @property
    def vary_target(self) -> str | None:
        """``design`` or ``scenario``: what the varied parameter changes."""
        if self.vary is None:
            return None
        return "scenario" if self.vary[0] in _scenario_fields() else "design"


@dataclass(frozen=True)
class FigureSpec:
    """One figure (one PNG named ``file`` + ``.png``), drawn from the records ``select`` picks."""

    file: str
    thesis: str | None
    kind: str
    variable: str | None
    select: Selection
    joints: tuple[str, ...] | None
    title: str | None
    caption: str | None
    x: str | None = None
    metrics: tuple[str, ...] = ()
    log_x: bool = False
    log_y: bool = False
    quick: bool = True


@dataclass(frozen=True)
class Claim:
    """A claim of the thesis (or a manipctl behaviour target) and the rule that decides it.

    ``expect`` is what the manipctl behaviour targets or the reference values of an independent prototype
    (docs/methods.md §13) expect: ``holds``, ``fails`` or ``none`` (no stated expectation: the verdict is new information).
    ``ideal`` (the same choices, or None) asks for the claim's *ideal line*: the same rule decided again on
    ideal-sensing twins of the cases it selects, with that expectation; the parser adds it as its own claim,
    whose ``ideal_of`` is this claim's id.
    """

    id: str
    text: str
    source: str
    expect: str
    rule: Rule
    note: str = ""
    ideal: str | None = None
    ideal_of: str | None = None


@dataclass(frozen=True)
class TableColumn:
    label: str
    select: Selection
    values: tuple[str, ...]


@dataclass(frozen=True)
class TableSpec:
    """A table: one row per value of the parameter ``rows``, columns of selected records' values."""

    name: str
    title: str
    rows: str
    columns: tuple[TableColumn, ...]
    note: str = ""


@dataclass(frozen=True)
class Study:
    """A validated, frozen case study (see the module docstring; times in s, masses in kg)."""

    id: int
    name: str
    title: str
    section: str
    figure_numbers: str
    summary: str
    notes: tuple[str, ...]
    robot: str
    payload_range: tuple[float, float] | None
    trajectory: Mapping[str, Any] | None
    horizon: float
    step: float
    control_period: float
    scenario: Mapping[str, Any]
    quick: QuickSettings
    cases: tuple[Case, ...]
    figures: tuple[FigureSpec, ...]
    claims: tuple[Claim, ...]
    tables: tuple[TableSpec, ...] = ()
    source: str = "<dict>"
    base_dir: str | None = None

    @property
    def slug(self) -> str:
        """``s04_local_load``: the study's file-safe identifier."""
        return f"s{self.id:02d}_{self.name}"

    def case(self, name: str) -> Case:
        for c in self.cases:
            if c.name == name:
                return c
        raise KeyError(name)


# ------------------------------------------------------------------------------------------------
# parsing
# ------------------------------------------------------------------------------------------------
def _scenario_fields() -> tuple[str, ...]:
    from manipctl.simulation.scenario import Scenario

    return tuple(f.name for f in fields(Scenario) if f.name not in _SCENARIO_EXCLUDE)


def _design_fields() -> tuple[str, ...]:
    from manipctl.design.options import DesignOptions

    return tuple(f.name for f in fields(DesignOptions) if f.name not in ("controller", "extra"))


def _value_names() -> tuple[str, ...]:
    from manipctl.results.effort import EFFORT_NAMES
    from manipctl.results.metrics import METRIC_NAMES
    from manipctl.results.pickup import PICKUP_NAMES

    return tuple(METRIC_NAMES) + TRAJECTORY_METRICS + EFFORT_NAMES + PICKUP_NAMES


def _payload_range(v: Any, path: str, problems: list[str]) -> tuple[float, float] | None:
    if v is None:
        return None
    if not isinstance(v, list) or len(v) != 2:
        problems.append(f"{path}: must be [lo, hi] in kg (got {v!r})")
        return None
    lo, hi = (number(x, f"{path}[{k}]", problems, nonneg=True) for k, x in enumerate(v))
    if lo is None or hi is None:
        return None
    if lo > hi:
        problems.append(f"{path}: needs lo <= hi (got {v!r})")
    return (lo, hi)


def _check_options(opts: Mapping[str, Any], controller: str, path: str, problems: list[str]) -> None:
    """Validate DesignOptions fields by building the options (ConfigError message names the field)."""
    from manipctl.design.options import DesignOptions

    allowed = _design_fields()
    clean = {}
    for key, val in opts.items():
        if key not in allowed:
            problems.append(f"{path}.{key}: unknown design option (allowed: {', '.join(allowed)})")
            continue
        clean[key] = tuple(val) if isinstance(val, list) else val
    try:
        DesignOptions(controller=controller, **clean)
    except ConfigError as exc:
        problems.append(f"{path}: {exc}")
    except (TypeError, ValueError) as exc:
        problems.append(f"{path}: {exc}")


def _check_scenario(sc: Mapping[str, Any], path: str, problems: list[str]) -> None:
    from manipctl.simulation.scenario import Scenario

    allowed = _scenario_fields()
    clean = {}
    for key, val in sc.items():
        if key not in allowed:
            problems.append(f"{path}.{key}: unknown scenario field (allowed: {', '.join(allowed)})")
            continue
        if key == "perturbation" and isinstance(val, str):
            if val.upper() not in PERTURBATION_PRESETS:
                problems.append(f"{path}.perturbation: unknown preset {val!r} (one of {', '.join(PERTURBATION_PRESETS)})")
            continue
        clean[key] = val
    try:
        Scenario.from_dict(clean)
    except ScenarioFieldError as exc:
        problems.append(f"{path}.{exc.field}: {exc.rule}")
    except ConfigError as exc:
        problems.append(f"{path}: {exc}")


def _parse_case(name: str, data: Any, study_scenario: Mapping, path: str, problems: list[str]) -> Case | None:
    from manipctl.design.options import CONTROLLERS

    if not _NAME_RE.match(name):
        problems.append(f"{path}: case names use letters, digits, '_', '-', '.' only (got {name!r})")
    if not isinstance(data, Mapping):
        problems.append(f"{path}: must be a mapping (got {data!r})")
        return None
    unknown(data, _CASE_KEYS, path, problems)
    kind = data.get("kind", "simulation")
    if kind not in CASE_KINDS:
        problems.append(f"{path}.kind: must be one of {', '.join(CASE_KINDS)} (got {kind!r})")
        kind = "simulation"
    controller = data.get("controller")
    if kind == "trajectory":
        if controller is not None:
            problems.append(f"{path}.controller: a trajectory case has no controller")
        controller = None
    elif controller not in CONTROLLERS:
        problems.append(f"{path}.controller: must be one of {', '.join(CONTROLLERS)} (got {controller!r})")
        controller = "linear"
    preset = data.get("preset")
    if preset is not None and preset not in OPTION_PRESETS:
        problems.append(f"{path}.preset: must be one of {', '.join(OPTION_PRESETS)} (got {preset!r})")
        preset = None
    options = data.get("options", {}) or {}
    if not isinstance(options, Mapping):
        problems.append(f"{path}.options: must be a mapping of design options (got {options!r})")
        options = {}
    merged = dict(OPTION_PRESETS.get(preset, {}))
    merged.update(options)
    if controller is not None:
        _check_options(merged, controller, f"{path}.options", problems)
    label = data.get("label")
    if label is None:
        label = name if controller is None else (controller + (f" ({preset})" if preset else ""))
    label = string(label, f"{path}.label", problems)
    robot = data.get("robot")
    if robot is not None:
        robot = string(robot, f"{path}.robot", problems)
    pr = _payload_range(data.get("payload_range"), f"{path}.payload_range", problems)
    loads_raw = data.get("loads", [0.0] if kind != "simulation" else None)
    loads: tuple[float, ...] = ()
    if loads_raw is None:
        problems.append(f"{path}.loads: missing (the true payloads of the runs, kg)")
    elif not isinstance(loads_raw, list) or not loads_raw:
        problems.append(f"{path}.loads: must be a non-empty list of payloads in kg (got {loads_raw!r})")
    else:
        loads = tuple(x for x in (number(v, f"{path}.loads[{k}]", problems, nonneg=True, hi=MAX_PAYLOAD_KG)
                                  for k, v in enumerate(loads_raw)) if x is not None)
        if len(set(loads)) != len(loads):
            problems.append(f"{path}.loads: values must be distinct (got {loads_raw!r})")
    scen = data.get("scenario", {}) or {}
    if not isinstance(scen, Mapping):
        problems.append(f"{path}.scenario: must be a mapping of scenario fields (got {scen!r})")
        scen = {}
    _check_scenario(dict(study_scenario) | dict(scen), f"{path}.scenario", problems)
    vary = None
    v = data.get("vary")
    if v is not None:
        if not isinstance(v, Mapping) or len(v) != 1:
            problems.append(f"{path}.vary: must be a mapping with exactly one parameter: {{NAME: [values]}} (got {v!r})")
        else:
            key, vals = next(iter(v.items()))
            design_keys = _design_fields() + ("eps_scale",)
            scen_keys = _scenario_fields()
            if kind == "trajectory":
                problems.append(f"{path}.vary: a trajectory case cannot vary a parameter")
            elif key not in design_keys and key not in scen_keys:
                problems.append(f"{path}.vary.{key}: unknown parameter (a design option: "
                                f"{', '.join(design_keys)}; or a scenario field: {', '.join(scen_keys)})")
            elif not isinstance(vals, list) or not vals:
                problems.append(f"{path}.vary.{key}: must be a non-empty list of values (got {vals!r})")
            else:
                for k, val in enumerate(vals):
                    p = f"{path}.vary.{key}[{k}]"
                    if key == "eps_scale":
                        number(val, p, problems, positive=True)
                    elif key in design_keys and controller is not None:
                        o = dict(merged)
                        o[key] = val
                        _check_options(o, controller, p, problems)
                    elif key in scen_keys:
                        _check_scenario(dict(study_scenario) | dict(scen) | {key: val}, p, problems)
                vary = (key, tuple(_freeze(x) for x in vals))
                if len(set(map(repr, vary[1]))) != len(vary[1]):
                    problems.append(f"{path}.vary.{key}: values must be distinct")
    quick = boolean(data.get("quick", True), f"{path}.quick", problems, default=True)
    certify = _parse_certify(data.get("certify"), controller, f"{path}.certify", problems)
    return Case(name=name, kind=kind, controller=controller, label=label, preset=preset, options=merged,
                robot=robot, payload_range=pr, loads=loads, vary=vary, scenario=dict(scen), quick=quick,
                note=string(data.get("note"), f"{path}.note", problems, required=False), certify=certify)


def _parse_certify(data: Any, controller: str | None, path: str, problems: list[str]) -> dict | None:
    """The optional ``certify`` mapping of a case: the LMI certificate of its design (see docs/reproduce.md)."""
    if data is None:
        return None
    from manipctl.design.certify import BOUNDS_METHODS, CERTIFIABLE, LMI_FORMS

    if not isinstance(data, Mapping):
        problems.append(f"{path}: must be a mapping {{certificate, bounds_method, quick_bounds_method}} (got {data!r})")
        return None
    unknown(data, _CERTIFY_KEYS, path, problems)
    out = {"certificate": data.get("certificate", "lmi"), "bounds_method": data.get("bounds_method", "interval")}
    out["quick_bounds_method"] = data.get("quick_bounds_method", out["bounds_method"])
    if out["certificate"] != "lmi":
        problems.append(f"{path}.certificate: must be 'lmi' (the design's own certificate is always there; "
                        f"got {out['certificate']!r})")
    for k in ("bounds_method", "quick_bounds_method"):
        if out[k] not in BOUNDS_METHODS:
            problems.append(f"{path}.{k}: must be one of {', '.join(BOUNDS_METHODS)} (got {out[k]!r})")
    m = data.get("margins")
    if m is not None:
        if not (isinstance(m, list) and len(m) == 3 and all(isinstance(v, (int, float)) and not isinstance(v, bool)
                                                             and 0 < v < 1e6 for v in m)):
            problems.append(f"{path}.margins: three error margins > 0 (q rad, qd rad/s, qdd rad/s^2) (got {m!r})")
        else:
            out["margins"] = [float(v) for v in m]
    form = data.get("form", "region")
    if form not in LMI_FORMS:
        problems.append(f"{path}.form: must be one of {', '.join(LMI_FORMS)} (got {form!r})")
    elif form == "tube":
        out["form"] = "tube"
        cp0 = data.get("control_period")
        if cp0 == 0 and "interval" in (out["bounds_method"], out["quick_bounds_method"]):
            problems.append(f"{path}.control_period: the interval tube encloses the digital controller's held "
                            "feed-forward; a continuous-time tube certificate needs sampled bounds (got 0)")
    cp_ = data.get("control_period")
    if cp_ is not None:
        if not (isinstance(cp_, (int, float)) and not isinstance(cp_, bool) and 0 <= cp_ <= 1.0):
            problems.append(f"{path}.control_period: 0 (continuous-time certificate) or a period in s (got {cp_!r})")
        else:
            out["control_period"] = float(cp_)
    env = data.get("envelope")
    if env is not None:  # the certified payload envelope: the largest [lo, h], h <= hi, on which it holds
        if not (isinstance(env, list) and len(env) in (2, 3)
                and all(isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) for v in env)
                and 0 <= env[0] < env[1] and (len(env) == 2 or 0 < env[2] <= env[1] - env[0])):
            problems.append(f"{path}.envelope: [lo, hi] or [lo, hi, tol] (kg, 0 <= lo < hi, 0 < tol <= hi - lo): "
                            f"the payload range searched for the largest certified [lo, h], to tol (got {env!r})")
        else:
            out["envelope"] = [float(v) for v in env]
    if controller is not None and controller not in CERTIFIABLE:
        problems.append(f"{path}: the LMI certificate exists for {', '.join(CERTIFIABLE)} (got {controller!r})")
    return out


def _freeze(v: Any) -> Any:
    if isinstance(v, list):
        return tuple(_freeze(x) for x in v)
    return v


def _parse_figure(k: int, data: Any, case_names: Sequence[str], problems: list[str]) -> FigureSpec | None:
    path = f"figures[{k}]"
    if not isinstance(data, Mapping):
        problems.append(f"{path}: must be a mapping (got {data!r})")
        return None
    unknown(data, _FIG_KEYS, path, problems)
    file = string(data.get("file"), f"{path}.file", problems, pattern=_FILE_RE)
    file = file.removesuffix(".png")
    kind = data.get("kind", "timeseries")
    if kind not in FIGURE_KINDS:
        problems.append(f"{path}.kind: must be one of {', '.join(FIGURE_KINDS)} (got {kind!r})")
    variable = data.get("variable")
    if kind in ("timeseries", "response", "trajectory"):
        if variable not in FIGURE_VARIABLES:
            problems.append(f"{path}.variable: must be one of {', '.join(FIGURE_VARIABLES)} (got {variable!r})")
    thesis = data.get("thesis")
    if thesis is not None and not isinstance(thesis, (str, int, float)):
        problems.append(f"{path}.thesis: must be a figure number like \"4.12\" (got {thesis!r})")
    joints = data.get("joints")
    if joints is not None and not (isinstance(joints, list) and joints and all(isinstance(j, str) for j in joints)):
        problems.append(f"{path}.joints: must be a list of joint names (got {joints!r})")
        joints = None
    metrics = data.get("metrics", [])
    names = _value_names()
    if kind in ("trend", "bar"):
        if not isinstance(metrics, list) or not metrics:
            problems.append(f"{path}.metrics: a '{kind}' figure needs a list of metrics")
            metrics = []
        for m in metrics:
            if m not in names:
                problems.append(f"{path}.metrics: unknown metric {m!r} (one of {', '.join(names)})")
    x = data.get("x")
    if kind == "trend" and not isinstance(x, str):
        problems.append(f"{path}.x: a trend figure needs the parameter on its x axis (e.g. eps_scale)")
    for flag in ("log_x", "log_y", "quick"):
        if flag in data:
            boolean(data[flag], f"{path}.{flag}", problems)
    return FigureSpec(file=file, thesis=None if thesis is None else str(thesis), kind=kind, variable=variable,
                      select=parse_selection(data.get("select"), f"{path}.select", problems, case_names),
                      joints=None if joints is None else tuple(joints),
                      title=string(data.get("title"), f"{path}.title", problems, required=False) or None,
                      caption=string(data.get("caption"), f"{path}.caption", problems, required=False) or None,
                      x=x if isinstance(x, str) else None, metrics=tuple(m for m in metrics if isinstance(m, str)),
                      log_x=bool(data.get("log_x", False)), log_y=bool(data.get("log_y", False)),
                      quick=bool(data.get("quick", True)))


def _parse_claim(k: int, data: Any, case_names: Sequence[str], problems: list[str]) -> Claim | None:
    path = f"claims[{k}]"
    if not isinstance(data, Mapping):
        problems.append(f"{path}: must be a mapping (got {data!r})")
        return None
    unknown(data, _CLAIM_KEYS, path, problems)
    cid = data.get("id")
    cid = string(str(cid) if isinstance(cid, (int, float)) else cid, f"{path}.id", problems)
    expect = data.get("expect", "holds")
    if expect not in _EXPECT:
        problems.append(f"{path}.expect: must be one of {', '.join(_EXPECT)} (got {expect!r})")
        expect = "none"
    if "rule" not in data:
        problems.append(f"{path}.rule: missing (the rule that decides the claim)")
        return None
    ideal = data.get("ideal")
    if ideal is not None and ideal not in _EXPECT:
        problems.append(f"{path}.ideal: must be one of {', '.join(_EXPECT)} (the expectation of the claim's "
                        f"ideal-sensing line; got {ideal!r})")
        ideal = None
    rule = parse_rule(data["rule"], f"{path}.rule", problems, case_names, _value_names())
    if rule is None:
        return None
    return Claim(id=cid, text=string(data.get("text"), f"{path}.text", problems),
                 source=string(data.get("source"), f"{path}.source", problems, required=False) or "",
                 expect=expect, rule=rule, note=string(data.get("note"), f"{path}.note", problems, required=False),
                 ideal=ideal)


def _ideal_lines(study_scenario: Mapping, cases: list[Case], claims: list[Claim],
                 problems: list[str]) -> tuple[list[Case], list[Claim]]:
    """The cases and claims with every claim's ideal line added.

    A claim with ``ideal`` is decided twice: as written, on its cases with the sensing they have (the
    reproduction's studies run with an encoder and observers), and on their *ideal-sensing twins*: the same
    case, named ``<case>_ideal``, with ``sensing: ideal`` and no observer (the law reads the exact qd and qdd).
    The second verdict is its own claim, ``<id>-ideal``, right after the first, with ``ideal`` as its
    expectation. Cases that already sense ideally, and design or trajectory cases, are their own twins.
    """
    by_name = {c.name: c for c in cases}
    twins: dict[str, Case] = {}
    out: list[Claim] = []
    ids = {c.id for c in claims}
    for c in claims:
        out.append(c)
        if c.ideal is None:
            continue
        path = f"claims[{c.id}].ideal"
        names: dict[str, str] = {}
        for sel in rule_selections(c.rule):
            if sel.cases is None:
                problems.append(f"{path}: an ideal line needs every selection of the rule to name its cases")
                break
            for nm in sel.cases:
                base = by_name.get(nm)
                if base is None or base.kind != "simulation":
                    continue
                sensing = {**study_scenario, **base.scenario}.get("sensing", "ideal")
                if sensing == "ideal":
                    continue
                twin_name = nm + IDEAL_CASE_SUFFIX
                if twin_name in by_name:
                    problems.append(f"{path}: the ideal-sensing twin of case {nm!r} would be named {twin_name!r}, "
                                    "which another case has")
                    continue
                if nm not in twins:
                    scen = {k: v for k, v in base.scenario.items() if k not in _SENSING_FIELDS}
                    twins[nm] = replace(base, name=twin_name, label=f"{base.label}, ideal sensing",
                                        scenario={**scen, "sensing": "ideal", "observer": None})
                names[nm] = twin_name
        if not names:
            problems.append(f"{path}: no case of the rule senses with an encoder, so its ideal line would repeat it")
            continue
        cid = c.id + IDEAL_CLAIM_SUFFIX
        if cid in ids:
            problems.append(f"{path}: the ideal line's id {cid!r} is used by another claim")
            continue
        rule = replace(rename_cases(c.rule, names), part_of=None)
        out.append(Claim(id=cid, text=f"Ideal sensing (the exact qd and qdd, no encoder): {c.text}",
                         source=c.source, expect=c.ideal, rule=rule, note=c.note, ideal_of=c.id))
    return cases + list(twins.values()), out


def _parse_table(k: int, data: Any, case_names: Sequence[str], problems: list[str]) -> TableSpec | None:
    path = f"tables[{k}]"
    if not isinstance(data, Mapping):
        problems.append(f"{path}: must be a mapping (got {data!r})")
        return None
    unknown(data, _TABLE_KEYS, path, problems)
    cols = data.get("columns")
    out = []
    if not isinstance(cols, list) or not cols:
        problems.append(f"{path}.columns: must be a non-empty list of {{label, select, values}}")
        cols = []
    for j, c in enumerate(cols):
        p = f"{path}.columns[{j}]"
        if not isinstance(c, Mapping):
            problems.append(f"{p}: must be a mapping {{label, select, values}}")
            continue
        unknown(c, _COLUMN_KEYS, p, problems)
        vals = c.get("values", ["cert.eta"])
        if not isinstance(vals, list) or not all(isinstance(v, str) for v in vals):
            problems.append(f"{p}.values: must be a list of value names (cert.eta, max_e_q, ...)")
            vals = ["cert.eta"]
        out.append(TableColumn(label=string(c.get("label"), f"{p}.label", problems),
                               select=parse_selection(c.get("select"), f"{p}.select", problems, case_names),
                               values=tuple(vals)))
    return TableSpec(name=string(data.get("name"), f"{path}.name", problems, pattern=_FILE_RE),
                     title=string(data.get("title"), f"{path}.title", problems),
                     rows=string(data.get("rows"), f"{path}.rows", problems), columns=tuple(out),
                     note=string(data.get("note"), f"{path}.note", problems, required=False))


def study_from_dict(data: Any, source: str = "<dict>", base_dir: str | Path | None = None) -> Study:
    """Validate a study mapping and build the frozen :class:`Study`.

    Raises
    ------
    ConfigError
        With one line per problem, each ``source: field.path: message``.
    """
    if not isinstance(data, Mapping):
        raise ConfigError(f"{source}: a study file must be a mapping (got {type(data).__name__})")
    problems = Problems()
    unknown(data, _TOP_KEYS, "", problems)
    for key in ("id", "name", "title", "robot", "cases"):
        if key not in data:
            problems.append(f"{key}: missing (required)")
    sid = data.get("id", 0)
    if isinstance(sid, bool) or not isinstance(sid, int) or sid < 1:
        problems.append(f"id: must be an integer >= 1 (got {sid!r})")
        sid = 0
    name = string(data.get("name", ""), "name", problems, pattern=_NAME_RE) if "name" in data else ""
    title = string(data.get("title", ""), "title", problems) if "title" in data else ""
    thesis = data.get("thesis", {}) or {}
    if not isinstance(thesis, Mapping) or set(thesis) - {"section", "figures"}:
        problems.append(f"thesis: must be a mapping {{section, figures}} (got {thesis!r})")
        thesis = {}
    section = str(thesis.get("section", ""))
    fignums = str(thesis.get("figures", ""))
    summary = string(data.get("summary"), "summary", problems, required=False)
    notes = data.get("notes", []) or []
    if not isinstance(notes, list) or not all(isinstance(x, str) for x in notes):
        problems.append("notes: must be a list of strings")
        notes = []
    robot = string(data.get("robot", "puma3"), "robot", problems) if "robot" in data else ""
    pr = _payload_range(data.get("payload_range"), "payload_range", problems)
    traj = data.get("trajectory")
    if traj is not None and traj != "thesis":
        if not isinstance(traj, Mapping):
            problems.append(f"trajectory: must be 'thesis' or a mapping {{profile, q0, delta, tau}} (got {traj!r})")
            traj = None
        else:
            from manipctl.trajectory import from_config

            try:
                from_config(traj)
            except ConfigError as exc:
                problems.append(f"trajectory: {exc}")
    if traj == "thesis":
        traj = None
    horizon = number(data.get("horizon", 3.0), "horizon", problems, positive=True, hi=MAX_DURATION_S) or 3.0
    step = number(data.get("step", 1e-4), "step", problems, positive=True, hi=1.0) or 1e-4
    cp = number(data.get("control_period", 1e-3), "control_period", problems, positive=True, hi=1.0) or 1e-3
    scen = data.get("scenario", {}) or {}
    if not isinstance(scen, Mapping):
        problems.append(f"scenario: must be a mapping of scenario fields (got {scen!r})")
        scen = {}
    n_before = len(problems)
    _check_scenario(scen, "scenario", problems)
    scen_for_cases = scen if len(problems) == n_before else {}
    q = data.get("quick", {}) or {}
    quick = QuickSettings()
    if not isinstance(q, Mapping):
        problems.append(f"quick: must be a mapping {{loads, step, horizon}} (got {q!r})")
    else:
        unknown(q, ("loads", "step", "horizon"), "quick", problems)
        ql = q.get("loads")
        if ql is not None and (not isinstance(ql, list) or not ql):
            problems.append(f"quick.loads: must be a non-empty list of payloads in kg (got {ql!r})")
            ql = None
        quick = QuickSettings(
            loads=None if ql is None else tuple(
                x for x in (number(v, f"quick.loads[{k}]", problems, nonneg=True, hi=MAX_PAYLOAD_KG)
                            for k, v in enumerate(ql)) if x is not None),
            step=None if q.get("step") is None else number(q["step"], "quick.step", problems, positive=True, hi=1.0),
            horizon=None if q.get("horizon") is None else number(q["horizon"], "quick.horizon", problems,
                                                               positive=True, hi=MAX_DURATION_S))
    cases_raw = data.get("cases", {})
    cases: list[Case] = []
    if not isinstance(cases_raw, Mapping) or not cases_raw:
        if "cases" in data:
            problems.append("cases: must be a non-empty mapping NAME: {controller, options, loads, ...}")
        cases_raw = {}
    for cname, cdata in cases_raw.items():
        c = _parse_case(str(cname), cdata, scen_for_cases, f"cases.{cname}", problems)
        if c is not None:
            cases.append(c)
    case_names = [c.name for c in cases]
    figs_raw = data.get("figures", []) or []
    if not isinstance(figs_raw, list):
        problems.append("figures: must be a list")
        figs_raw = []
    figures = [f for k, d in enumerate(figs_raw) if (f := _parse_figure(k, d, case_names, problems)) is not None]
    files = [f.file for f in figures]
    for f in sorted({x for x in files if files.count(x) > 1}):
        problems.append(f"figures: file name {f!r} is used twice")
    claims_raw = data.get("claims", []) or []
    if not isinstance(claims_raw, list):
        problems.append("claims: must be a list")
        claims_raw = []
    claims = [c for k, d in enumerate(claims_raw) if (c := _parse_claim(k, d, case_names, problems)) is not None]
    ids = [c.id for c in claims]
    for c in sorted({x for x in ids if ids.count(x) > 1}):
        problems.append(f"claims: id {c!r} is used twice")
    cases, claims = _ideal_lines(scen_for_cases, cases, claims, problems)
    tables_raw = data.get("tables", []) or []
    if not isinstance(tables_raw, list):
        problems.append("tables: must be a list")
        tables_raw = []
    tables = [t for k, d in enumerate(tables_raw) if (t := _parse_table(k, d, case_names, problems)) is not None]
    problems.raise_for(source)
    return Study(id=sid, name=name, title=title, section=section, figure_numbers=fignums, summary=summary,
                 notes=tuple(notes), robot=robot, payload_range=pr, trajectory=None if traj is None else dict(traj),
                 horizon=horizon, step=step, control_period=cp, scenario=dict(scen), quick=quick,
                 cases=tuple(cases), figures=tuple(figures), claims=tuple(claims), tables=tuple(tables),
                 source=source, base_dir=None if base_dir is None else str(base_dir))


def load_study(path: str | Path) -> Study:
    """Read and validate a study YAML file.

    Raises
    ------
    ConfigError
        If the file cannot be read, is not YAML, or breaks the schema (all problems at once).
    """
    from manipctl.yamlio import InputFileError, read_input_text

    p = Path(path)
    try:
        text = read_input_text(p)
    except InputFileError as exc:
        raise ConfigError(f"{path}: cannot read study file: {exc.reason}") from None
    return study_from_dict(_parse_yaml(text, str(path)), source=p.name, base_dir=p.resolve().parent)


def study_from_text(text: str, source: str = "<text>") -> Study:
    """Parse a study from YAML text (relative robot paths resolve against the working directory)."""
    return study_from_dict(_parse_yaml(text, source), source=source)


def thesis_study_files() -> list[Any]:
    """The packaged thesis study files (importlib.resources traversables), sorted by file name."""
    folder = importlib.resources.files(_THESIS_PACKAGE).joinpath(_THESIS_DIR)
    return sorted((f for f in folder.iterdir() if f.name.endswith(".yaml")), key=lambda f: f.name)


def beyond_study_files() -> list[Any]:
    """The packaged studies beyond the thesis (``beyond/*.yaml``: certificates, ...), sorted by file name."""
    folder = importlib.resources.files(_THESIS_PACKAGE).joinpath(_BEYOND_DIR)
    return sorted((f for f in folder.iterdir() if f.name.endswith(".yaml")), key=lambda f: f.name)


def _load_packaged(files, what: str) -> list[Study]:
    """Validate packaged study files, sorted by id (ConfigError on an invalid file or a repeated id)."""
    out = [study_from_dict(_parse_yaml(f.read_text(encoding="utf-8"), f.name), source=f.name) for f in files]
    out.sort(key=lambda s: s.id)
    ids = [s.id for s in out]
    if len(set(ids)) != len(ids):
        raise ConfigError(f"{what}: duplicate ids {sorted({i for i in ids if ids.count(i) > 1})}")
    return out


def load_packaged_studies() -> list[Study]:
    """The thesis's case studies followed by the studies beyond it (ids 18, ...), validated, sorted by id."""
    return _load_packaged(list(thesis_study_files()) + list(beyond_study_files()), "packaged studies")


def load_thesis_studies() -> list[Study]:
    """The 17 case studies of the thesis, validated, sorted by id.

    Raises
    ------
    ConfigError
        If a packaged file is invalid (a packaging bug) or two files share an id.
    """
    return _load_packaged(thesis_study_files(), "thesis studies")
