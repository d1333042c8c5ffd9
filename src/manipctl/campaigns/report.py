"""Campaign reports: statistics per design, plots, and the worst case of each design replayed in full.

``write_campaign_report(DIR)`` reads a finished campaign folder (:func:`manipctl.campaigns.engine.read_results`)
and writes ``DIR/report/``::

    report.html                 self-contained (figures embedded as PNG data URIs)
    summary.json                the statistics below
    figures/*.png               the same figures as files
    worst_case/<design>/        the worst-case scenario of each design, replayed with
                                :func:`manipctl.simulation.simulate` and written with
                                :func:`manipctl.results.store.write_run` (timeseries.nc, manifest.json, ...)

Definitions (per design; "max error" is the worst joint's max_k |q_i - q_di| of a run, rad)
-----------------------------------------------------------------------------------------
runs
    rows of the design (one per scenario); ``evaluated`` = runs that were simulated (not ``rejected``).
fraction_diverged
    diverged / evaluated.
max_error_quantiles
    quantiles (linear interpolation, numpy's default) of the max error over the runs with status "ok".
fraction_within_tolerance
    (ok runs with max error <= tolerance) / evaluated: a diverged run is never within tolerance.
worst
    the evaluated run with the largest max error (a diverged run's error covers its valid samples; a
    non-finite value counts as the largest).

Plotting is a leaf: matplotlib (Agg) is imported inside the functions that draw.
"""

from __future__ import annotations

import base64
import html
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from manipctl.errors import ConfigError

__all__ = [
    "DEFAULT_TOLERANCE",
    "QUANTILES",
    "REPORT_DIR",
    "CampaignReport",
    "campaign_statistics",
    "replay_scenario",
    "write_campaign_report",
]

#: Relative tolerance of the worst-case replay (a single run) against the campaign table (lane batches).
REPLAY_RTOL = 1e-9

#: Default tolerance of ``fraction_within_tolerance``, rad (10 mrad, 0.57 deg: a quarter of the linear
#: baseline's worst error at 20 kg in the prototype reference values of methods §13.1, well above the robust designs' errors).
DEFAULT_TOLERANCE = 0.01
QUANTILES = (0.5, 0.9, 0.95, 0.99, 1.0)
REPORT_DIR = "report"


@dataclass(frozen=True)
class CampaignReport:
    """What :func:`write_campaign_report` wrote."""

    folder: Path
    html: Path
    summary_json: Path
    summary: dict
    figures: dict = field(default_factory=dict)
    replays: dict = field(default_factory=dict)


def _f(v) -> float | None:
    if v is None:
        return None
    v = float(v)
    return v if math.isfinite(v) else None


def _metric_column(manifest: dict, metric: str) -> str | None:
    for m in manifest["metrics"]:
        if m["metric"] == metric:
            return m["name"]
    return None


def _drawn_columns(manifest: dict) -> list[str]:
    names = [c["name"] for c in manifest["columns"]]
    start = names.index("controller") + 1
    stop = names.index("noise_seed")
    return [n for n in names[start:stop] if n != "grid_point"]


def campaign_statistics(table, manifest: dict, tolerance: float = DEFAULT_TOLERANCE) -> dict:
    """Per-design statistics of a campaign table (see the module docstring for the definitions).

    Parameters
    ----------
    table : pandas.DataFrame
        As returned by :func:`manipctl.campaigns.engine.read_results`.
    manifest : dict
    tolerance : float
        rad.

    Returns
    -------
    dict
        JSON-ready: ``{"campaign", "n_scenarios", "tolerance", "error_metric", "designs": {name: {...}}}``.
    """
    if not tolerance > 0:
        raise ConfigError(f"tolerance: must be > 0 rad, got {tolerance}")
    err_col = _metric_column(manifest, "max_e_q")
    drawn = _drawn_columns(manifest)
    value_metrics = [m["name"] for m in manifest["metrics"] if m["metric"] != "status"]
    out: dict[str, Any] = {"campaign": manifest["campaign"]["name"], "n_scenarios": manifest["n_scenarios"],
                           "tolerance": tolerance, "error_metric": err_col, "quantiles": list(QUANTILES),
                           "designs": {}}
    for d in manifest["campaign"]["designs"]:
        name = d["name"]
        sub = table[table["design"] == name]
        status = sub["status"].to_numpy()
        ok = status == "ok"
        div = status == "diverged"
        rej = status == "rejected"
        evaluated = int(ok.sum() + div.sum())
        s: dict[str, Any] = {
            "controller": d["controller"], "runs": len(sub), "ok": int(ok.sum()), "diverged": int(div.sum()),
            "rejected": int(rej.sum()), "evaluated": evaluated,
            "fraction_diverged": (float(div.sum()) / evaluated) if evaluated else 0.0,
            "resampled": int(sub["resampled"].sum()),
            "certificate_holds": manifest["designs"].get(name, {}).get("certificate_holds"),
            "eta": manifest["designs"].get(name, {}).get("eta"),
        }
        metric_stats = {}
        for m in value_metrics:
            v = sub[m].to_numpy(dtype=float)[ok]
            v = v[np.isfinite(v)]
            metric_stats[m] = ({str(q): float(np.quantile(v, q)) for q in QUANTILES} | {"mean": float(v.mean())}
                               if len(v) else None)
        s["metrics"] = metric_stats
        if err_col is not None and evaluated:
            e = sub[err_col].to_numpy(dtype=float)
            e_ok = e[ok & np.isfinite(e)]
            s["max_error_quantiles"] = ({str(q): float(np.quantile(e_ok, q)) for q in QUANTILES}
                                        if len(e_ok) else None)
            s["fraction_within_tolerance"] = float(np.sum(ok & (e <= tolerance))) / evaluated
            key = np.where(np.isfinite(e), e, np.inf)
            key = np.where(rej, -np.inf, key)
            i = int(np.argmax(key))
            row = sub.iloc[i]
            s["worst"] = {"scenario": int(row["scenario"]), "status": str(row["status"]),
                          "max_error": _f(row[err_col]), "message": str(row["message"]),
                          "values": {c: _f(row[c]) for c in drawn}}
        else:
            s["max_error_quantiles"] = None
            s["fraction_within_tolerance"] = None
            s["worst"] = {}
        out["designs"][name] = s
    return out


def replay_scenario(campaign, design_name: str, scenario_id: int, context=None):
    """Re-run one scenario of a campaign as a full (logged) simulation.

    The design is rebuilt exactly as the campaign built it (same decomposition samples and seed), so
    the replay's metrics equal the table's row to round-off (the table comes from lane-blocked batches,
    the replay is a single run; :data:`REPLAY_RTOL`).

    Returns
    -------
    (SimResult, ChunkContext)
    """
    from manipctl.simulation import simulate
    from manipctl.campaigns.engine import _design_contexts, scenario_for_draw

    ctx = context if context is not None else _design_contexts(campaign, [design_name])[design_name]
    draw = campaign.space.draw(int(scenario_id), campaign.robot.n)
    if not draw.valid:
        raise ConfigError(f"scenario {scenario_id} was rejected ({draw.reason}); nothing to replay")
    sc = scenario_for_draw(campaign, draw)
    return simulate(ctx.model, ctx.design, sc, getattr(ctx.design, "trajectory", None)), ctx


# ------------------------------------------------------------------------------------------------
# figures (matplotlib imported lazily, Agg)
# ------------------------------------------------------------------------------------------------
def _plt():
    import matplotlib

    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt

    return plt


def _save(fig, path: Path) -> Path:
    from manipctl.results.atomic import atomic_write

    path.parent.mkdir(parents=True, exist_ok=True)
    atomic_write(path, lambda tmp: fig.savefig(tmp, format="png", dpi=110, bbox_inches="tight"))
    _plt().close(fig)
    return path


def _fig_error_vs(table, manifest, err_col: str, x_col: str, path: Path, tolerance: float) -> Path:
    plt = _plt()
    fig, ax = plt.subplots(figsize=(7.5, 4.2))
    for d in manifest["campaign"]["designs"]:
        sub = table[table["design"] == d["name"]]
        ok = sub["status"] == "ok"
        ax.scatter(sub.loc[ok, x_col], 1e3 * sub.loc[ok, err_col], s=6, alpha=0.5, label=f"{d['name']} ({d['controller']})")
        dv = sub["status"] == "diverged"
        if dv.any():
            ax.scatter(sub.loc[dv, x_col], 1e3 * sub.loc[dv, err_col].clip(upper=1e6), s=18, marker="x", color="red",
                       label=f"{d['name']}: diverged")
    ax.axhline(1e3 * tolerance, color="k", lw=0.8, ls="--", label=f"tolerance {tolerance:g} rad")
    ax.set_yscale("log")
    ax.set_xlabel(x_col + (" [kg]" if x_col == "payload" else ""))
    ax.set_ylabel("max |e_q| over joints [mrad]")
    ax.set_title(f"max tracking error versus {x_col}")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8, markerscale=2)
    return _save(fig, path)


def _fig_hist(table, manifest, err_col: str, path: Path, tolerance: float) -> Path:
    plt = _plt()
    fig, ax = plt.subplots(figsize=(7.5, 4.2))
    e_all = table.loc[table["status"] == "ok", err_col].to_numpy(dtype=float)
    e_all = e_all[np.isfinite(e_all) & (e_all > 0)]
    if len(e_all):
        lo, hi = np.log10(e_all.min()), np.log10(e_all.max())
        bins = np.logspace(lo - 0.05, hi + 0.05, 40)
        for d in manifest["campaign"]["designs"]:
            sub = table[(table["design"] == d["name"]) & (table["status"] == "ok")]
            e = sub[err_col].to_numpy(dtype=float)
            e = e[np.isfinite(e) & (e > 0)]
            ax.hist(1e3 * e, bins=1e3 * bins, alpha=0.55, label=f"{d['name']} ({len(e)} ok runs)")
        ax.set_xscale("log")
    ax.axvline(1e3 * tolerance, color="k", lw=0.8, ls="--", label=f"tolerance {tolerance:g} rad")
    ax.set_xlabel("max |e_q| over joints [mrad]")
    ax.set_ylabel("runs")
    ax.set_title("distribution of the max tracking error (runs with status ok)")
    ax.legend(fontsize=8)
    return _save(fig, path)


def _fig_metric_hists(table, manifest, metrics: list[str], path: Path) -> Path:
    plt = _plt()
    k = len(metrics)
    fig, axes = plt.subplots(1, k, figsize=(4.0 * k, 3.4), squeeze=False)
    for ax, m in zip(axes[0], metrics):
        for d in manifest["campaign"]["designs"]:
            sub = table[(table["design"] == d["name"]) & (table["status"] == "ok")]
            v = sub[m].to_numpy(dtype=float)
            v = v[np.isfinite(v)]
            if len(v):
                ax.hist(v, bins=30, alpha=0.55, label=d["name"])
        ax.set_title(m, fontsize=10)
        ax.legend(fontsize=7)
    fig.tight_layout()
    return _save(fig, path)


def _fig_replay(result, title: str, path: Path) -> Path:
    plt = _plt()
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(7.5, 5.5), sharex=True)
    t = result.time
    for j, name in enumerate(result.joints):
        a1.plot(t, 1e3 * result["e_q"][:, j], lw=1, label=name)
        a2.plot(t, result["u"][:, j], lw=1, label=name)
    a1.set_ylabel("e_q [mrad]")
    a2.set_ylabel("u [V]")
    a2.set_xlabel("t [s]")
    a1.set_title(title, fontsize=10)
    a1.grid(True, alpha=0.3)
    a2.grid(True, alpha=0.3)
    a1.legend(fontsize=8)
    return _save(fig, path)


# ------------------------------------------------------------------------------------------------
def _img(path: Path) -> str:
    data = base64.b64encode(path.read_bytes()).decode("ascii")
    return f'<img alt="{html.escape(path.name)}" src="data:image/png;base64,{data}">'


def _num(v, scale=1.0, digits=4) -> str:
    return "-" if v is None else f"{scale * v:.{digits}g}"


def _html(summary: dict, manifest: dict, figures: dict, replays: dict) -> str:
    e = html.escape
    tol = summary["tolerance"]
    rows = []
    for name, d in summary["designs"].items():
        q = d.get("max_error_quantiles") or {}
        w = d.get("worst") or {}
        rows.append(
            "<tr>" + "".join(f"<td>{e(str(x))}</td>" for x in (
                name, d["controller"], d["runs"], d["ok"], d["diverged"], d["rejected"],
                f"{d['fraction_diverged']:.2%}", _num(q.get("0.5"), 1e3), _num(q.get("0.9"), 1e3),
                _num(q.get("0.95"), 1e3), _num(q.get("0.99"), 1e3), _num(q.get("1.0"), 1e3),
                "-" if d["fraction_within_tolerance"] is None else f"{d['fraction_within_tolerance']:.2%}",
                f"{_num(w.get('max_error'), 1e3)} (scenario {w.get('scenario', '-')}, {w.get('status', '-')})",
                {True: "holds", False: "does not hold", None: "-"}[d["certificate_holds"]])) + "</tr>")
    head = ("design", "controller", "runs", "ok", "diverged", "rejected", "fraction diverged", "q50 [mrad]",
            "q90", "q95", "q99", "max (ok)", f"within {tol:g} rad", "worst case [mrad]", "certificate")
    parts = [
        "<!DOCTYPE html><html><head><meta charset='utf-8'>",
        f"<title>campaign {e(summary['campaign'])}</title>",
        ("<style>body{font-family:sans-serif;max-width:1100px;margin:2em auto;padding:0 1em}"
         "table{border-collapse:collapse;font-size:0.9em}td,th{border:1px solid #bbb;padding:3px 6px;"
         "text-align:right}th{background:#eee}img{max-width:100%}code{background:#f4f4f4}</style></head><body>"),
        f"<h1>Campaign {e(summary['campaign'])}</h1>",
        (f"<p>robot <code>{e(str(manifest['campaign']['robot']))}</code>; {summary['n_scenarios']} scenarios x "
         f"{len(summary['designs'])} designs; scenario seed {manifest['seeds']['scenarios']}; manipctl "
         f"{e(manifest['version'])}; campaign file <code>{e(str(manifest['campaign_file']))}</code> "
         f"(sha256 {e(manifest['campaign_sha256'][:16])}...).</p>"),
        "<h2>Statistics per design</h2>",
        ("<p>max error = the worst joint's max<sub>k</sub> |q<sub>i</sub> - q<sub>di</sub>| of a run. Quantiles "
         "over the runs with status ok; the fraction within tolerance counts diverged runs as outside; rejected "
         "draws (non-physical parameters) are not simulated.</p>"),
        "<table><tr>" + "".join(f"<th>{e(h)}</th>" for h in head) + "</tr>" + "".join(rows) + "</table>",
    ]
    for key, title in (("error_vs_payload", "Error versus payload"), ("error_vs_scenario", "Error versus scenario"),
                       ("hist_max_error", "Histogram of the max error"), ("metric_hists", "Kept metrics")):
        if key in figures:
            parts += [f"<h2>{e(title)}</h2>", _img(figures[key])]
    if replays:
        parts.append("<h2>Worst cases, replayed</h2>")
        for name, info in replays.items():
            w = summary["designs"][name]["worst"]
            vals = ", ".join(f"{k} = {v:.6g}" for k, v in w["values"].items() if v is not None)
            parts.append(f"<h3>{e(name)}: scenario {w['scenario']} ({e(w['status'])})</h3>"
                         f"<p>{e(vals)}</p><p>run folder: <code>{e(info['folder'])}</code>; replayed max error "
                         f"{_num(info['max_error'], 1e3)} mrad, table {_num(w['max_error'], 1e3)} mrad "
                         f"({'agrees to round-off' if info['matches_table'] else 'DIFFERENT'})"
                         + (f"; {e(info['message'])}" if info.get("message") else "") + "</p>")
            if info.get("figure"):
                parts.append(_img(Path(info["figure"])))
    parts.append("</body></html>")
    return "\n".join(parts)


def write_campaign_report(folder: str | Path, *, tolerance: float = DEFAULT_TOLERANCE, replay: bool = True,
                          allow_partial: bool = False) -> CampaignReport:
    """Write DIR/report/ (report.html, summary.json, figures/, worst_case/) for a campaign folder.

    Parameters
    ----------
    folder : path
        A campaign folder written by :func:`manipctl.campaigns.engine.run_campaign`.
    tolerance : float
        rad, for ``fraction_within_tolerance``.
    replay : bool
        Replay the worst case of each design as a full run folder (rebuilds the designs).
    allow_partial : bool
        Report on an unfinished campaign (the statistics cover the finished chunks).

    Raises
    ------
    ConfigError
        If the folder holds no (complete) campaign or a chunk file is corrupt.
    """
    from manipctl.results.metrics import compute_metrics
    from manipctl.results.store import atomic_write_json, atomic_write_text, write_run
    from manipctl.campaigns.engine import (
        campaign_from_manifest,
        read_manifest,
        read_results,
    )

    from manipctl.results.folders import hold

    folder = Path(folder)
    # the campaign's writer lock: no report is written into a campaign that is still running
    with hold(folder, option="campaign-report"):
        manifest = read_manifest(folder)
        table = read_results(folder, allow_partial=allow_partial)
        summary = campaign_statistics(table, manifest, tolerance)
        rdir = folder / REPORT_DIR
        fdir = rdir / "figures"
        figures: dict[str, Path] = {}
        err_col = summary["error_metric"]
        if err_col is not None and len(table):
            x = "payload" if "payload" in table.columns else "scenario"
            figures[f"error_vs_{x}"] = _fig_error_vs(table, manifest, err_col, x, fdir / f"error_vs_{x}.png", tolerance)
            figures["hist_max_error"] = _fig_hist(table, manifest, err_col, fdir / "hist_max_error.png", tolerance)
        others = [m["name"] for m in manifest["metrics"] if m["metric"] not in ("status", "max_e_q")]
        if others and len(table):
            figures["metric_hists"] = _fig_metric_hists(table, manifest, others, fdir / "metric_hists.png")
        replays: dict[str, dict] = {}
        if replay and err_col is not None and len(table):
            campaign = campaign_from_manifest(manifest)
            for name, d in summary["designs"].items():
                w = d.get("worst") or {}
                if "scenario" not in w or w["status"] == "rejected":
                    continue
                result, _ = replay_scenario(campaign, name, w["scenario"])
                run_dir = write_run(result, rdir / "worst_case" / name)
                m = compute_metrics(result)
                metric = _metric_column(manifest, "max_e_q")
                row = table[(table["design"] == name) & (table["scenario"] == w["scenario"])].iloc[0]
                per_joint = [row[f"{metric}[{j}]"] for j in m["joints"]]
                replay_vals = [np.nan if v is None else v for v in m["max_e_q"]]
                # the table comes from lane-blocked batches, the replay from a single run: the same closed loop,
                # equal to round-off (manipctl.simulation.lanes; tests/simulation/test_lanes.py)
                matches = bool(np.allclose(np.asarray(per_joint, float), np.asarray(replay_vals, float),
                                           rtol=REPLAY_RTOL, atol=1e-12, equal_nan=True)) and result.status == w["status"]
                fig = _fig_replay(result, f"{name}: worst case, scenario {w['scenario']} ({result.status})",
                                  fdir / f"worst_{name}.png")
                replays[name] = {"folder": str(run_dir), "status": result.status, "message": result.message,
                                 "max_error": _f(np.nanmax(replay_vals)) if len(replay_vals) else None,
                                 "matches_table": matches, "figure": str(fig)}
                figures[f"worst_{name}"] = fig
        summary["replays"] = {k: {kk: vv for kk, vv in v.items() if kk != "figure"} for k, v in replays.items()}
        summary["figures"] = {k: str(v.relative_to(rdir)) for k, v in figures.items()}
        summary_path = atomic_write_json(rdir / "summary.json", summary)
        html_path = atomic_write_text(rdir / "report.html", _html(summary, manifest, figures, replays))
        return CampaignReport(folder=rdir, html=html_path, summary_json=summary_path, summary=summary, figures=figures,
                              replays=replays)
