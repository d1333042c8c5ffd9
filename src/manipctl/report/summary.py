"""The summary figures at the top of the report: the answer of the whole reproduction at a glance.

Drawn from the records the studies already produced (metrics, effort split and certificates; nothing is
simulated or designed here), so :func:`manipctl.report.regenerate.regenerate_report` draws them again from
``records.json``:

``summary_a_error_vs_payload.png``
    max |e_q| per joint against the true payload, one line per law and baseline (every run of a study at
    the law's own settings, i.e. no varied parameter besides the payload), one row per arm and design
    range; the certified radius eta as a dashed segment over the design range where the design's
    certificate holds.
``summary_b_error_vs_effort.png``
    worst-joint max |e_q| against the feedback effort, one point per run (law and setting: every load and
    every varied parameter of every study): RMS of u_linear + RMS of u_robust of the worst joint, and the
    total variation of the feedback per second.
``summary_c_certificates.png``
    per law and arm (and design range and certificate): holds or not, and the certified radius eta where
    it holds.
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["SUMMARY_FILES", "certificate_cells", "effort_points", "payload_groups", "render_summary",
           "render_summary_figure", "summary_data"]

SUMMARY_FILES = ("summary_a_error_vs_payload.png", "summary_b_error_vs_effort.png", "summary_c_certificates.png")

#: One colour and marker per law (the baselines in grey and brown).
_LAW_STYLE = {"linear": ("0.45", "v"), "pd": ("0.65", "h"), "matched-linear": ("tab:brown", "D"),
              "local": ("tab:blue", "o"), "global": ("tab:orange", "s"), "hier1": ("tab:green", "^"),
              "hier2": ("tab:red", "P"), "centralized": ("tab:purple", "X"), "pd-gravity": ("0.2", "<"),
              "computed-torque": ("tab:olive", ">")}
_LAW_ORDER = tuple(_LAW_STYLE)
_LAW_NAME = {"linear": "linear baseline", "pd": "PD baseline", "matched-linear": "matched-gain linear",
             "local": "local", "global": "global", "hier1": "hierarchical M1", "hier2": "hierarchical M2",
             "centralized": "centralized", "pd-gravity": "PD + gravity", "computed-torque": "computed torque"}
_ROBOT_MARK = ("o", "s", "^", "D", "v", "P", "X", "<", ">", "h")


def _style(controller: str | None) -> tuple[str, str]:
    return _LAW_STYLE.get(controller or "", ("k", "*"))


def _plain(r) -> bool:
    """A run at its law's own settings: no varied parameter besides the payload."""
    return r.kind == "simulation" and set(r.params) <= {"payload"}


def _ff(r) -> bool:
    o = r.planned.options
    return bool(getattr(o, "feedforward", False))


def law_name(r) -> str:
    """The law as the summary names it: controller, ``+ ff`` with the feed-forward, and the literal thesis
    options where a case uses them (the same law under different case labels of different studies is one)."""
    name = _LAW_NAME.get(r.controller or "", r.controller or r.planned.case_label)
    if _ff(r):
        name += " + ff"
    if "literal" in r.planned.case_label.lower():
        name += ", literal thesis options"
    return name


def _scenario_key(r) -> str:
    sc = r.planned.scenario
    d = {} if sc is None else {k: v for k, v in sc.to_dict().items() if k != "payload"}
    return json.dumps(d, sort_keys=True, default=str)


def _range(r) -> tuple[float, float] | None:
    pr = r.planned.payload_range
    return None if pr is None else (float(pr[0]), float(pr[1]))


def _eta_joints(cert: dict, n: int) -> list[float] | None:
    """The certified radius per joint of a certificate that holds (None otherwise)."""
    if not cert or not cert.get("holds"):
        return None
    per = cert.get("eta_joints")
    if per is not None and len(per) == n and all(e is not None and math.isfinite(float(e)) for e in per):
        return [float(e) for e in per]
    eta = cert.get("eta")
    if eta is None or not math.isfinite(float(eta)) or eta <= 0:
        return None
    return [float(eta)] * n


def payload_groups(results: Sequence[Any]) -> list[dict]:
    """One group per law as it ran (same design and scenario apart from the payload), over every study.

    Each group: ``robot``, ``range``, ``controller``, ``ff``, ``label``, ``joints``, ``points`` (payload ->
    per-joint max |e_q|, ok runs), ``diverged`` (payloads), ``eta`` (per-joint tightest certified radius over
    the certificates of the group's records that hold, or None) and ``studies``. Of several groups with the
    same robot, design range and label (e.g. two horizons), the one with the most payloads is kept.
    """
    groups: dict[tuple, dict] = {}
    for res in results:
        for r in res.records:
            if not _plain(r):
                continue
            key = (r.planned.design_key, _scenario_key(r))
            g = groups.setdefault(key, {"robot": r.robot_name, "range": _range(r), "controller": r.controller,
                                        "ff": _ff(r), "labels": {}, "joints": list(r.joints), "points": {},
                                        "diverged": set(), "eta": None, "studies": set()})
            name = law_name(r)
            g["labels"][name] = g["labels"].get(name, 0) + 1
            g["studies"].add(res.study.id)
            p = float(r.params["payload"])
            if r.status == "ok" and r.metrics.get("max_e_q"):
                g["points"][p] = [abs(float(v)) for v in r.metrics["max_e_q"]]
            else:
                g["diverged"].add(p)
            eta = _eta_joints(r.certificate, len(r.joints))
            if eta is not None:
                g["eta"] = eta if g["eta"] is None else [min(a, b) for a, b in zip(g["eta"], eta)]
    best: dict[tuple, dict] = {}
    for g in groups.values():
        g["label"] = max(g["labels"], key=lambda k: (g["labels"][k], -len(k)))
        k = (g["robot"], g["range"], g["label"])
        n = len(g["points"]) + len(g["diverged"])
        if k not in best or n > len(best[k]["points"]) + len(best[k]["diverged"]):
            best[k] = g
    out = list(best.values())
    out.sort(key=lambda g: (g["robot"], g["range"] or (0, 0), _LAW_ORDER.index(g["controller"])
                            if g["controller"] in _LAW_ORDER else 99, g["ff"], g["label"]))
    return out


def effort_points(results: Sequence[Any]) -> list[dict]:
    """One point per ok run (each run once): worst-joint max |e_q| and the worst joint's feedback effort."""
    seen = set()
    out = []
    for res in results:
        for r in res.records:
            if r.kind != "simulation" or r.status != "ok" or r.planned.run_key in seen:
                continue
            m = r.metrics
            lin, rob, tv, err = (m.get(k) for k in ("rms_u_linear", "rms_u_robust", "tv_feedback_per_s", "max_e_q"))
            if not (lin and rob and tv and err):
                continue
            seen.add(r.planned.run_key)
            fb = [float(a) + float(b) for a, b in zip(lin, rob)]
            out.append({"robot": r.robot_name, "controller": r.controller, "ff": _ff(r), "label": r.label,
                        "study": res.study.id, "error": max(abs(float(v)) for v in err), "rms_feedback": max(fb),
                        "tv_feedback": max(float(v) for v in tv)})
    return out


def _cert_column(r) -> str:
    pr = _range(r)
    rng = "" if pr is None else f" {pr[0]:g}-{pr[1]:g} kg"
    c = r.certificate or {}
    kind = "invariant ellipsoid" if c.get("decay_rate") is not None or c.get("eta_joints") is not None \
        else "thesis condition"
    return f"{r.robot_name}{rng}\n{kind}"


def certificate_cells(results: Sequence[Any]) -> tuple[list[str], list[str], dict]:
    """(rows: law labels, columns: arm, design range and certificate, cells: (row, col) -> dict with ``holds``,
    ``eta`` (largest joint's certified radius, rad) and ``studies``). Designs at their law's own settings only
    (no varied parameter besides the payload); a design seen in several studies counts once per column."""
    cells: dict[tuple[str, str], dict] = {}
    rows: list[tuple] = []
    cols: list[str] = []
    for res in results:
        for r in res.records:
            if r.kind == "trajectory" or not set(r.params) <= {"payload"}:
                continue
            c = r.certificate or {}
            if r.controller is None:
                continue
            row = law_name(r)
            col = _cert_column(r)
            key = (row, col)
            rk = (_LAW_ORDER.index(r.controller) if r.controller in _LAW_ORDER else 99, _ff(r), row)
            if rk not in rows:
                rows.append(rk)
            if col not in cols:
                cols.append(col)
            eta = _eta_joints(c, len(r.joints))
            h = c.get("holds")  # None: the law has no robust certificate (the linear laws)
            cell = cells.setdefault(key, {"holds": h, "eta": None, "studies": set()})
            cell["studies"].add(res.study.id)
            if h is not None:
                cell["holds"] = bool(cell["holds"]) or bool(h)
            if eta is not None:
                e = max(eta)
                cell["eta"] = e if cell["eta"] is None else min(cell["eta"], e)
    rows.sort()
    cols.sort()
    return [r[2] for r in rows], cols, cells


# ------------------------------------------------------------------------------------------------
# drawing
# ------------------------------------------------------------------------------------------------
def _log_axis(ax, which: str) -> None:
    from manipctl.report.plots import plain_log_axis

    plain_log_axis(ax.yaxis if which == "y" else ax.xaxis)


#: Panels per row of summary A when an arm has more joints than this: its joints wrap onto further rows.
_FIG_A_COLUMNS = 4


def _fig_a_layout(blocks: list[tuple[tuple, list[str]]]) -> tuple[int, list[int]]:
    """(columns, first panel row of each block) for blocks of (arm, its joint names): every arm gets its own
    joint layout; with at most :data:`_FIG_A_COLUMNS` joints on every arm one row per arm (as many columns as
    the largest arm has joints), otherwise :data:`_FIG_A_COLUMNS` columns and an arm's joints wrap."""
    most = max(len(j) for _, j in blocks)
    ncols = most if most <= _FIG_A_COLUMNS else _FIG_A_COLUMNS
    starts, row = [], 0
    for _, joints in blocks:
        starts.append(row)
        row += max(1, math.ceil(len(joints) / ncols))
    return ncols, starts + [row]


def _fig_a(data, plt):
    groups = data["groups"]
    rows = list(dict.fromkeys((g["robot"], g["range"]) for g in groups))
    if not rows:
        return None, 0
    # each arm (and design range) is drawn with its own joints: a report may hold 3-, 6- and 7-joint arms
    blocks = []
    for key in rows:
        gs = [g for g in groups if (g["robot"], g["range"]) == key]
        blocks.append((key, max((g["joints"] for g in gs), key=len)))
    ncols, starts = _fig_a_layout(blocks)
    nrows = starts[-1]
    fig, axes = plt.subplots(nrows, ncols, figsize=(max(11.0, 2.6 * ncols + 2.6), 1.2 + 2.9 * nrows), squeeze=False,
                             layout="constrained")
    used = set()
    seen_eta = False
    n_lines = 0
    for b, ((robot, rng), joints) in enumerate(blocks):
        gs = [g for g in groups if (g["robot"], g["range"]) == (robot, rng)]
        certified = [g for g in gs if g["eta"] is not None]
        panels = [axes[starts[b] + j // ncols, j % ncols] for j in range(len(joints))]
        for j, jn in enumerate(joints):
            ax = panels[j]
            used.add(id(ax))
            if j:
                ax.sharey(panels[0])  # one error scale per arm
            for k, g in enumerate(gs):
                color, marker = _style(g["controller"])
                xs = sorted(x for x in g["points"] if j < len(g["points"][x]))
                if not xs:
                    continue
                ys = [g["points"][x][j] * 1e3 for x in xs]
                ax.plot(xs, ys, color=color, marker=marker, ms=6 - 0.4 * (k % 4), mfc="none" if g["ff"] else color,
                        linestyle="-" if g["ff"] else "--", lw=1.1, label=g["label"])
                if g["eta"] is not None and g["range"] is not None and j < len(g["eta"]):
                    ax.hlines(g["eta"][j] * 1e3, g["range"][0], g["range"][1], colors=color, linestyles=":", lw=1.6,
                              label=f"certified η, {g['label']}")
                    seen_eta = True
            ax.set_yscale("log")
            _log_axis(ax, "y")
            if rng is not None:
                pad = 0.04 * (rng[1] - rng[0])
                ax.set_xlim(rng[0] - pad, rng[1] + pad)
            head = (f"{robot}, designed for {rng[0]:g}–{rng[1]:g} kg\n" if rng else f"{robot}\n") if j == 0 else "\n"
            ax.set_title(f"{head}joint {j + 1}: {jn}", fontsize=8.5, loc="left")
            ax.set_xlabel("true payload [kg]")
            if j % ncols == 0:
                ax.set_ylabel("max |position error| [mrad]")
            else:
                ax.tick_params(labelleft=False)  # the scale of the row's first panel
            if j == len(joints) - 1 and not certified:
                ax.text(0.98, 0.03, "no certificate holds", transform=ax.transAxes, ha="right", va="bottom",
                        fontsize=7.5, color="0.3")
        h, lab = panels[0].get_legend_handles_labels()
        n_lines += len(lab)
        if len(joints) < ncols:  # in the free cell beside the arm's last joint
            axes[starts[b], len(joints)].legend(h, lab, loc="upper left", bbox_to_anchor=(0.0, 1.0), fontsize=7,
                                                framealpha=0.95, borderaxespad=0.0)
        else:  # outside the data, right of the arm's first row
            axes[starts[b], -1].legend(h, lab, loc="upper left", bbox_to_anchor=(1.03, 1.0), fontsize=7,
                                       framealpha=0.95, borderaxespad=0.0)
    for ax in axes.flat:
        if id(ax) not in used:
            ax.set_axis_off()  # an arm with fewer joints than the columns (its legend may still sit here)
    fig.suptitle("Summary A: max |position error| per joint against the true payload, every law and baseline"
                 + ("\ndotted: the certified radius η over the design range, where a certificate holds"
                    if seen_eta else ""), x=0.01, ha="left", fontsize=10)
    return fig, n_lines


def _fig_b(data, plt):
    pts = data["points"]
    if not pts:
        return None, 0
    robots = list(dict.fromkeys(p["robot"] for p in pts))
    fig, axes = plt.subplots(1, 2, figsize=(11.0, 4.8), layout="constrained", sharey=True)
    for ax, xkey, xlab in ((axes[0], "rms_feedback", "feedback effort: RMS u_linear + RMS u_robust [V]"),
                           (axes[1], "tv_feedback", "feedback total variation per second [V/s]")):
        for p in pts:
            color, _ = _style(p["controller"])
            marker = _ROBOT_MARK[robots.index(p["robot"]) % len(_ROBOT_MARK)]
            ax.plot([p[xkey]], [p["error"] * 1e3], marker=marker, ms=5.5, color=color,
                    mfc="none" if p["ff"] else color, alpha=0.85, linestyle="none")
        ax.set_xscale("log")
        ax.set_yscale("log")
        _log_axis(ax, "x")
        _log_axis(ax, "y")
        ax.set_xlabel(xlab)
        ax.grid(True, which="both", alpha=0.25)
    axes[0].set_ylabel("worst-joint max |position error| [mrad]")
    from matplotlib.lines import Line2D

    laws = [c for c in _LAW_ORDER if any(p["controller"] == c for p in pts)]
    handles = [Line2D([], [], color=_style(c)[0], marker="o", linestyle="none", label=_LAW_NAME[c]) for c in laws]
    handles += [Line2D([], [], color="k", marker=_ROBOT_MARK[k % len(_ROBOT_MARK)], mfc="none", linestyle="none",
                       label=f"{rb}") for k, rb in enumerate(robots)]
    handles += [Line2D([], [], color="k", marker="o", mfc="none", linestyle="none", label="hollow: with feed-forward"),
                Line2D([], [], color="k", marker="o", linestyle="none", label="filled: no feed-forward")]
    fig.legend(handles=handles, loc="outside right upper", fontsize=7.5, framealpha=0.95)
    fig.suptitle(f"Summary B: tracking error against feedback effort, {len(pts)} runs (one point per law and "
                 "setting, worst joint)", x=0.01, ha="left", fontsize=10)
    return fig, len(pts)


def _fig_c(data, plt):
    rows, cols, cells = data["cert_rows"], data["cert_cols"], data["cells"]
    if not rows:
        return None, (0, 0)
    from matplotlib.patches import Rectangle

    fig, ax = plt.subplots(figsize=(max(7.0, 2.2 + 1.75 * len(cols)), 1.4 + 0.42 * len(rows)), layout="constrained")
    n_hold = 0
    for i, row in enumerate(rows):
        for j, col in enumerate(cols):
            c = cells.get(f"{row}\t{col}")
            if c is None:
                face, text = "#f4f4f4", "not computed"
            elif c["holds"] is None:
                face, text = "#e6e6e6", "no robust certificate\n(a linear law)"
            elif c["holds"]:
                n_hold += 1
                face = "#cfe9cf"
                text = "holds" + (f"\nη ≤ {c['eta'] * 1e3:.3g} mrad" if c["eta"] is not None else "")
            else:
                face, text = "#f4cccc", "does not hold"
            ax.add_patch(Rectangle((j, i), 1, 1, facecolor=face, edgecolor="white", lw=2))
            ax.text(j + 0.5, i + 0.5, text, ha="center", va="center", fontsize=7.5,
                    color="0.45" if c is None or c["holds"] is None else "black")
    ax.set_xlim(0, len(cols))
    ax.set_ylim(len(rows), 0)
    ax.set_xticks([j + 0.5 for j in range(len(cols))], cols, fontsize=7.5)
    ax.xaxis.tick_top()
    ax.set_yticks([i + 0.5 for i in range(len(rows))], rows, fontsize=7.5)
    ax.tick_params(length=0)
    ax.grid(False)
    for s in ax.spines.values():
        s.set_visible(False)
    fig.suptitle("Summary C: certificates per law and arm (η: the largest joint's certified radius)", x=0.01,
                 ha="left", fontsize=10)
    return fig, (n_hold, len(cells))


def summary_data(results: Sequence[Any]) -> dict:
    """What the summary figures draw, as plain (picklable) data: ``groups`` (:func:`payload_groups`), ``points``
    (:func:`effort_points`), ``cert_rows``, ``cert_cols`` and ``cells`` (:func:`certificate_cells`, keyed
    ``row\\tcol``)."""
    groups = payload_groups(results)
    for g in groups:
        g["diverged"] = sorted(g["diverged"])
        g["studies"] = sorted(g["studies"])
        g.pop("labels", None)
    rows, cols, cells = certificate_cells(results)
    return {"groups": groups, "points": effort_points(results), "cert_rows": rows, "cert_cols": cols,
            "cells": {f"{r}\t{c}": dict(v, studies=sorted(v["studies"])) for (r, c), v in cells.items()}}


def render_summary_figure(name: str, data: dict, path: str | Path) -> dict | None:
    """Draw the summary figure ``name`` (one of :data:`SUMMARY_FILES`) from :func:`summary_data` into the PNG
    ``path``; its description (``file``, ``path``, ``title``, ``caption``), or None without data."""
    from manipctl.report.plots import _plt, _style as _rc, save_figure

    import matplotlib

    plt = _plt()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    make = dict(zip(SUMMARY_FILES, (_fig_a, _fig_b, _fig_c)))[name]
    with matplotlib.rc_context(_rc()):
        fig, info = make(data, plt)
        if fig is None:
            return None
        outside = save_figure(fig, path, plt)
    return {"file": path.name, "path": str(path), "title": _TITLES[name], "caption": _caption(name, data, info),
            "text_outside_canvas": outside}


def render_summary(results: Sequence[Any], fig_dir: str | Path) -> list[dict]:
    """Draw every summary figure of ``results`` into ``fig_dir`` (in this process); their descriptions."""
    data = summary_data(results)
    out = [render_summary_figure(n, data, Path(fig_dir) / n) for n in SUMMARY_FILES]
    return [o for o in out if o is not None]


_TITLES = {SUMMARY_FILES[0]: "max |e| per joint against the payload, every law and baseline",
           SUMMARY_FILES[1]: "tracking error against feedback effort",
           SUMMARY_FILES[2]: "certificates per law and arm"}


def _caption(name: str, data: dict, info) -> str:
    if name == SUMMARY_FILES[0]:
        groups = data["groups"]
        div = sorted({g["label"] for g in groups if g["diverged"]})
        studies = sorted({s for g in groups for s in g["studies"]})
        text = (f"Every law and baseline at its own settings (no varied parameter besides the payload), from the "
                f"runs of studies {', '.join(map(str, studies))}; one line per law as it ran (same design and "
                "scenario), filled markers and dashed lines without the feed-forward, hollow markers and solid "
                "lines with it; coinciding lines (the local and global laws equal the matched-gain linear law "
                "within 1 %) are told apart by their markers. The designs were made once for their design "
                "range and never told the true payload.")
        if div:
            text += f" Runs that diverged are not drawn ({'; '.join(div)})."
        return text
    if name == SUMMARY_FILES[1]:
        return (f"{info} runs of every study (each run once; diverged runs left out): the worst joint's max "
                "|position error| against the worst joint's RMS u_linear + RMS u_robust (an upper bound of the "
                "feedback's RMS, u - u_ff) and against the total variation of the feedback per second "
                "(chattering). Colour: the law; marker: the arm; hollow: with the decentralized feed-forward, filled: "
                "without it.")
    n_hold, n = info
    return (f"{n} law/arm/certificate combinations at the laws' own settings, {n_hold} certified (the linear laws "
            "have no robust certificate). 'thesis "
            "condition': the thesis's sufficient condition (λ_min of the test matrix > 0, docs/methods.md §11); "
            "'invariant ellipsoid': the LMI certificate of study 18 (docs/certificates.md), present only when "
            "study 18 ran. η is the certified radius of the largest joint; grey: not computed for that law.")
