"""The parameters a study report rests on: robots, designs, operating regions and scenarios.

:func:`collect_parameters` gathers them from the objects the runner used (the :class:`Robot` through
:func:`manipctl.description.robot_to_dict`, each design's ``to_dict()``, each run's ``Scenario.to_dict()``;
nothing is recomputed) into a JSON-ready dict, written as ``parameters.json`` in the study folder.
:func:`parameter_tables` turns that dict into the tables of the report's *Parameters* section, so the
section can be rendered again from ``parameters.json`` alone.

Units: SI (m, kg, kg m^2, ohm, H, N m/A, V s/rad, V, s); gains as the design reports them.
"""

from __future__ import annotations

import json
from collections.abc import Callable, Sequence
from typing import Any

from manipctl.report.numbers import column_scale, fmt, fmt_matrix, fmt_scaled, fmt_vector
from manipctl.results.flags import beyond_rating, payload_beyond_rating

__all__ = ["PARAMETERS_FILE", "collect_parameters", "design_ids", "parameter_tables"]

PARAMETERS_FILE = "parameters.json"

#: Keys of a design's to_dict() that the design tables show in their own columns (other keys with small
#: numeric values, e.g. a coordinator's gain matrix, are listed as extras).
_STANDARD_DESIGN_KEYS = {"controller", "kernel", "robot", "bounds_mode", "options", "subsystems", "test_matrix_name",
                         "test_matrix", "test_matrix_min_eig", "certificate_holds", "eta", "certificate",
                         "rho_gain_matrix", "decomposition", "trajectory"}
_SUBSYSTEM_KEYS = ("name", "b_nominal", "b_min", "b_max", "K", "P", "eps", "q", "beta", "rho1", "layer_gain",
                   "closed_loop_poles")


def _robot_params(robot) -> dict:
    from manipctl.description import robot_to_dict

    d = robot_to_dict(robot)
    return {"name": robot.name, "origin": robot.origin, "content_hash": robot.content_hash(),
            "gravity": d.get("gravity"), "joints": d.get("joints"), "payload": d.get("payload")}


def _small_numeric(v: Any, limit: int = 64) -> bool:
    """A number, vector or matrix (at most two levels of lists) of at most ``limit`` numbers."""
    def depth(x):
        return 1 + max((depth(y) for y in x), default=0) if isinstance(x, (list, tuple)) else 0

    if depth(v) > 2:
        return False

    def count(x):
        if isinstance(x, (list, tuple)):
            n = 0
            for y in x:
                c = count(y)
                if c is None:
                    return None
                n += c
            return n
        return 1 if isinstance(x, (int, float)) and not isinstance(x, bool) else None

    c = count(v)
    return c is not None and 0 < c <= limit


def _design_params(design, label: str) -> dict:
    d = design.to_dict()
    dec = d.get("decomposition") or {}
    subs = []
    for s in d.get("subsystems") or []:
        subs.append({k: s.get(k) for k in _SUBSYSTEM_KEYS if k in s})
    extras = {k: v for k, v in d.items() if k not in _STANDARD_DESIGN_KEYS and _small_numeric(v)}
    if _small_numeric(d.get("rho_gain_matrix")):
        extras["rho_gain_matrix"] = d["rho_gain_matrix"]
    return {"label": label, "controller": d.get("controller"), "kernel": d.get("kernel"), "robot": d.get("robot"),
            "bounds_mode": d.get("bounds_mode"), "options": d.get("options"), "subsystems": subs,
            "region": dec.get("region"), "certificate_holds": d.get("certificate_holds"), "eta": d.get("eta"),
            "extras": extras}


def collect_parameters(results: Sequence[Any], robot_of: Callable[[str], Any], design_of: Callable[[str], Any]) -> dict:
    """Robots, designs (one entry per distinct design, with the studies that use it) and scenarios (per
    study, one row per distinct scenario apart from the payload) of ``results``.

    ``robot_of(ref)`` returns the robot of a planned run's ``robot_ref``; ``design_of(design_key)`` the
    design object the runner built.
    """
    from manipctl.report.study_report import _design_label

    robots: dict[str, dict] = {}
    designs: dict[str, dict] = {}
    scenarios = []
    for res in results:
        for r in res.records:
            p = r.planned
            robot = robot_of(p.robot_ref)
            if robot.name not in robots:
                robots[robot.name] = _robot_params(robot)
            if r.kind == "trajectory" or p.design_key is None:
                continue
            if p.design_key not in designs:
                entry = _design_params(design_of(p.design_key), _design_label(r))
                entry["id"] = f"D{len(designs) + 1}"
                entry["payload_range"] = None if p.payload_range is None else list(p.payload_range)
                entry["studies"] = []
                entry["cases"] = []
                designs[p.design_key] = entry
            e = designs[p.design_key]
            if res.study.id not in e["studies"]:
                e["studies"].append(res.study.id)
            tag = f"{res.study.id}:{p.case}"
            if tag not in e["cases"]:
                e["cases"].append(tag)
        groups: dict[str, dict] = {}
        for r in res.records:
            if r.kind != "simulation" or r.planned.scenario is None:
                continue
            sc = r.planned.scenario.to_dict()
            payload = sc.pop("payload", None)
            key = json.dumps(sc, sort_keys=True, default=str)
            g = groups.setdefault(key, {"study": res.study.id, "scenario": sc, "payloads": [], "cases": [],
                                        "designs": []})
            if payload is not None and payload not in g["payloads"]:
                g["payloads"].append(payload)
            if r.case not in g["cases"]:
                g["cases"].append(r.case)
            did = designs[r.planned.design_key]["id"]
            if did not in g["designs"]:
                g["designs"].append(did)
        scenarios += list(groups.values())
    return {"robots": robots, "designs": list(designs.values()), "scenarios": scenarios,
            "ratings": _rating_rows(results, robot_of)}


def _rating_rows(results: Sequence[Any], robot_of: Callable[[str], Any]) -> list[dict]:
    """Per robot and true payload: the runs, the largest peak motor torque ``K_a |i_a|`` per joint over the runs
    that finished (``ok``), and how many of those exceed a motor's torque rating (``rated_torque``, else
    ``peak_torque``: :attr:`~manipctl.description.robot.Motor.torque_rating`); a run shared by several
    studies counts once."""
    import math

    seen: set = set()
    rows: dict[tuple, dict] = {}
    for res in results:
        for r in res.records:
            p = r.planned
            if r.kind != "simulation" or p.scenario is None or p.run_key in seen:
                continue
            seen.add(p.run_key)
            robot = robot_of(p.robot_ref)
            payload = float(p.scenario.payload)
            row = rows.setdefault((robot.name, payload), {
                "robot": robot.name, "payload": payload, "rated_payload": robot.payload.rated_mass,
                "joints": [j.name for j in robot.joints], "rating": [j.motor.torque_rating for j in robot.joints],
                "runs": 0, "runs_ok": 0, "runs_beyond": 0, "peak_torque": [None] * robot.n})
            row["runs"] += 1
            if r.status != "ok":
                continue
            row["runs_ok"] += 1
            peaks = r.metrics.get("peak_torque") or []
            beyond = False
            for k, v in enumerate(peaks[:robot.n]):
                if v is None or not math.isfinite(float(v)):
                    continue
                cur = row["peak_torque"][k]
                row["peak_torque"][k] = float(v) if cur is None else max(cur, float(v))
                beyond = beyond or beyond_rating(v, row["rating"][k])
            row["runs_beyond"] += int(beyond)
    return sorted(rows.values(), key=lambda d: (d["robot"], d["payload"]))


def _rating_verdict(d: dict) -> str:
    parts = []
    rated = d.get("rated_payload")
    if payload_beyond_rating(d["payload"], rated):
        parts.append(f"beyond the rated payload {fmt(rated)} kg")
    over = [j for j, t, lim in zip(d["joints"], d["peak_torque"], d["rating"]) if beyond_rating(t, lim)]
    if over:
        parts.append(f"motor torque beyond its rating on {', '.join(over)} in {d['runs_beyond']} of "
                     f"{d['runs_ok']} finished runs")
    if not parts:
        known = rated is not None or any(lim is not None for lim in d["rating"])
        return "within the ratings" if known else "no rating in the robot file"
    return "; ".join(parts)


def design_ids(parameters: dict, study_id: int) -> list[str]:
    """The ids (D1, ...) of the designs a study uses."""
    return [d["id"] for d in parameters.get("designs", []) if study_id in d.get("studies", [])]


# ------------------------------------------------------------------------------------------------
# tables
# ------------------------------------------------------------------------------------------------
def _column_format(rows: list[list[Any]], numeric_cols: Sequence[int]) -> list[list[str]]:
    """Cells as text; numeric columns against their column's scale (round-off printed as 0)."""
    scales = {c: column_scale(r[c] for r in rows) for c in numeric_cols}
    out = []
    for r in rows:
        cells = []
        for c, v in enumerate(r):
            if c in scales and not isinstance(v, str):
                cells.append(fmt_scaled(v, scales[c]))
            elif isinstance(v, str):
                cells.append(v)
            else:
                cells.append(fmt(v))
        out.append(cells)
    return out


def _range_text(pair: Any) -> str:
    if not isinstance(pair, (list, tuple)) or len(pair) != 2:
        return fmt(pair) if not isinstance(pair, (list, tuple)) else fmt_vector(pair)
    return f"{fmt(pair[0])} .. {fmt(pair[1])}"


def _robot_tables(name: str, rob: dict) -> list[dict]:
    joints = rob.get("joints") or []
    link_rows, motor_rows = [], []
    for j in joints:
        dh, link, mot, lim = j.get("dh", {}), j.get("link", {}), j.get("motor", {}), j.get("limits", {})
        inertia = link.get("inertia") or {}
        link_rows.append([j.get("name", ""), dh.get("a"), dh.get("alpha"), dh.get("d"), dh.get("offset"),
                          link.get("mass"), fmt_vector(link.get("com")),
                          fmt_vector([inertia.get(k) for k in ("xx", "yy", "zz")]),
                          fmt_vector([inertia.get(k) for k in ("xy", "yz", "xz")]),
                          _range_text(lim.get("q")), _range_text(lim.get("qd"))])
        motor_rows.append([j.get("name", ""), mot.get("resistance"), mot.get("inductance"), mot.get("torque_constant"),
                           mot.get("back_emf_constant"), mot.get("rotor_inertia"), mot.get("viscous_friction"),
                           mot.get("gear_ratio"), mot.get("voltage_limit"),
                           mot.get("rated_torque", mot.get("peak_torque"))])
    pay = rob.get("payload") or {}
    extra = [f"{k} = {fmt_vector(v) if isinstance(v, (list, tuple)) else fmt(v)}" for k, v in pay.items()
             if k not in ("mass_range", "com")]
    rated = next((pay[k] for k in ("rated", "rated_mass", "rated_payload") if k in pay), None)
    note = (f"{rob.get('origin', '')} (content sha256 {str(rob.get('content_hash', ''))[:16]}…); payload "
            f"{_range_text(pay.get('mass_range'))} kg at ({fmt_vector(pay.get('com'))}) m in the last frame"
            + ("" if rated is None else f"; rated payload {fmt(rated)} kg")
            + ("" if not extra else "; " + "; ".join(e for e in extra if not e.startswith("rated")))
            + f"; gravity ({fmt_vector(rob.get('gravity'))}) m/s².")
    return [
        {"title": f"Robot {name}: links (standard D-H)", "note": note,
         "header": ("joint", "a [m]", "alpha [rad]", "d [m]", "offset [rad]", "mass [kg]", "COM [m]",
                    "I_xx, I_yy, I_zz [kg m²]", "I_xy, I_yz, I_xz [kg m²]", "q limits [rad]", "qd limits [rad/s]"),
         "rows": _column_format(link_rows, (1, 2, 3, 4, 5))},
        {"title": f"Robot {name}: motors and gears", "note": "",
         "header": ("joint", "R_a [Ω]", "L_a [H]", "K_t [N m/A]", "K_b [V s/rad]", "J_m [kg m²]", "B_m [N m s/rad]",
                    "gear ratio", "voltage limit [V]", "torque rating [N m]"),
         "rows": _column_format(motor_rows, tuple(range(1, 10)))},
    ]


def _region_text(reg: dict | None) -> str:
    if not reg:
        return "–"
    parts = []
    for k, unit in (("q", "rad"), ("qd", "rad/s"), ("qdd", "rad/s²")):
        if reg.get(k) is not None:
            parts.append(f"{k} ∈ " + " × ".join(f"[{fmt(a)}, {fmt(b)}]" for a, b in reg[k]) + f" {unit}")
    if reg.get("payload") is not None:
        parts.append(f"payload {_range_text(reg['payload'])} kg")
    return "; ".join(parts)


_OPTION_SKIP = {"controller"}


def _options_text(opts: dict | None) -> str:
    if not opts:
        return "–"
    out = []
    for k, v in opts.items():
        if k in _OPTION_SKIP:
            continue
        if isinstance(v, (list, tuple)):
            out.append(f"{k} = ({fmt_vector(v)})")
        elif isinstance(v, float):
            out.append(f"{k} = {fmt(v)}")
        else:
            out.append(f"{k} = {v}")
    return "; ".join(out)


def _poles_text(poles: Any) -> str:
    if not poles:
        return "–"
    out = []
    for p in poles:
        if isinstance(p, (list, tuple)) and len(p) == 2:
            re_, im = p
            scale = max(abs(re_), abs(im))
            im_s = fmt_scaled(im, scale)
            out.append(fmt_scaled(re_, scale) if im_s == "0" else f"{fmt_scaled(re_, scale)}{'+' if im >= 0 else '−'}"
                       f"{fmt(abs(im))}j")
        else:
            out.append(fmt(p))
    return ", ".join(out)


def _extras_text(extras: dict) -> str:
    out = []
    for k, v in extras.items():
        if not _small_numeric(v):
            continue
        if isinstance(v, (list, tuple)) and v and isinstance(v[0], (list, tuple)):
            out.append(f"{k} = {fmt_matrix(v)}")
        elif isinstance(v, (list, tuple)):
            out.append(f"{k} = ({fmt_vector(v)})")
        else:
            out.append(f"{k} = {fmt(v)}")
    return "; ".join(out) or "–"


def parameter_tables(parameters: dict) -> list[dict]:
    """The Parameters section's tables (``{"title", "header", "rows", "note"}``, cells as text)."""
    tables: list[dict] = []
    for name, rob in (parameters.get("robots") or {}).items():
        tables += _robot_tables(name, rob)
    designs = parameters.get("designs") or []
    regions: list[str] = []
    design_rows = []
    for d in designs:
        reg = _region_text(d.get("region"))
        if reg not in regions:
            regions.append(reg)
        design_rows.append([d["id"], d.get("label", ""), f"{d.get('controller')} ({d.get('kernel') or '–'})",
                            d.get("bounds_mode") or "–", f"{d.get('robot')}, {_range_text(d.get('payload_range'))} kg",
                            f"R{regions.index(reg) + 1}", ", ".join(str(s) for s in d.get("studies", [])),
                            _options_text(d.get("options")), _extras_text(d.get("extras") or {})])
    if regions:
        tables.append({"title": "Operating regions of the designs", "header": ("region", "bounds"),
                       "rows": [[f"R{k + 1}", r] for k, r in enumerate(regions)],
                       "note": "The region each design's bounds were computed over (trajectory envelope; "
                               "docs/methods.md §3.2)."})
    if design_rows:
        tables.append({"title": "Designs", "header": ("design", "label", "controller (kernel)", "bounds mode",
                                                       "robot, design payload range", "region", "studies",
                                                       "options", "other gains"),
                       "rows": design_rows,
                       "note": "Every distinct design of the report (a design shared by several studies is "
                               "listed once). Options as passed to the design (DesignOptions, docs/design.md)."})
        sub_rows = []
        for d in designs:
            for s in d.get("subsystems") or []:
                sub_rows.append([d["id"], s.get("name", ""), s.get("b_min"), s.get("b_max"), s.get("b_nominal"),
                                 fmt_vector(s.get("K"), scale=0.0), fmt_matrix(s.get("P"), roundoff=False), s.get("eps"), s.get("q"),
                                 s.get("beta"), s.get("rho1"), s.get("layer_gain"),
                                 _poles_text(s.get("closed_loop_poles"))])
        tables.append({"title": "Designs: per joint", "header": ("design", "joint", "b_min", "b_max", "b_nominal",
                                                                  "K_i", "P_i", "eps_i", "q_i", "beta_i", "rho_i",
                                                                  "layer gain", "closed-loop poles"),
                       "rows": _column_format(sub_rows, (2, 3, 4, 7, 8, 9, 10, 11)),
                       "note": "b_min / b_max: the input-gain bounds the design used; K_i: state-feedback gains; "
                               "P_i: the Lyapunov matrix; eps_i: boundary layer; rho_i: robust gain; layer gain: "
                               "the sampling-aware layer's gain (0 for a constant layer)."})
    sc_rows = []
    for g in parameters.get("scenarios") or []:
        sc = g["scenario"]
        noise = (sc.get("noise_q"), sc.get("noise_qd"), sc.get("noise_qdd"))
        noise_text = "none" if all(not x for x in noise if not isinstance(x, (list, tuple))) and not any(
            isinstance(x, (list, tuple)) for x in noise) else " / ".join(
            fmt_vector(x) if isinstance(x, (list, tuple)) else fmt(x) for x in noise)
        pert = sc.get("perturbation")
        other = {k: v for k, v in sc.items() if k in ("payload_change", "parameter_scale", "initial_state",
                                                      "quantization", "divergence_velocity", "divergence_current")
                 and v is not None}
        sc_rows.append([str(g["study"]), ", ".join(g["cases"]), ", ".join(g["designs"]),
                        fmt_vector(sorted(g["payloads"])), sc.get("step"), sc.get("control_period"),
                        "design's" if sc.get("coordinator_period") is None else fmt(sc.get("coordinator_period")),
                        sc.get("duration"),
                        "none" if sc.get("voltage_limit") is None else (
                            fmt_vector(sc["voltage_limit"]) if isinstance(sc["voltage_limit"], (list, tuple))
                            else fmt(sc["voltage_limit"])),
                        noise_text, "yes" if sc.get("delay") else "no",
                        "none" if pert is None else (fmt_matrix(pert) if isinstance(pert, (list, tuple)) else fmt(pert)),
                        sc.get("divergence_error"), sc.get("seed"),
                        "; ".join(f"{k} = {json.dumps(v)}" for k, v in other.items()) or "–"])
    rating_rows = [[d["robot"], fmt(d["payload"]), "–" if d["rated_payload"] is None else fmt(d["rated_payload"]),
                    f"{d['runs_ok']} / {d['runs']}", fmt_vector(d["peak_torque"]), fmt_vector(d["rating"]),
                    _rating_verdict(d)] for d in parameters.get("ratings") or []]
    if rating_rows:
        tables.append({"title": "Payloads against the arm's ratings",
                       "header": ("robot", "payload [kg]", "rated payload [kg]", "finished / runs",
                                  "largest peak motor torque [N m]", "motor torque rating [N m]", "verdict"),
                       "rows": rating_rows,
                       "note": "Per robot and true payload, over every run of the report (finished runs only for "
                               "the torques): the largest peak motor torque K_a |i_a| per joint against the motor's "
                               "rating (the robot file's rated_torque, else peak_torque) and the payload against the "
                               "arm's rated payload. The ratings are reported, not enforced: the thesis's case "
                               "studies assume an unlimited drive, so their 10 and 20 kg runs on the PUMA arms are "
                               "beyond the arm's rating (docs/robot-files.md)."})
    if sc_rows:
        tables.append({"title": "Scenarios", "header": ("study", "cases", "designs", "payloads [kg]", "step [s]",
                                                         "control period [s]", "coordinator period [s]", "horizon [s]",
                                                         "voltage limit [V]", "noise q / qd / qdd", "delay",
                                                         "perturbation E", "divergence error [rad]", "seed", "other"),
                       "rows": [[c if isinstance(c, str) else fmt(c) for c in r] for r in sc_rows],
                       "note": "One row per study and distinct scenario (apart from the true payload). "
                               "Coordinator period \"design's\": the design's T_c (see its options)."})
    return tables
