"""Figures of the case studies (matplotlib, Agg backend, imported lazily; nothing is ever shown).

One PNG per figure spec of a study (:class:`manipctl.studies.spec.FigureSpec`), named after the thesis
figure it reproduces (``fig4_05_linear_error_0kg.png``). Every figure is meant to be read without the
report's text: its title says the thesis figure, the quantity, the robot, the controller(s) and the
load(s); axes carry units (errors in mrad, inputs in V); each line is in the legend; a dotted line
marks the end of the move (the hold that follows shows the steady-state error) and dashed grey lines
the supply limit on voltage plots.

Kinds
-----
``timeseries``  one panel per joint, one line per selected run (``e_q``, ``e_qd``, ``e_qdd``, ``u``, ...)
``response``    as ``timeseries`` for ``q``/``qd``/``qdd`` with the desired motion dashed in black
``trajectory``  the desired ``q_d``/``qd_d``/``qdd_d`` of a trajectory case, all joints in one panel
``trend``       metrics against the varied parameter (one panel per metric, one line per joint)
``bar``         metrics of the selected runs, grouped by joint (one panel per metric)
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["DPI", "METRIC_LABELS", "VARIABLES", "figure_title", "render_figure"]

#: Characters per title line before it wraps.
_TITLE_WIDTH = 100
#: Resolution of the PNGs (dots per inch); the figures are 8 in wide -> 880 px.
DPI = 110

#: variable -> (quantity, scale from SI, unit)
VARIABLES: dict[str, tuple[str, float, str]] = {
    "e_q": ("position tracking error q − q_d", 1e3, "mrad"),
    "e_qd": ("velocity tracking error q̇ − q̇_d", 1e3, "mrad/s"),
    "e_qdd": ("acceleration tracking error q̈ − q̈_d", 1.0, "rad/s²"),
    "u": ("control input (armature voltage)", 1.0, "V"),
    "q": ("position response", 1.0, "rad"),
    "qd": ("velocity response", 1.0, "rad/s"),
    "qdd": ("acceleration response", 1.0, "rad/s²"),
    "i_a": ("armature current", 1.0, "A"),
    "coord": ("coordinator correction (held between samples)", 1.0, "V"),
    "q_d": ("desired joint position", 1.0, "rad"),
    "qd_d": ("desired joint velocity", 1.0, "rad/s"),
    "qdd_d": ("desired joint acceleration", 1.0, "rad/s²"),
}
_DESIRED = {"q": "q_d", "qd": "qd_d", "qdd": "qdd_d"}
_SHORT = {"e_q": "position error", "e_qd": "velocity error", "e_qdd": "accel. error", "u": "voltage u",
          "q": "position", "qd": "velocity", "qdd": "acceleration", "i_a": "current", "coord": "coordinator u_U"}

#: metric -> (axis label, scale from SI, unit)
METRIC_LABELS: dict[str, tuple[str, float, str]] = {
    "max_e_q": ("max |position error|", 1e3, "mrad"),
    "rms_e_q": ("RMS position error", 1e3, "mrad"),
    "final_e_q": ("final position error", 1e3, "mrad"),
    "max_e_qd": ("max |velocity error|", 1e3, "mrad/s"),
    "rms_e_qd": ("RMS velocity error", 1e3, "mrad/s"),
    "final_e_qd": ("final velocity error", 1e3, "mrad/s"),
    "max_e_qdd": ("max |acceleration error|", 1.0, "rad/s²"),
    "rms_e_qdd": ("RMS acceleration error", 1.0, "rad/s²"),
    "max_u": ("max |u|", 1.0, "V"),
    "rms_u": ("RMS u", 1.0, "V"),
    "tv_u_per_s": ("total variation of u per second", 1.0, "V/s"),
    "frac_saturated": ("fraction of samples saturated", 1.0, "-"),
    "time_outside": ("time outside the boundary layer", 1.0, "s"),
    "layer_exits": ("boundary-layer exits", 1.0, "-"),
    "peak_qd": ("peak |desired velocity|", 1.0, "rad/s"),
    "peak_qdd": ("peak |desired acceleration|", 1.0, "rad/s²"),
}

_VARIED_NAME = {"eps_scale": "ε", "eps": "ε", "q_scale": "Q_i", "coordinator_period_s": "T_c",
                "perturbation": "interconnection matrix E"}

_PARAM_AXIS = {
    "eps_scale": "boundary layer ε as a multiple of the thesis set (0.25, 0.2, 0.54)",
    "q_scale": "weighting q in Q_i = q·I_3",
    "coordinator_period_s": "coordinator period T_c [s]",
    "payload": "true payload [kg]",
}


def _plt():
    import matplotlib

    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt

    return plt


def plain_log_axis(axis) -> None:
    """Label a log axis with plain numbers: 0.01, 0.1, 1, 10 at the decades and, on an axis short enough
    for them (LogFormatter's ``minor_thresholds``), 2, 3, 5 ... between them; never "2x10^0"."""
    from matplotlib.ticker import LogFormatter

    class _Plain(LogFormatter):
        def _num_to_string(self, x, vmin, vmax):
            return f"{x:.6g}"

    axis.set_major_formatter(_Plain(labelOnlyBase=False))
    axis.set_minor_formatter(_Plain(labelOnlyBase=False, minor_thresholds=(1.2, 0.4)))


def _style() -> dict:
    return {"font.size": 9, "axes.titlesize": 9, "axes.labelsize": 9, "legend.fontsize": 8,
            "figure.titlesize": 10.5, "axes.grid": True, "grid.alpha": 0.3, "lines.linewidth": 1.3,
            "savefig.facecolor": "white", "figure.facecolor": "white"}


# ------------------------------------------------------------------------------------------------
# labels and titles
# ------------------------------------------------------------------------------------------------
def _fmt_list(vals: Sequence[float], unit: str) -> str:
    return " / ".join(f"{v:g}" for v in vals) + f" {unit}"


def _common(records: Sequence[Any]) -> dict:
    """What the records share (goes into the title) and what tells them apart (goes into the legend)."""
    from manipctl.studies.runner import param_text

    robots = list(dict.fromkeys(r.robot_name for r in records))
    cases = list(dict.fromkeys(r.case for r in records))
    labels = {r.case: r.planned.case_label for r in records}
    payloads = list(dict.fromkeys(r.params["payload"] for r in records if "payload" in r.params))
    vary_keys = [k for k in dict.fromkeys(k for r in records for k in r.params) if k != "payload"]
    _missing = object()
    vary = {k: list(dict.fromkeys(_key(r.params.get(k, _missing)) for r in records)) for k in vary_keys}
    common_vary = {k: v[0] for k, v in vary.items() if len(v) == 1}
    differing = [k for k, v in vary.items() if len(v) > 1]
    vls = list(dict.fromkeys(_key(r.planned.scenario.voltage_limit) for r in records
                             if r.planned.scenario is not None))
    ranges = list(dict.fromkeys(_range_text(r) for r in records if r.kind != "trajectory"))
    texts = list(dict.fromkeys(r.design_text for r in records if r.design_text))
    return {"robots": robots, "cases": cases, "labels": labels, "payloads": payloads, "common_vary": common_vary,
            "differing": differing, "voltage_limits": vls, "ranges": ranges, "design_texts": texts,
            "param_text": param_text, "distinct_labels": list(dict.fromkeys(labels[c] for c in cases))}


def _key(v: Any) -> Any:
    if isinstance(v, list):
        return tuple(_key(x) for x in v)
    return v


def _range_text(r) -> str:
    pr = r.planned.payload_range
    if pr is None:
        try:
            from manipctl.description import load_robot

            pr = load_robot(r.planned.robot_ref).payload.mass_range
        except Exception:  # noqa: BLE001 - a label only
            return ""
    return f"designed for {pr[0]:g}–{pr[1]:g} kg"


def _legend_label(r, common: dict) -> str:
    parts = []
    if len(common["robots"]) > 1:
        parts.append(r.robot_name)
    if len(common["distinct_labels"]) > 1:
        parts.append(r.planned.case_label)
    if len(common["payloads"]) > 1 and "payload" in r.params:
        parts.append(f"{r.params['payload']:g} kg")
    for k in common["differing"]:
        if k in r.params:
            parts.append(common["param_text"](k, r.params[k]))
    text = ", ".join(parts) if parts else r.planned.case_label
    if r.kind == "simulation" and r.status != "ok":
        t = r.result.diverged_at if r.result is not None else None
        text += " — DIVERGED" + (f" at t = {t:.3g} s" if t is not None else "")
    return text


def figure_title(spec, records: Sequence[Any], joint_text: str = "") -> str:
    """Title of a figure: the thesis figure and quantity, then robot, controller(s), load(s), supply."""
    common = _common(records)
    if spec.title:
        head = spec.title
    else:
        what = VARIABLES.get(spec.variable or "", ("", 1, ""))[0] if spec.kind in ("timeseries", "response",
                                                                                  "trajectory") else \
            ", ".join(METRIC_LABELS.get(m, (m, 1, ""))[0] for m in spec.metrics)
        if spec.kind == "trend":
            what += f" vs {_PARAM_AXIS.get(spec.x, spec.x).split(' [')[0].split(' as a')[0]}"
        head = what[:1].upper() + what[1:]
    fig = f"Fig. {spec.thesis} analogue: " if spec.thesis else ""
    line1 = fig + head + (f" — {joint_text}" if joint_text else "")
    parts2 = [" / ".join(common["robots"])]
    if common["ranges"] and spec.kind != "trajectory":
        parts2[0] += f" ({common['ranges'][0]})" if len(common["ranges"]) == 1 else ""
    if spec.kind == "trajectory":
        r = records[0]
        parts2.append(_trajectory_text(r.trajectory))
    elif len(common["distinct_labels"]) == 1:
        lab = common["distinct_labels"][0]
        dt = common["design_texts"]
        parts2.append(lab + (f" [{dt[0]}]" if len(dt) == 1 and dt[0] and dt[0] not in lab else ""))
    elif len(common["distinct_labels"]) == 2:
        texts = {}
        for r in records:
            texts.setdefault(r.planned.case_label, set()).add(r.design_text)
        parts2.append(" vs ".join(lab + (f" [{next(iter(texts[lab]))}]" if len(texts[lab]) == 1 and next(iter(texts[lab]))
                                         and next(iter(texts[lab])) not in lab else "")
                                  for lab in common["distinct_labels"]))
    elif len(common["distinct_labels"]) == 3:
        parts2.append(" vs ".join(common["distinct_labels"]))
    else:
        parts2.append(f"{len(common['distinct_labels'])} controllers (see legend)")
    parts3 = []
    if common["payloads"]:
        parts3.append("payload " + _fmt_list(common["payloads"], "kg"))
    for k, v in common["common_vary"].items():
        parts3.append(common["param_text"](k, v))
    for k in common["differing"]:
        present = {_key(r.params[k]) for r in records if k in r.params}
        if len(present) > 1:
            parts3.append(f"{_VARIED_NAME.get(k, k)} varied")
    vl = [v for v in common["voltage_limits"]]
    if len(vl) == 1 and spec.kind != "trajectory":
        parts3.append("no supply limit" if vl[0] is None else f"±{vl[0]:g} V supply" if isinstance(vl[0], float)
                      else "supply limit per joint")
    if spec.variable == "e_q" and records and all(r.certificate.get("holds") for r in records):
        etas = sorted({round(float(r.certificate["eta"]), 12) for r in records
                       if r.certificate.get("eta") is not None and math.isfinite(r.certificate["eta"])})
        if etas:
            parts3.append("certified radius η = " + " / ".join(f"{e * 1e3:.3g}" for e in etas) + " mrad")
    parts3 = list(dict.fromkeys(parts3))
    lines = [line1, " · ".join(p for p in parts2 if p)]
    if parts3:
        lines.append(" · ".join(parts3))
    import textwrap

    return "\n".join(w for line in lines
                     for w in textwrap.wrap(line, _TITLE_WIDTH, subsequent_indent="   ", break_on_hyphens=False))


def _trajectory_text(traj) -> str:
    try:
        d = traj.to_config()
    except Exception:  # noqa: BLE001
        return ""
    if "tau" in d:
        delta = ", ".join(f"{x:g}" for x in d["delta"])
        return f"{d['profile']} move, τ = {d['tau']:g} s, Δ = ({delta}) rad from q0 = ({', '.join(f'{x:g}' for x in d['q0'])})"
    return f"{d['profile']} through {len(d['points'])} points"


# ------------------------------------------------------------------------------------------------
# drawing
# ------------------------------------------------------------------------------------------------
def _joint_indices(spec, joints: Sequence[str]) -> list[int]:
    if spec.joints is None:
        return list(range(len(joints)))
    return [list(joints).index(j) for j in spec.joints if j in joints]


def _end_of_move(ax, records) -> None:
    taus = {float(r.trajectory.duration) for r in records if r.trajectory is not None}
    for k, tau in enumerate(sorted(taus)):
        ax.axvline(tau, color="0.35", linestyle=":", linewidth=1.0, label="end of move" if k == 0 else None)


def _voltage_limits(ax, records, j: int) -> bool:
    lims = set()
    for r in records:
        sc = r.planned.scenario
        if sc is None or sc.voltage_limit is None:
            continue
        v = sc.voltage_limit
        lims.add(float(v[j]) if isinstance(v, tuple) else float(v))
    for k, v in enumerate(sorted(lims)):
        ax.axhline(v, color="0.5", linestyle="--", linewidth=0.8, label="supply limit" if k == 0 else None)
        ax.axhline(-v, color="0.5", linestyle="--", linewidth=0.8)
    return bool(lims)


#: Markers, one per line of a figure with several runs (spaced along the line, shifted per line, so that
#: coinciding lines stay told apart) and of a dot plot.
_MARKERS = ("o", "s", "^", "D", "v", "P", "X", "<", ">")
#: Line styles, one per line (with the colour): identical runs drawn on top of each other stay visible.
_STYLES = ("-", (0, (5, 2)), "-.", (0, (1, 1.5)), (0, (8, 2, 2, 2)), (0, (3, 1, 1, 1, 1, 1)))


def _certified_radius(ax, records, j: int, scale: float, unit: str) -> None:
    """The certified radius eta of joint j where every run's certificate holds: +- eta lines when within 20x
    of the largest error drawn, otherwise a note of its size (the lines would flatten the errors)."""
    etas = []
    for r in records:
        c = r.certificate or {}
        if not c.get("holds"):
            return
        e = (c.get("eta_joints") or [c.get("eta")] * len(r.joints))[j]
        if e is None or not math.isfinite(float(e)):
            return
        etas.append(float(e))
    if not etas:
        return
    eta = min(etas)
    peak = max(float(np.nanmax(np.abs(r.result.dataset["e_q"].values[:, j]))) for r in records)
    if peak > 0 and eta > 20 * peak:  # in the axes' title row, outside the data
        ax.set_title(f"certified η = {eta * scale:.3g} {unit}: {eta / peak:.0f} x the largest error (off the scale)",
                     loc="right", fontsize=8, color="0.25", pad=3)
        return
    ax.axhline(eta * scale, color="tab:red", linestyle=(0, (2, 2)), linewidth=1.0, label="certified radius ±η")
    ax.axhline(-eta * scale, color="tab:red", linestyle=(0, (2, 2)), linewidth=1.0)


def _timeseries(spec, records, plt):
    var = spec.variable
    name, scale, unit = VARIABLES[var]
    joints = records[0].joints
    idx = _joint_indices(spec, joints)
    n = len(idx)
    fig, axes = plt.subplots(n, 1, figsize=(8.0, 1.0 + 2.25 * n if n > 1 else 4.3), sharex=True, squeeze=False,
                             layout="constrained")
    axes = axes[:, 0]
    common = _common(records)
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    limited_any = False
    marked = False
    horizon = max(float(r.planned.scenario.duration) for r in records)
    for a, j in enumerate(idx):
        ax = axes[a]
        if spec.kind == "response":
            r0 = records[0]
            ds = r0.result.dataset
            ax.plot(ds["time"].values, ds[_DESIRED[var]].values[:, j] * scale, color="black", linestyle="--",
                    linewidth=1.0, label="desired", zorder=5)
        for k, r in enumerate(records):
            ds = r.result.dataset
            if var == "coord":
                t, y = ds["coord_time"].values, ds["coord"].values[:, j]
                if len(t) == 0:
                    continue
                ax.step(t, y * scale, where="post", color=colors[k % len(colors)],
                        linestyle=_STYLES[k % len(_STYLES)], label=_legend_label(r, common))
            else:
                t, y = ds["time"].values, ds[var].values[:, j] * scale
                mark = {} if len(records) == 1 else {
                    "marker": _MARKERS[k % len(_MARKERS)], "ms": 4.5, "mfc": "none",
                    "markevery": (0.1 * k / len(records), 0.1)}  # shifted per line: coinciding lines stay apart
                ax.plot(t, y, color=colors[k % len(colors)], linestyle=_STYLES[k % len(_STYLES)],
                        label=_legend_label(r, common), **mark)
                if var in ("u", "coord") and len(records) == 1 and _dense(y):
                    _zoom_inset(ax, t, y, colors[k % len(colors)])
                if r.status != "ok" and len(t):
                    ax.plot([t[-1]], [y[-1]], marker="X", markersize=9, color=colors[k % len(colors)],
                            markeredgecolor="black", linestyle="none",
                            label="run stopped (diverged)" if not marked else None)
                    marked = True
        _end_of_move(ax, records)
        if var in ("u", "coord"):
            limited = _voltage_limits(ax, records, j) if var == "u" else False
            limited_any = limited_any or limited
            if limited:
                peak = max(float(np.nanmax(np.abs(r.result.dataset["u"].values[:, j]))) for r in records)
                lim = max(float(r.planned.scenario.voltage_limit if not isinstance(r.planned.scenario.voltage_limit,
                                                                                   tuple)
                                else r.planned.scenario.voltage_limit[j]) for r in records
                          if r.planned.scenario.voltage_limit is not None)
                if peak < 0.6 * lim:
                    ax.set_ylim(-1.15 * max(peak, 1e-9) - 0.5, 1.15 * max(peak, 1e-9) + 0.5)
                else:
                    ax.set_ylim(-1.1 * lim, 1.1 * lim)
        if var == "e_q":
            _certified_radius(ax, records, j, scale, unit)
        ax.set_ylabel(f"{_SHORT[var]} [{unit}]")
        ax.set_title(f"joint {j + 1}: {joints[j]}", loc="left", fontsize=9, pad=3)
        if var.startswith("e_"):
            ax.axhline(0.0, color="0.6", linewidth=0.6)
    axes[-1].set_xlabel("time t [s]")
    axes[-1].set_xlim(-0.02 * horizon, 1.02 * horizon)
    handles, labels = [], []
    for ax in axes:
        for h, lab in zip(*ax.get_legend_handles_labels()):
            if lab not in labels:
                handles.append(h)
                labels.append(lab)
    ncol = 1 if len(labels) <= 4 else 2
    if len(labels) <= 4:
        axes[0].legend(handles, labels, loc="best", ncol=ncol, framealpha=0.9)
    else:  # many lines: below the axes, where it cannot hide a peak
        fig.legend(handles, labels, loc="outside lower center", ncol=2, framealpha=0.9)
    joint_text = "" if n > 1 else f"joint {idx[0] + 1} ({joints[idx[0]]})"
    fig.suptitle(figure_title(spec, records, joint_text), x=0.01, ha="left")
    return fig


def _dense(y: np.ndarray) -> bool:
    """A signal drawn as a solid block at the figure's width: its slope changes sign on more than a fifth of
    the samples (a switching or chattering input)."""
    d = np.diff(np.asarray(y, float))
    d = d[np.isfinite(d)]
    if d.size < 50:
        return False
    return float(np.mean(np.sign(d[1:]) * np.sign(d[:-1]) < 0)) > 0.2


def _zoom_inset(ax, t: np.ndarray, y: np.ndarray, color) -> None:
    """A zoom inset of 40 control samples around the largest jump of ``y`` (``ax.inset_axes`` and
    ``indicate_inset_zoom``), placed at the right of the panel."""
    t = np.asarray(t, float)
    y = np.asarray(y, float)
    ok = np.isfinite(y)
    if ok.sum() < 50:
        return
    dt = float(np.median(np.diff(t)))
    jumps = np.abs(np.diff(np.where(ok, y, 0.0)))
    jumps[:40] = 0.0  # not the start-up transient: a window that shows the switching itself
    k = int(np.nanargmax(jumps))
    half = 20 * dt
    t0, t1 = max(t[0], t[k] - half), min(t[-1], t[k] + half)
    sel = (t >= t0) & (t <= t1) & ok
    ins = ax.inset_axes([0.64, 0.08, 0.34, 0.4])
    ins.plot(t[sel], y[sel], color=color, lw=0.9, marker=".", ms=2.5)
    lo, hi = float(np.min(y[sel])), float(np.max(y[sel]))
    pad = 0.08 * (hi - lo) if hi > lo else 1.0
    ins.set_xlim(t0, t1)
    ins.set_ylim(lo - pad, hi + pad)
    from matplotlib.ticker import MaxNLocator

    ins.xaxis.set_major_locator(MaxNLocator(3))
    ins.yaxis.set_major_locator(MaxNLocator(3))
    ins.tick_params(labelsize=6.5)
    ins.set_title(f"zoom: {1e3 * (t1 - t0):.0f} ms around t = {t[k]:.3g} s", fontsize=7, pad=2)
    ins.grid(True, alpha=0.3)
    ax.indicate_inset_zoom(ins, edgecolor="0.3")


def _trajectory_fig(spec, records, plt):
    var = spec.variable
    name, scale, unit = VARIABLES[var]
    r = records[0]
    traj = r.trajectory
    horizon = r.planned.params.get("_horizon", None)
    t_end = max(float(traj.duration) * 1.5, float(traj.duration) + 1.0) if horizon is None else horizon
    t = np.linspace(0.0, t_end, 3001)
    s = traj.evaluate(t)
    y = {"q_d": s.q, "qd_d": s.qd, "qdd_d": s.qdd}[var]
    fig, ax = plt.subplots(1, 1, figsize=(8.0, 4.4), layout="constrained")
    for j, jn in enumerate(r.joints):
        ax.plot(t, y[:, j] * scale, label=f"joint {j + 1}: {jn}")
    _end_of_move(ax, records)
    ax.set_xlabel("time t [s]")
    ax.set_ylabel(f"{name} [{unit}]")
    ax.legend(loc="best", framealpha=0.9)
    fig.suptitle(figure_title(spec, records), x=0.01, ha="left")
    return fig


def _param_value(v: Any) -> float:
    if isinstance(v, (list, tuple)):
        return float(v[0]) if len(v) == 1 else float(np.sum(v))
    return float(v)


def _trend(spec, records, plt):
    metrics = spec.metrics
    fig, axes = plt.subplots(1, len(metrics), figsize=(max(8.0, 4.2 * len(metrics) + 0.4), 4.4), squeeze=False,
                             layout="constrained")
    axes = axes[0]
    joints = records[0].joints
    cases = list(dict.fromkeys(r.case for r in records))
    labels = {r.case: r.planned.case_label for r in records}
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for a, m in enumerate(metrics):
        ax = axes[a]
        mlab, scale, unit = METRIC_LABELS.get(m, (m, 1.0, ""))
        for c_i, c in enumerate(cases):
            rs = sorted((r for r in records if r.case == c), key=lambda r: _param_value(r.params[spec.x]))
            x = [_param_value(r.params[spec.x]) for r in rs]
            for j, jn in enumerate(joints):
                y = [(r.metrics.get(m) or [None] * len(joints))[j] for r in rs]
                y = [np.nan if v is None else abs(v) * scale for v in y]
                lab = f"{jn}" + (f" — {labels[c]}" if len(cases) > 1 else "")
                ax.plot(x, y, marker="os^"[c_i % 3], color=colors[j % len(colors)],
                        linestyle=_STYLES[c_i % len(_STYLES)], label=lab)
        if spec.log_x:
            ax.set_xscale("log")
            plain_log_axis(ax.xaxis)
        if spec.log_y:
            ax.set_yscale("log")
            plain_log_axis(ax.yaxis)
        ax.set_xlabel(_PARAM_AXIS.get(spec.x, spec.x), fontsize=8)
        ax.set_ylabel(f"{mlab} [{unit}]")
    handles, labels = axes[0].get_legend_handles_labels()
    ncol = 3 if len(labels) % 3 == 0 else min(len(labels), 4)
    rows = math.ceil(len(labels) / ncol)
    fig.set_size_inches(fig.get_size_inches()[0], fig.get_size_inches()[1] + 0.22 * rows)
    fig.legend(handles, labels, loc="outside lower center", ncol=ncol, framealpha=0.9)  # outside the data
    fig.suptitle(figure_title(spec, records), x=0.01, ha="left")
    return fig


def _eta_ratio(spec, records, plt):
    """Dot plot of max |e_q,i| / eta_i per record and joint on a log axis (1: the certified radius)."""
    joints = records[0].joints
    fig, ax = plt.subplots(figsize=(8.0, 2.0 + 0.42 * max(len(records), 2)), layout="constrained")
    markers = "osd^v<>"
    lo, hi = 1.0, 1.0
    for k, r in enumerate(records):
        cert = r.certificate or {}
        etas = cert.get("eta_joints") or [cert.get("eta")] * len(joints)
        errs = r.metrics.get("max_e_q") or [None] * len(joints)
        for j, (e, eta) in enumerate(zip(errs, etas)):
            if e is None or eta is None or not (eta > 0) or not _finite(e):
                continue
            v = max(abs(e) / eta, 1e-12)
            lo, hi = min(lo, v), max(hi, v)
            ax.plot([v], [k], markers[j % len(markers)], color=f"C{j}", ms=7, label=joints[j] if k == 0 else None)
        if not cert.get("holds"):
            ax.annotate("certificate does not hold", (1.0, k), xytext=(6, 0), textcoords="offset points",
                        va="center", fontsize=7, color="0.35")
    ax.axvline(1.0, color="k", ls="--", lw=1, label="eta (certified radius)")
    ax.axvline(0.1, color="0.5", ls=":", lw=1, label="eta / 10")
    ax.set_yticks(range(len(records)), [f"{r.label}" for r in records], fontsize=7)
    ax.set_ylim(-0.7, len(records) - 0.3)
    ax.set_xscale("log")
    ax.set_xlim(min(lo, 0.05) / 2, max(hi, 1.0) * 2)
    plain_log_axis(ax.xaxis)
    ax.set_xlabel("largest simulated |position error| / certified eta of that joint")
    ax.grid(True, which="both", axis="x", alpha=0.3)
    ax.legend(loc="best", ncol=2, fontsize=7)
    fig.suptitle(figure_title(spec, records), x=0.01, ha="left")
    return fig


def _bar(spec, records, plt):
    """One panel per metric; records of arms with different joints (a 3-, a 6- and a 7-joint arm) get one row
    of panels per joint layout, each with its own joints and legend."""
    metrics = spec.metrics
    layouts: dict[tuple, list] = {}
    for r in records:
        layouts.setdefault(tuple(r.joints), []).append(r)
    rows = list(layouts.items())
    fig, axes = plt.subplots(len(rows), len(metrics),
                             figsize=(max(8.0, 4.6 * len(metrics)), 4.6 + (4.0 * (len(rows) - 1))), squeeze=False,
                             layout="constrained")
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for i, (joints, recs) in enumerate(rows):
        common = _common(recs)
        width = 0.8 / max(len(recs), 1)
        for a, m in enumerate(metrics):
            ax = axes[i, a]
            mlab, scale, unit = METRIC_LABELS.get(m, (m, 1.0, ""))
            for k, r in enumerate(recs):
                vals = [(np.nan if v is None else abs(v) * scale) for v in (r.metrics.get(m) or [None] * len(joints))]
                x = np.arange(len(joints)) + (k - (len(recs) - 1) / 2) * width
                if spec.log_y:  # a bar's length means nothing on a log axis: a dot plot
                    ax.plot(x, vals, linestyle="none", marker=_MARKERS[k % len(_MARKERS)], ms=7,
                            color=colors[k % len(colors)], label=_legend_label(r, common))
                else:
                    ax.bar(x, vals, width=width * 0.95, color=colors[k % len(colors)], label=_legend_label(r, common))
            ax.set_xticks(np.arange(len(joints)), [f"joint {j + 1}: {jn}" for j, jn in enumerate(joints)])
            if len(joints) > 4:
                ax.tick_params(axis="x", labelrotation=30, labelsize=7.5)
            if spec.log_y:
                ax.set_yscale("log")
                plain_log_axis(ax.yaxis)
                ax.grid(True, which="major", axis="y", alpha=0.3)
                for b in np.arange(len(joints) - 1) + 0.5:
                    ax.axvline(b, color="0.85", lw=0.8)
            ax.set_ylabel(f"{mlab} [{unit}]")
            if len(rows) > 1:
                ax.set_title(", ".join(common["robots"]) + f" ({len(joints)} joints)", loc="left", fontsize=9)
        axes[i, 0].legend(loc="best", framealpha=0.9)
    fig.suptitle(figure_title(spec, records), x=0.01, ha="left")
    return fig


def render_figure(spec, records: Sequence[Any], path: str | Path) -> dict:
    """Draw ``spec`` from ``records`` (already selected) into the PNG ``path``.

    Returns
    -------
    dict
        ``file`` (name), ``path``, ``thesis``, ``title`` and ``caption`` (for the report).
    """
    plt = _plt()
    import matplotlib

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with matplotlib.rc_context(_style()):
        if spec.kind in ("timeseries", "response"):
            fig = _timeseries(spec, records, plt)
        elif spec.kind == "trajectory":
            fig = _trajectory_fig(spec, records, plt)
        elif spec.kind == "trend":
            fig = _trend(spec, records, plt)
        elif spec.kind == "eta_ratio":
            fig = _eta_ratio(spec, records, plt)
        elif spec.kind == "envelope":
            from manipctl.report.certificate_plots import envelope_rows_figure

            fig = envelope_rows_figure(records, plt, figure_title(spec, records))
        else:
            fig = _bar(spec, records, plt)
        outside = save_figure(fig, path, plt)
    caption = spec.caption or _auto_caption(spec, records)
    if spec.caption and records and records[0].kind == "simulation":
        caption = caption.rstrip() + ("" if caption.rstrip().endswith(".") else ".") + " " + settings_text(records) + "."
    return {"file": path.name, "path": str(path), "thesis": spec.thesis, "title": figure_title(spec, records),
            "caption": caption, "text_outside_canvas": outside}


def save_figure(fig, path: Path, plt) -> list[str]:
    """Save ``fig`` as the PNG ``path`` at :data:`DPI` (written beside it, then renamed: a reader never sees
    half a file), close it, and return :func:`texts_outside` of what was saved."""
    tmp = path.with_name(f".{path.name}.tmp.png")
    fig.set_dpi(DPI)  # drawn at the saved resolution: the check below measures what the PNG shows
    fig.savefig(tmp, dpi=DPI, metadata={"Software": None})
    outside = texts_outside(fig)
    plt.close(fig)
    tmp.replace(path)
    return outside


def texts_outside(fig) -> list[str]:
    """The texts of a drawn figure (titles, labels, legend entries, annotations and the tick labels of the
    ticks in view) whose window extent leaves the canvas (by more than a pixel): clipped text. Call after
    ``savefig`` (the layout and the ticks are those of the saved image)."""
    from matplotlib.text import Text

    renderer = fig.canvas.get_renderer()
    w, h = fig.bbox.width, fig.bbox.height
    tick_labels, drawn = set(), []
    for ax in fig.findobj(lambda a: hasattr(a, "xaxis") and hasattr(a, "yaxis")):
        for axis in (ax.xaxis, ax.yaxis):
            lo, hi = sorted(axis.get_view_interval())
            for tick in axis.get_major_ticks() + axis.get_minor_ticks():
                for lab in (tick.label1, tick.label2):
                    tick_labels.add(id(lab))
                    loc = tick.get_loc()
                    if (loc is not None and lo - 1e-9 * abs(hi - lo) <= loc <= hi + 1e-9 * abs(hi - lo)
                            and tick.get_visible() and lab.get_visible()):
                        drawn.append(lab)
    drawn += [t for t in fig.findobj(Text) if id(t) not in tick_labels]
    out = []
    for t in drawn:
        if not t.get_visible() or not t.get_text().strip():
            continue
        bb = t.get_window_extent(renderer)
        if bb.x0 < -1 or bb.y0 < -1 or bb.x1 > w + 1 or bb.y1 > h + 1:
            out.append(t.get_text().replace("\n", " ")[:60])
    return out


def _auto_caption(spec, records) -> str:
    common = _common(records)
    bits = []
    if spec.kind in ("timeseries", "response"):
        name = VARIABLES[spec.variable][0]
        bits.append(f"{name[:1].upper() + name[1:]} of each joint, one line per run")
        if spec.kind == "response":
            bits[-1] += " (desired motion dashed)"
    elif spec.kind == "trajectory":
        bits.append(VARIABLES[spec.variable][0][:1].upper() + VARIABLES[spec.variable][0][1:] + " of every joint")
    elif spec.kind == "trend":
        bits.append("Metrics against the varied parameter, one line per joint")
    elif spec.kind == "eta_ratio":
        certs = [r.certificate or {} for r in records]
        methods = sorted({f"{c.get('certificate', 'thesis')} certificate, {c.get('bounds_method', 'sampled')} bounds"
                          for c in certs})
        bits.append("Largest simulated position error of each joint over its certified radius eta "
                    f"({'; '.join(methods)}); 1 is the edge of the certified ball, 0.1 the 10x tightness target")
    elif spec.kind == "envelope":
        bits.append("Certified payload envelope of each law: the largest [lo, h] on which the law, designed for "
                    "[lo, h], is certified, found by bisection (dots: evaluations where it holds, crosses: where it "
                    "does not)")
    else:
        bits.append("Metrics of the runs, grouped by joint")
    if records and records[0].kind == "simulation":
        bits.append("Designs made once for the design range and never told the true payload")
    if common["design_texts"]:
        bits.append("; ".join(_design_caption(records, common)))
    settings = settings_text(records)
    if settings:
        bits.append(settings)
    div = [r for r in records if r.kind == "simulation" and r.status != "ok"]
    for r in div:
        bits.append(f"{r.label}: {r.message}")
    return ". ".join(b for b in bits if b) + "."


def _design_caption(records, common: dict) -> list[str]:
    """Per controller: its design as the runs used it; where the figure's runs differ in a parameter, the
    parts they share and the values they take (never the first run's value as if it were every run's)."""
    from manipctl.studies.runner import param_text

    per_case: dict[str, list[Any]] = {}
    for r in records:
        per_case.setdefault(r.planned.case_label, []).append(r)
    out = []
    for lab, rs in per_case.items():
        texts = list(dict.fromkeys(r.design_text for r in rs if r.design_text))
        if not texts:
            continue
        if len(texts) == 1:
            out.append(f"{lab}: {texts[0]}")
            continue
        tokens = [t.split(", ") for t in texts]
        shared = [tok for tok in tokens[0] if all(tok in other for other in tokens[1:])]
        varied = []
        for k in common["differing"]:
            vals = list(dict.fromkeys(_key(r.params[k]) for r in rs if k in r.params))
            if len(vals) > 1:
                varied.append(" / ".join(param_text(k, v) for v in vals))
        out.append(f"{lab}: {', '.join(shared)}" + (f"; one run each at {'; '.join(varied)}" if varied else
                                                     f"; {len(texts)} designs (see legend)"))
    return out


def settings_text(records) -> str:
    """The simulation settings the figure's runs used: RK4 step, control period, horizon (each value once)."""
    scs = [r.planned.scenario for r in records if r.kind == "simulation" and r.planned.scenario is not None]
    if not scs:
        return ""

    def vals(attr: str, scale: float, unit: str) -> str:
        v = sorted({float(getattr(sc, attr)) for sc in scs if getattr(sc, attr, None) is not None})
        return " / ".join(f"{x * scale:g}" for x in v) + f" {unit}" if v else ""

    parts = [p for p in (f"RK4 step {vals('step', 1e3, 'ms')}", f"control period {vals('control_period', 1e3, 'ms')}",
                         f"horizon {vals('duration', 1.0, 's')}") if not p.endswith(" ")]
    return "Settings of these runs: " + ", ".join(parts)


def _finite(x: float) -> bool:
    return x is not None and math.isfinite(x)
