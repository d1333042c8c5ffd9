"""The study runner: plan a study's runs, build each design once, simulate each run once, decide the claims.

Pipeline (the stages of docs/design.md) for one study::

    Study --plan_study--> PlannedRun, ...          (parameters, DesignOptions, Scenario; nothing computed)
          --Runner.execute--> Record, ...          (design + certificate, SimResult + metrics)
          --decide_claims--> ClaimResult, ...      (the verdicts of the study's claims)

:class:`Runner` caches, for the lifetime of one runner, the robot models, one decomposition per
(robot, design payload range, trajectory), one design per (decomposition, options) and one result
per (design, scenario): a run shared by several studies (the linear baseline, ...) is simulated
once. Everything is deterministic: the decomposition is seeded, the plant and controllers are
deterministic, and runs are executed in plan order (serially, or over worker processes with the
results put back in plan order; the results are the same bits either way).

The library never prints: progress goes to an optional callback ``progress(ProgressEvent)``.
"""

from __future__ import annotations

import hashlib
import json
import math
import time
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from manipctl.errors import ConfigError, RobotFileError
from manipctl.serialization import plain
from manipctl.studies.presets import perturbation_description, perturbation_preset
from manipctl.studies.rules import (
    Verdict,
    check_rule,
    evaluate_rule,
    param_equal,
    rule_selections,
    select,
)
from manipctl.studies.spec import Case, Claim, Study

__all__ = [
    "DEFAULT_SAMPLES",
    "DEFAULT_SEED",
    "ClaimResult",
    "PlannedRun",
    "ProgressEvent",
    "Record",
    "Runner",
    "StudyResult",
    "check_plan",
    "decide_claims",
    "full_mode_claims",
    "options_text",
    "param_text",
    "plan_study",
]

#: Region samples and seed of every decomposition (the library's defaults; methods §13: about 2e4 points).
DEFAULT_SAMPLES = 20000
DEFAULT_SEED = 0
#: Grid step of the trajectory metrics, s.
TRAJECTORY_GRID_STEP = 1e-4


# ------------------------------------------------------------------------------------------------
# planning
# ------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class PlannedRun:
    """One record to produce: a case at one load and one value of its varied parameter.

    ``options`` is None for a trajectory case; ``scenario`` is None unless the case simulates.
    ``design_key`` / ``run_key`` identify the design and the run across studies (sha1 of their inputs).
    """

    study_id: int
    study_slug: str
    case: str
    kind: str
    label: str
    case_label: str
    params: dict
    robot_ref: str
    payload_range: tuple[float, float] | None
    trajectory: dict | None
    options: Any
    scenario: Any
    design_key: str | None
    run_key: str | None
    folder_name: str | None
    certify: dict | None = None  # {"certificate": "lmi", "bounds_method": ...} when the case asks for it


def _certify_settings(case, quick: bool) -> dict | None:
    c = getattr(case, "certify", None)
    if c is None or case.kind == "trajectory":
        return None
    out = {"certificate": c["certificate"],
           "bounds_method": c["quick_bounds_method"] if quick else c["bounds_method"]}
    for k in ("margins", "control_period", "form", "envelope"):
        if k in c:
            out[k] = c[k]
    return out


def _resolve_robot_ref(ref: str, base_dir: str | None) -> str:
    from manipctl.description.loader import _looks_like_path

    if _looks_like_path(ref):
        p = Path(ref)
        if not p.is_absolute() and base_dir is not None:
            p = Path(base_dir) / p
        return str(p.resolve())
    return ref


def _hash(obj: Any) -> str:
    return hashlib.sha1(json.dumps(plain(obj, nonfinite="keep", str_keys=False), sort_keys=True).encode()).hexdigest()


def _slugify(text: str) -> str:
    out = []
    for ch in text:
        out.append(ch if ch.isalnum() or ch in "-." else "-")
    s = "".join(out)
    while "--" in s:
        s = s.replace("--", "-")
    return s.strip("-.")[:80] or "run"


def param_text(key: str, value: Any) -> str:
    """How a varied parameter value reads in labels and legends (``eps x 0.01``, ``T_c = 0.05 s``, ...)."""
    if key == "payload":
        return f"{value:g} kg"
    if key == "eps_scale":
        return f"ε × {value:g}"
    if key == "eps":
        return "ε = (" + ", ".join(f"{v:g}" for v in value) + ")"
    if key == "q_scale":
        v = value[0] if isinstance(value, (list, tuple)) and len(value) == 1 else value
        return f"Q = {v:g}·I" if isinstance(v, (int, float)) else f"Q = {v}"
    if key in ("coordinator_period_s", "coordinator_period"):
        return f"T_c = {value:g} s"
    if key == "perturbation":
        if isinstance(value, str):
            return f"{value.upper()}: {perturbation_description(value)}"
        return f"E = {value}"
    if key == "error_scaling":
        return "unscaled" if value is None else f"ω_c = {value:g} rad/s"
    if key == "voltage_limit":
        return "no supply limit" if value is None else f"±{value:g} V"
    if key == "payload_change":
        return f"picks up {value[1]:g} kg at t = {value[0]:g} s"
    if key == "feedforward":
        return "with feed-forward" if value else "no feed-forward"
    if isinstance(value, float):
        return f"{key} = {value:g}"
    return f"{key} = {value}"


def options_text(opts: Any) -> str:
    """A compact description of the design options that matter for reading a figure."""
    if opts is None:
        return ""
    parts = []
    if opts.controller in ("linear", "pd"):
        parts.append("poles " + "/".join(f"{p:g}" for p in opts.poles))
        if opts.feedforward:
            parts.append("feed-forward")
        return ", ".join(parts)
    parts.append(f"{opts.bounds} bounds")
    parts.append("unscaled" if opts.error_scaling is None else f"ω_c = {opts.error_scaling:g}")
    if opts.boundary_layer == "sampled":
        parts.append("sampled layer")
    else:
        eps = "thesis ε" if opts.eps is None else "ε = (" + ", ".join(f"{e:.3g}" for e in opts.eps) + ")"
        parts.append(f"constant {eps}")
    if any(q != 1.0 for q in opts.q_scale):
        parts.append("Q = " + "/".join(f"{q:g}" for q in opts.q_scale) + "·I")
    if opts.feedforward:
        parts.append("feed-forward")
    if opts.is_hierarchical:
        parts.append(f"T_c = {opts.coordinator_period:g} s")
    return ", ".join(parts)


def _loads_for(case: Case, study: Study, quick: bool) -> tuple[float, ...]:
    if not quick or study.quick.loads is None:
        return case.loads
    kept = tuple(x for x in case.loads if any(param_equal(x, q) for q in study.quick.loads))
    return kept or case.loads


class _RobotCache:
    def __init__(self):
        self.robots: dict[str, Any] = {}

    def robot(self, ref: str):
        if ref not in self.robots:
            from manipctl.description import load_robot

            self.robots[ref] = load_robot(ref)
        return self.robots[ref]


def _trajectory(config: dict | None, robot):
    """The study's trajectory (``config``), else the robot's default move."""
    from manipctl.trajectory import from_config, robot_default_trajectory

    return robot_default_trajectory(robot) if config is None else from_config(config)


def plan_study(study: Study, quick: bool = False, *, robots: _RobotCache | None = None,
               samples: int = DEFAULT_SAMPLES, seed: int = DEFAULT_SEED) -> list[PlannedRun]:
    """Expand a study into its planned records (cases x varied values x loads), in file order.

    Raises
    ------
    ConfigError
        If a case does not fit its robot (e.g. an eps vector of the wrong length) or a varied value
        cannot make a valid design or scenario; the message names the study file and the case.
    """
    from manipctl.design.options import DesignOptions, default_eps
    from manipctl.simulation.scenario import Scenario

    robots = robots or _RobotCache()
    horizon = study.quick.horizon if (quick and study.quick.horizon) else study.horizon
    step = study.quick.step if (quick and study.quick.step) else study.step
    out: list[PlannedRun] = []
    for case in study.cases:
        if quick and not case.quick:
            continue
        where = f"{study.source}: cases.{case.name}"
        ref = _resolve_robot_ref(case.robot or study.robot, study.base_dir)
        try:
            robot = robots.robot(ref)
        except RobotFileError as exc:
            raise ConfigError(f"{where}: robot {ref!r}: " + "; ".join(exc.problems)) from None
        n = robot.n
        pr = case.payload_range or study.payload_range
        traj_cfg = None if study.trajectory is None else dict(study.trajectory)
        try:
            _trajectory(traj_cfg, robot)
        except ConfigError as exc:
            raise ConfigError(f"{study.source}: trajectory: {exc}") from None
        values = [None] if case.vary is None else list(case.vary[1])
        loads = _loads_for(case, study, quick) if case.kind == "simulation" else (None,)
        for v in values:
            opts = None
            if case.kind != "trajectory":
                kw = {k: (tuple(x) if isinstance(x, list) else x) for k, x in case.options.items()}
                # the design is for the period it runs at: the study's, unless the case sets or varies its own
                kw.setdefault("control_period_s", float(study.control_period))
                if case.vary is not None and case.vary_target == "design":
                    key = case.vary[0]
                    if key == "eps_scale":
                        base = kw.get("eps") or default_eps(n)
                        base = tuple(base) * n if len(base) == 1 else tuple(base)
                        kw["eps"] = tuple(float(v) * e for e in base)
                    else:
                        kw[key] = tuple(v) if isinstance(v, (list, tuple)) else v
                try:
                    opts = DesignOptions(controller=case.controller, **kw)
                    opts.eps_for(n)
                    opts.q_for(n)
                    opts.beta_for(n)
                except ConfigError as exc:
                    raise ConfigError(f"{where}: {exc}") from None
            design_key = None if opts is None else _hash(
                {"robot": robot.origin, "payload_range": pr, "trajectory": traj_cfg, "options": opts.to_dict(),
                 "samples": samples, "seed": seed})
            for load in loads:
                params: dict[str, Any] = {}
                if case.kind == "simulation":
                    params["payload"] = float(load)
                if case.vary is not None:
                    params[case.vary[0]] = v
                scenario = None
                run_key = None
                folder = None
                if case.kind == "simulation":
                    sc = dict(study.scenario)
                    sc.update(case.scenario)
                    if case.vary is not None and case.vary_target == "scenario":
                        sc[case.vary[0]] = v
                    if isinstance(sc.get("perturbation"), str):
                        sc["perturbation"] = tuple(tuple(float(x) for x in row)
                                                   for row in perturbation_preset(sc["perturbation"], n))
                    try:
                        scenario = Scenario.from_dict({**{k: (list(x) if isinstance(x, tuple) else x)
                                                          for k, x in sc.items()},
                                                       "payload": float(load), "duration": float(horizon),
                                                       "step": float(step),
                                                       "control_period": float(
                                                           study.control_period if opts is None
                                                           else opts.control_period_s)})
                    except ConfigError as exc:
                        raise ConfigError(f"{where}.scenario: {exc}") from None
                    run_key = _hash({"design": design_key, "scenario": scenario.to_dict()})
                label = _record_label(case, params)
                if case.kind == "simulation":
                    folder = _slugify(f"{study.slug}_{case.name}_" + "_".join(
                        param_text(k, x) for k, x in params.items()))
                out.append(PlannedRun(study_id=study.id, study_slug=study.slug, case=case.name, kind=case.kind,
                                      label=label, case_label=case.label, params=params, robot_ref=ref,
                                      payload_range=pr, trajectory=traj_cfg, options=opts, scenario=scenario,
                                      design_key=design_key, run_key=run_key, folder_name=folder,
                                      certify=_certify_settings(case, quick)))
    return out


def _record_label(case: Case, params: dict) -> str:
    parts = [case.label]
    for k, v in params.items():
        parts.append(param_text(k, v))
    return ", ".join(parts)


def check_plan(study: Study, planned: Sequence[PlannedRun], quick: bool = False) -> list[str]:
    """Problems that would make a claim, figure or table of ``study`` impossible on ``planned`` (in quick mode
    the claims of :func:`full_mode_claims` are not decided, so not checked)."""
    recs = [_StubRecord(p) for p in planned]
    out = []
    skip = set(full_mode_claims(study)) if quick else set()
    for c in study.claims:
        if c.id in skip:
            continue
        for prob in check_rule(c.rule, recs):
            out.append(f"claims[{c.id}]: {prob}")
    for f in study.figures:
        sel = select(recs, f.select)
        if not sel:
            out.append(f"figures[{f.file}]: select matches no run ({f.select.describe()})")
            continue
        if f.kind in ("timeseries", "response", "trend", "bar") and any(r.kind != "simulation" for r in sel):
            out.append(f"figures[{f.file}]: a '{f.kind}' figure needs simulation runs only")
        if f.kind == "trajectory" and any(r.kind != "trajectory" for r in sel):
            out.append(f"figures[{f.file}]: a trajectory figure needs a trajectory case")
        if f.kind == "trend" and any(f.x not in r.params for r in sel):
            out.append(f"figures[{f.file}]: some selected runs have no parameter '{f.x}'")
    for t in study.tables:
        for col in t.columns:
            sel = select(recs, col.select)
            if not sel:
                out.append(f"tables[{t.name}].{col.label}: select matches no record")
            elif t.rows != "case_label" and any(t.rows not in r.params for r in sel):
                out.append(f"tables[{t.name}].{col.label}: some selected records have no parameter '{t.rows}'")
    return [f"{study.source}: {p}" for p in out]


@dataclass
class _StubRecord:
    planned: PlannedRun

    @property
    def case(self):
        return self.planned.case

    @property
    def kind(self):
        return self.planned.kind

    @property
    def label(self):
        return self.planned.label

    @property
    def params(self):
        return self.planned.params


# ------------------------------------------------------------------------------------------------
# records and results
# ------------------------------------------------------------------------------------------------
@dataclass
class Record:
    """One produced record: the planned run, its design's certificate and (for a simulation) the run.

    ``metrics`` are per-joint lists in SI units (:func:`manipctl.results.metrics.compute_metrics`, or
    the trajectory metrics of :data:`manipctl.studies.spec.TRAJECTORY_METRICS`); ``certificate`` holds
    the certificate's scalar fields (``eta`` in rad, ``holds`` None for the linear baseline).
    """

    planned: PlannedRun
    robot_name: str
    joints: tuple[str, ...]
    status: str
    message: str
    metrics: dict
    certificate: dict
    design_text: str
    result: Any = None
    trajectory: Any = None
    run_folder: str | None = None
    wall_time_s: float = math.nan

    # RecordLike
    @property
    def case(self) -> str:
        return self.planned.case

    @property
    def kind(self) -> str:
        return self.planned.kind

    @property
    def label(self) -> str:
        return self.planned.label

    @property
    def params(self) -> dict:
        return self.planned.params

    @property
    def controller(self) -> str | None:
        return None if self.planned.options is None else self.planned.options.controller

    @property
    def design_key(self) -> str | None:
        return self.planned.design_key


@dataclass(frozen=True)
class ClaimResult:
    """A claim with its verdict and whether that agrees with the stated expectation (None: no expectation)."""

    study_id: int
    claim: Claim
    verdict: Verdict

    @property
    def holds(self) -> bool:
        return self.verdict.holds

    @property
    def agrees(self) -> bool | None:
        if self.claim.expect == "none":
            return None
        return self.verdict.holds == (self.claim.expect == "holds")

    def to_dict(self) -> dict:
        return {"study": self.study_id, "id": self.claim.id, "claim": self.claim.text, "source": self.claim.source,
                "expect": self.claim.expect, "holds": self.holds, "agrees_with_expectation": self.agrees,
                "note": self.claim.note, **{k: v for k, v in self.verdict.to_dict().items() if k != "holds"}}


@dataclass
class StudyResult:
    """Everything a study produced: its records, the claims' verdicts, notes (warnings) and timings."""

    study: Study
    quick: bool
    records: list[Record]
    claims: list[ClaimResult]
    notes: list[str] = field(default_factory=list)
    figures: list[dict] = field(default_factory=list)
    wall_time_s: float = 0.0

    @property
    def holds(self) -> bool:
        return all(c.holds for c in self.claims)


def decide_claims(study: Study, records: Sequence[Record], quick: bool = False) -> list[ClaimResult]:
    """Evaluate every claim of ``study`` on its records (in quick mode, those of :func:`full_mode_claims`
    are left undecided: their runs are not made)."""
    skip = set(full_mode_claims(study)) if quick else set()
    return [ClaimResult(study.id, c, evaluate_rule(c.rule, records)) for c in study.claims if c.id not in skip]


def full_mode_claims(study: Study) -> tuple[str, ...]:
    """Ids of the claims decided in the full run only: every case they select is left out of quick mode
    (``quick: false``, e.g. a certificate that takes minutes to solve)."""
    excluded = {c.name for c in study.cases if not c.quick}
    out = []
    for c in study.claims:
        sels = rule_selections(c.rule)
        if sels and all(s.cases is not None and set(s.cases) <= excluded for s in sels):
            out.append(c.id)
    return tuple(out)


@dataclass(frozen=True)
class ProgressEvent:
    """A progress report: ``phase`` ('plan', 'design', 'run', 'certify', 'figure', 'report', 'study'), work
    units ``done`` of ``total`` (over the whole job), and a short ``text``. 'certify' events come at the start
    of each case's certificate and of each evaluation of its envelope search (no work units: a certificate
    takes seconds to minutes, and the search's length is not known in advance)."""

    phase: str
    done: int
    total: int
    text: str
    study_id: int | None = None


# ------------------------------------------------------------------------------------------------
# execution
# ------------------------------------------------------------------------------------------------
def lmi_record_fields(rep) -> dict:
    """The scalar fields of an LMI :class:`~manipctl.design.certify.CertifyReport` for a record (``eta`` is
    the largest joint's position radius, ``eta_joints`` every joint's, rad)."""
    def f(v):
        return None if v is None or not math.isfinite(float(v)) else float(v)

    eta = None if rep.eta is None else [f(v) for v in rep.eta]
    finite = [v for v in (eta or []) if v is not None]
    return {"name": "LMI, block-diagonal P, sampled-data", "certificate": "lmi", "holds": bool(rep.holds),
            "eta": max(finite) if eta and len(finite) == len(eta) else None, "eta_joints": eta,
            "eta_velocity": None if rep.eta_velocity is None else [f(v) for v in rep.eta_velocity],
            "decay_rate": f(rep.decay_rate), "region_contains_ball": bool(rep.region_contains_ball),
            "bounds_method": rep.bounds_method, "bounds_rigorous": bool(rep.bounds_rigorous),
            "u_bound_max": None if rep.u_bound is None else f(max(rep.u_bound)),
            "control_period": rep.control_period, "failure": rep.failure, "time_s": rep.time_s,
            "notes": list(rep.notes)}


def _cert_dict(cert) -> dict:
    def f(v):
        return None if v is None else float(v)

    return {"name": cert.name, "test_matrix_min_eig": f(cert.test_matrix_min_eig),
            "effective_min_eig": f(cert.effective_min_eig), "eta": f(cert.eta), "eta_original": f(cert.eta_original),
            "holds": cert.holds, "comparison_m_matrix": cert.comparison_m_matrix, "rho_system_ok": cert.rho_system_ok,
            "input_gain_kappa": f(cert.input_gain_kappa), "kappa": f(cert.kappa), "R": f(cert.R),
            "spectral_radius": f(cert.spectral_radius), "notes": list(cert.notes)}


def payload_change_metrics(res, t_change: float) -> dict:
    """:func:`manipctl.results.pickup.pickup_metrics` of a run's ``e_q`` (default tolerance); None per
    joint when the run has no finite samples from ``t_change`` on (it diverged before the change)."""
    from manipctl.results.pickup import PICKUP_NAMES, pickup_metrics

    t = np.asarray(res.time, float)
    e = np.asarray(res["e_q"], float) if len(t) else np.zeros((0, len(res.joints)))
    if len(t) == 0 or t[-1] < t_change or not np.all(np.isfinite(e)):
        return {k: [None] * len(res.joints) for k in PICKUP_NAMES}
    return pickup_metrics(t, e, t_change)


def trajectory_metrics(traj, horizon: float, step: float = TRAJECTORY_GRID_STEP) -> dict:
    """The per-joint metrics of :data:`~manipctl.studies.spec.TRAJECTORY_METRICS` on a grid of ``step``."""
    n_t = int(round(horizon / step)) + 1
    t = np.arange(n_t) * step
    s = traj.evaluate(t)
    out = {}
    for name, x in (("peak_qd", s.qd), ("peak_qdd", s.qdd), ("peak_qddd", s.qddd)):
        out[name] = np.max(np.abs(x), axis=0).tolist()
    for name, x, xd in (("continuity_q", s.q, s.qd), ("continuity_qd", s.qd, s.qdd), ("continuity_qdd", s.qdd, s.qddd)):
        jump = np.max(np.abs(np.diff(x, axis=0)), axis=0)
        scale = step * np.max(np.abs(xd), axis=0)
        out[name] = np.where(scale > 0, jump / np.where(scale > 0, scale, 1.0), np.where(jump > 0, np.inf, 0.0)).tolist()
    out["final_qd"] = np.abs(s.qd[-1]).tolist()
    out["final_qdd"] = np.abs(s.qdd[-1]).tolist()
    out["travel"] = np.abs(s.q[-1] - s.q[0]).tolist()
    return out


class Runner:
    """Executes planned runs with caches shared across studies (see the module docstring).

    Parameters
    ----------
    samples, seed : int
        Region samples and seed of every decomposition.
    workers : int
        Worker processes for the simulations (1: in this process). Results are put back in plan order,
        so they do not depend on it.
    progress : callable, optional
        ``progress(ProgressEvent)``.
    """

    def __init__(self, *, samples: int = DEFAULT_SAMPLES, seed: int = DEFAULT_SEED, workers: int = 1,
                 progress: Callable[[ProgressEvent], None] | None = None):
        if not isinstance(workers, int) or workers < 1:
            raise ConfigError(f"workers: must be an integer >= 1 (got {workers!r})")
        self.samples, self.seed, self.workers = samples, seed, workers
        self.progress = progress
        self.robots = _RobotCache()
        self._models: dict[str, Any] = {}
        self._decomps: dict[tuple, Any] = {}
        self._designs: dict[str, Any] = {}
        self._lmi: dict[tuple, dict] = {}
        self._enclosures: dict[tuple, Any] = {}
        self._design_warnings: dict[str, list[str]] = {}
        self._results: dict[str, Any] = {}
        self._folders: dict[str, str] = {}
        self.warnings: dict[str, set[str]] = {}
        self.done = 0
        self.total = 0
        self.timings = {"decompose": 0.0, "design": 0.0, "simulate": 0.0, "certify": 0.0}

    # -- helpers -------------------------------------------------------------------------------
    def _emit(self, phase: str, text: str, study_id: int | None = None, advance: int = 0) -> None:
        self.done += advance
        if self.progress is not None:
            self.progress(ProgressEvent(phase, self.done, max(self.total, self.done), text, study_id))

    def plan(self, study: Study, quick: bool = False) -> list[PlannedRun]:
        """Plan ``study`` and check that its claims, figures and tables can be evaluated (ConfigError if not)."""
        planned = plan_study(study, quick, robots=self.robots, samples=self.samples, seed=self.seed)
        problems = check_plan(study, planned, quick)
        if problems:
            raise ConfigError("\n".join(problems))
        return planned

    def pending_runs(self, planned: Sequence[PlannedRun]) -> int:
        """Simulations of ``planned`` not yet in the cache (distinct run keys)."""
        keys = {p.run_key for p in planned if p.run_key is not None}
        return len(keys - set(self._results))

    def model(self, ref: str):
        if ref not in self._models:
            from manipctl.dynamics.integrated import build_model

            self._models[ref] = build_model(self.robots.robot(ref))
        return self._models[ref]

    def decomposition(self, ref: str, payload_range, traj_cfg):
        key = (ref, None if payload_range is None else tuple(payload_range), json.dumps(traj_cfg, sort_keys=True))
        if key not in self._decomps:
            from manipctl.decomposition import decompose, region_from_trajectory

            robot = self.robots.robot(ref)
            traj = _trajectory(traj_cfg, robot)
            t0 = time.perf_counter()
            region = region_from_trajectory(robot, traj, payload_range=payload_range)
            self._decomps[key] = decompose(self.model(ref), region, samples=self.samples, seed=self.seed,
                                           polish=True, trajectory=traj)
            self.timings["decompose"] += time.perf_counter() - t0
        return self._decomps[key]

    def design(self, p: PlannedRun, study_slug: str):
        if p.design_key not in self._designs:
            from manipctl.design import design

            dec = self.decomposition(p.robot_ref, p.payload_range, p.trajectory)
            traj = _trajectory(p.trajectory, self.robots.robot(p.robot_ref))
            t0 = time.perf_counter()
            with warnings.catch_warnings(record=True) as caught:
                warnings.simplefilter("always")
                d = design(dec, p.options, traj, model=self.model(p.robot_ref))
            self._design_warnings[p.design_key] = [f"{w.category.__name__}: {w.message}" for w in caught]
            self.timings["design"] += time.perf_counter() - t0
            self._designs[p.design_key] = d
        for msg in self._design_warnings.get(p.design_key, ()):
            self.warnings.setdefault(study_slug, set()).add(msg)
        return self._designs[p.design_key]

    def lmi_certificate(self, p: PlannedRun, study_id: int | None = None) -> dict:
        """The LMI certificate of ``p``'s design (computed once per design and bounds method), as the
        scalar fields a record's ``certificate`` holds."""
        key = (p.design_key, json.dumps(p.certify, sort_keys=True))
        if key not in self._lmi:
            self._emit("certify", f"study {study_id}: certificate of {p.case_label} "
                                  f"({p.certify['bounds_method']}, {p.certify.get('form', 'region')} form)", study_id)
            from manipctl.design.certify import certify_design
            from manipctl.decomposition.enclosure import sampled_enclosure

            from manipctl.decomposition.region import region_for_certificate

            d = self._designs[p.design_key]
            dec = self.decomposition(p.robot_ref, p.payload_range, p.trajectory)
            model = self.model(p.robot_ref)
            t0 = time.perf_counter()
            margins = p.certify.get("margins")
            creg = region_for_certificate(model.robot, d.trajectory, payload_range=dec.region.payload,
                                          **({} if margins is None else {"margins": tuple(margins)}))
            ekey = (p.robot_ref, repr(creg.describe()), p.certify["bounds_method"])
            if p.certify.get("form") == "tube":  # the tube follows the design's feed-forward: not shared
                rep = certify_design(model, d, creg, d.trajectory, bounds_method=p.certify["bounds_method"],
                                     form="tube", margins=tuple(margins) if margins is not None else None,
                                     seed=self.seed, control_period=p.certify.get("control_period"),
                                     workers=self.workers)
            else:
                if ekey not in self._enclosures:
                    if p.certify["bounds_method"] == "interval":
                        from manipctl.decomposition.interval import enclose

                        self._enclosures[ekey] = enclose(model, creg)
                    else:
                        self._enclosures[ekey] = sampled_enclosure(model, creg, seed=self.seed)
                rep = certify_design(model, d, creg, d.trajectory, enclosure=self._enclosures[ekey],
                                     control_period=p.certify.get("control_period"), workers=self.workers)
            self.timings["certify"] += time.perf_counter() - t0
            self._lmi[key] = lmi_record_fields(rep) | self._envelope(p, d, model, study_id)
        return self._lmi[key]

    def _envelope(self, p: PlannedRun, d, model, study_id: int | None = None) -> dict:
        """The certified payload envelope of ``p``'s law when its ``certify`` asks for one (``envelope: [lo,
        hi]`` or ``[lo, hi, tol]``): :func:`manipctl.design.certify.payload_envelope`, the same law designed
        and certified (the same form, bounds, margins, period, trajectory, samples and seed) on [lo, h] for
        the h of a bisection to ``tol`` kg; {} otherwise. Record fields ``envelope_lo``, ``envelope_hi``
        (None: not even [lo, lo + tol]), ``envelope_limited`` (False: it holds on the whole [lo, hi] searched),
        ``envelope_searched`` and ``envelope_rows`` (every evaluation)."""
        env = p.certify.get("envelope")
        if env is None:
            return {}
        from manipctl.design.certify import payload_envelope

        t0 = time.perf_counter()
        cp_ = p.certify.get("control_period")
        kw = dict(certificate="lmi", bounds_method=p.certify["bounds_method"], form=p.certify.get("form", "region"),
                  trajectory=d.trajectory, samples=self.samples, seed=self.seed, workers=self.workers,
                  continuous_time=cp_ == 0.0, control_period=cp_ if cp_ else None)
        if p.certify.get("margins") is not None:
            kw["margins"] = tuple(p.certify["margins"])
        if len(env) == 3:
            kw["tol"] = env[2]
        def evaluating(h: float) -> None:
            self._emit("certify", f"study {study_id}: {p.case_label}: envelope, certificate on "
                                  f"[{env[0]:g}, {h:.4g}] kg", study_id)

        e = payload_envelope(model.robot, d.options, lo=env[0], hi=env[1], on_evaluation=evaluating, **kw)
        self.timings["certify"] += time.perf_counter() - t0
        return {"envelope_lo": e["lo"], "envelope_hi": e["hi"], "envelope_limited": bool(e["limited"]),
                "envelope_searched": list(e["searched"]), "envelope_rows": e["rows"]}

    def _note(self, study_slug: str, caught) -> None:
        for w in caught:
            self.warnings.setdefault(study_slug, set()).add(f"{w.category.__name__}: {w.message}")

    # -- execution -----------------------------------------------------------------------------
    def execute(self, study: Study, planned: Sequence[PlannedRun],
                on_run: Callable[[Record], None] | None = None) -> list[Record]:
        """Produce the records of ``planned`` (designs and runs come from the caches when present).

        ``on_run(record)`` is called once for each simulation that was newly run (e.g. to write its
        run folder); ``record.run_folder`` is then reused by later studies that share the run.
        """
        from manipctl.results.effort import effort_metrics
        from manipctl.results.metrics import compute_metrics
        from manipctl.simulation import simulate

        todo = []
        for p in planned:
            if p.kind != "trajectory":
                self._emit("design", f"study {study.id}: design {p.case_label}", study.id)
                self.design(p, study.slug)
            if p.run_key is not None and p.run_key not in self._results and p.run_key not in {q.run_key for q in todo}:
                todo.append(p)
        fresh: dict[str, Any] = {}
        if self.workers > 1 and len(todo) > 1:
            fresh = self._simulate_parallel(study, todo)
        for p in todo:
            if p.run_key in fresh:
                res, wall = fresh[p.run_key]
            else:
                model = self.model(p.robot_ref)
                d = self._designs[p.design_key]
                t0 = time.perf_counter()
                with warnings.catch_warnings(record=True) as caught:
                    warnings.simplefilter("always")
                    res = simulate(model, d, p.scenario, d.trajectory)
                self._note(study.slug, caught)
                wall = time.perf_counter() - t0
            self.timings["simulate"] += wall
            metrics = compute_metrics(res)
            if len(res.time) > 1:  # the effort split (u_ff / u_linear / u_robust) and the chattering measure
                metrics.update({k: v for k, v in effort_metrics(res, self._designs[p.design_key]).items()
                                if k != "joints"})
            if getattr(p.scenario, "payload_change", None) is not None:  # the pick-up metrics (results.pickup)
                metrics.update(payload_change_metrics(res, p.scenario.payload_change[0]))
            self._results[p.run_key] = (res, metrics, wall)
            self._emit("run", f"study {study.id}: {p.label}", study.id, advance=1)
        records = []
        new_keys = {p.run_key for p in todo}
        for p in planned:
            records.append(self._record(p, study))
        if on_run is not None:
            written = set()
            for r in records:
                k = r.planned.run_key
                if k in new_keys and k not in written:
                    written.add(k)
                    on_run(r)
                    if r.run_folder is not None:
                        self._folders[k] = r.run_folder
        for r in records:
            if r.run_folder is None and r.planned.run_key in self._folders:
                r.run_folder = self._folders[r.planned.run_key]
        return records

    def _record(self, p: PlannedRun, study: Study) -> Record:
        robot = self.robots.robot(p.robot_ref)
        joints = tuple(robot.joint_names)
        if p.kind == "trajectory":
            traj = _trajectory(p.trajectory, robot)
            return Record(planned=p, robot_name=robot.name, joints=joints, status="ok", message="",
                          metrics=trajectory_metrics(traj, study.horizon), certificate={}, design_text="",
                          trajectory=traj)
        d = self._designs[p.design_key]
        cert = _cert_dict(d.certificate)
        if p.certify is not None:
            cert = self.lmi_certificate(p, study.id) | {"thesis_holds": cert["holds"], "thesis_eta": cert["eta"]}
        text = options_text(p.options)
        if p.kind == "design":
            return Record(planned=p, robot_name=robot.name, joints=joints, status="ok", message="", metrics={},
                          certificate=cert, design_text=text, trajectory=d.trajectory)
        res, metrics, wall = self._results[p.run_key]
        return Record(planned=p, robot_name=robot.name, joints=joints, status=res.status, message=res.message,
                      metrics=metrics, certificate=cert, design_text=text, result=res, trajectory=d.trajectory,
                      run_folder=self._folders.get(p.run_key), wall_time_s=wall)

    def _simulate_parallel(self, study: Study, todo: Sequence[PlannedRun]) -> dict[str, Any]:
        from concurrent.futures import ProcessPoolExecutor

        jobs = []
        for p in todo:
            d = self._designs[p.design_key]
            jobs.append((p.run_key, p.robot_ref, d, p.scenario))
        out = {}
        with ProcessPoolExecutor(max_workers=self.workers) as ex:
            for key, res, wall, caught in ex.map(_simulate_job, jobs):
                out[key] = (res, wall)
                for msg in caught:
                    self.warnings.setdefault(study.slug, set()).add(msg)
        return out

    def run(self, study: Study, quick: bool = False, planned: Sequence[PlannedRun] | None = None,
            on_run: Callable[[Record], None] | None = None) -> StudyResult:
        """Plan (unless given), execute and decide one study."""
        t0 = time.perf_counter()
        planned = self.plan(study, quick) if planned is None else planned
        records = self.execute(study, planned, on_run=on_run)
        claims = decide_claims(study, records, quick)
        notes = sorted(self.warnings.get(study.slug, set()))
        later = full_mode_claims(study) if quick else ()
        if later:
            notes.append(f"quick mode: claim{'s' if len(later) > 1 else ''} {', '.join(later)} "
                         "decided in the full run only (its cases are left out of quick mode)")
        self._emit("study", f"study {study.id} decided", study.id)
        return StudyResult(study=study, quick=quick, records=records, claims=claims, notes=notes,
                           wall_time_s=time.perf_counter() - t0)


_WORKER_MODELS: dict[str, Any] = {}


def _simulate_job(job):  # pragma: no cover - runs in a worker process
    from manipctl.description import load_robot
    from manipctl.dynamics.integrated import build_model
    from manipctl.simulation import simulate

    key, ref, d, scenario = job
    if ref not in _WORKER_MODELS:
        _WORKER_MODELS[ref] = build_model(load_robot(ref))
    t0 = time.perf_counter()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        res = simulate(_WORKER_MODELS[ref], d, scenario, d.trajectory)
    return key, res, time.perf_counter() - t0, [f"{w.category.__name__}: {w.message}" for w in caught]
