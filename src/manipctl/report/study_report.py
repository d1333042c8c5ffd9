"""Reports of the case studies: figures, metrics (CSV + Markdown), tables, verdicts, report.md and report.html.

Output folder layout (docs/reproduce.md)::

    DIR/figures/*.png            one PNG per figure spec (thesis figure numbers in the names)
    DIR/runs/<run>/              one run folder per simulated run (manifest.json, metrics.json[, timeseries.nc])
    DIR/metrics.csv, metrics.md  every run (SI units in the CSV; mrad / V in the Markdown)
    DIR/<table>.md, <table>.csv  the studies' tables (table5_1, table5_2: eta per eps set and per Q)
    DIR/verdicts.json            every claim with its verdict, deciding number and checked items
    DIR/report.md, report.html   per study: figures, metrics, certificates, claims and verdicts;
                                 a verdict table on top. The HTML embeds every figure as a data: URI
                                 (self-contained, no network) and reports, once loaded, how many of
                                 its figures decoded (element ``#figure-check``).

Every file is written atomically (:func:`manipctl.results.store.atomic_write_text`).
"""

from __future__ import annotations

import base64
import csv
import html
import io
import math
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from manipctl.results.atomic import atomic_write_json, atomic_write_text

__all__ = [
    "figure_jobs",
    "metrics_rows",
    "render_study_figures",
    "table_rows",
    "verdict_table_text",
    "write_all",
    "write_metrics",
    "write_report_html",
    "write_report_md",
    "write_tables",
    "write_verdicts",
]

_JOINT_METRICS = ("max_e_q", "rms_e_q", "final_e_q", "max_e_qd", "max_e_qdd", "max_u", "rms_u", "tv_u_per_s",
                  "frac_saturated", "time_outside", "layer_exits")


# ------------------------------------------------------------------------------------------------
# figures
# ------------------------------------------------------------------------------------------------
def figure_jobs(result, fig_dir: str | Path) -> list[tuple[Any, list[Any], str]]:
    """The figures of a study result as picklable jobs ``(spec, records, png_path)`` for
    :func:`manipctl.report.plots.render_figure` (quick mode skips figures marked ``quick: false``)."""
    from manipctl.studies.rules import select

    out = []
    for spec in result.study.figures:
        if result.quick and not spec.quick:
            continue
        out.append((spec, select(result.records, spec.select), str(Path(fig_dir) / f"{spec.file}.png")))
    return out


def render_study_figures(result, fig_dir: str | Path, *, on_figure: Callable[[str], None] | None = None) -> list[dict]:
    """Render every figure of a study result into ``fig_dir`` (in this process); returns their descriptions."""
    from manipctl.report.plots import render_figure

    out = []
    for spec, recs, path in figure_jobs(result, fig_dir):
        info = render_figure(spec, recs, path)
        info["study"] = result.study.id
        out.append(info)
        if on_figure is not None:
            on_figure(info["file"])
    result.figures = out
    return out


# ------------------------------------------------------------------------------------------------
# formatting helpers
# ------------------------------------------------------------------------------------------------
def _f(v: Any, digits: int = 4) -> str:
    from manipctl.report.numbers import fmt

    return fmt(v, digits)


def _joined(vals: Sequence[Any] | None, scale: float = 1.0, digits: int = 4, absolute: bool = False,
            column_scale: float | None = None) -> str:
    """Per-joint values ``a / b / c``; with ``column_scale`` (the column's largest |value|, unscaled), values
    that are round-off against it print as 0."""
    from manipctl.report.numbers import fmt_scaled

    if not vals:
        return "–"
    out = []
    for v in vals:
        if v is None:
            out.append("–")
        else:
            x = abs(v) if absolute else v
            out.append(fmt_scaled(x * scale, abs(scale) * (column_scale or 0.0), digits))
    return " / ".join(out)


def _eta_text(eta: Any) -> str:
    if eta is None:
        return "–"
    if math.isinf(eta):
        return "∞ (no finite ball)"
    return f"{eta * 1e3:.4g} mrad" if eta < 1.0 else f"{eta:.4g} rad"


def _verdict_word(c) -> str:
    """The claim's outcome in capitals: HOLDS, DOES NOT HOLD or NO MEASURABLE DIFFERENCE."""
    from manipctl.report.accounting import outcome

    return outcome(c).upper()


def _agree_text(c) -> str:
    from manipctl.report.accounting import agrees

    a = agrees(c)
    return "–" if a is None else ("yes" if a else "NO")


def _counts_text(c, part_of: dict) -> str:
    from manipctl.report.accounting import counts_as

    if counts_as(c) == "check":
        return "check of the implementation"
    head = part_of.get(c.claim.id)
    return f"sub-item of finding {head}" if head else "finding"


def _claim_cell(c, part_of: dict) -> str:
    from manipctl.report.accounting import counts_as

    text = f"{c.claim.id}: {c.claim.text}" + (f" — {c.claim.note}" if c.claim.note else "")
    if counts_as(c) == "check":
        return f"[check of the implementation] {text}"
    head = part_of.get(c.claim.id)
    return f"{text} [sub-item of finding {head}]" if head else text


def _expect_text(c) -> str:
    return {"holds": "holds", "fails": "does not hold", "none": "–"}[c.claim.expect]


_DISPLAY = {"rad": (1e3, " mrad"), "rad/s": (1e3, " mrad/s"), "rad/s^2": (1.0, " rad/s²"), "V": (1.0, " V"),
            "V/s": (1.0, " V/s"), "s": (1.0, " s"), "": (1.0, "")}


def _with_unit(v: Any, unit: str, reference: Any = None) -> str:
    """``v`` in display units; a value that is round-off against ``reference`` (a rule's threshold) prints
    as ``< 1e-11`` (ROUNDOFF x the reference)."""
    from manipctl.report.numbers import fmt_small

    scale, suffix = _DISPLAY.get(unit, (1.0, f" {unit}"))
    if v is None or isinstance(v, bool) or not isinstance(v, (int, float)):
        return _f(v)
    ref = reference * scale if isinstance(reference, (int, float)) and not isinstance(reference, bool) else None
    return fmt_small(v * scale, ref) + suffix


def _decisive_text(c) -> str:
    v = c.verdict
    d = v.decisive
    if d is None:
        return v.summary
    if v.quantity in ("run status", "certificate"):
        return v.summary
    rel = ""
    if v.op is not None and v.threshold is not None:
        rel = (f"; needs within 1 ± {_with_unit(v.threshold, v.unit)}" if v.op == "within"
               else f"; needs {v.op} {_with_unit(v.threshold, v.unit)}")
    where = f" ({d.where}{rel})" if d.where else (f" ({rel[2:]})" if rel else "")
    value = _with_unit(d.value, v.unit, v.threshold)
    return f"{v.quantity} {'' if value.startswith('<') else '= '}{value}{where}"


# ------------------------------------------------------------------------------------------------
# metrics
# ------------------------------------------------------------------------------------------------
def metrics_rows(results: Sequence[Any]) -> list[dict]:
    """One flat row per simulated record of every study (SI units; ``metric[joint]`` columns)."""
    rows = []
    for res in results:
        for r in res.records:
            if r.kind != "simulation":
                continue
            p = r.planned
            c = r.certificate
            row = {"study": res.study.id, "study_name": res.study.slug, "case": r.case, "label": r.label,
                   "robot": r.robot_name, "controller": r.controller, "design": r.design_text,
                   "payload_kg": p.params.get("payload"),
                   "varied": "; ".join(f"{k}={v}" for k, v in p.params.items() if k != "payload"),
                   "status": r.status, "message": r.message, "run_folder": r.run_folder or "",
                   "certificate": c.get("name"), "test_matrix_min_eig": c.get("test_matrix_min_eig"),
                   "eta_rad": c.get("eta"), "certificate_holds": c.get("holds"),
                   "input_gain_kappa": c.get("input_gain_kappa")}
            for m in _JOINT_METRICS:
                for j, v in zip(r.joints, r.metrics.get(m) or []):
                    row[f"{m}[{j}]"] = v
            rows.append(row)
    return rows


def _csv_text(rows: Sequence[dict]) -> str:
    cols: list[str] = []
    for r in rows:
        for k in r:
            if k not in cols:
                cols.append(k)
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=cols, lineterminator="\n")
    w.writeheader()
    for r in rows:
        w.writerow({k: ("" if v is None else (repr(v) if isinstance(v, float) else v)) for k, v in r.items()})
    return buf.getvalue()


def _md_escape(text: str) -> str:
    return str(text).replace("|", "\\|").replace("\n", " ")


def _md_table(header: Sequence[str], rows: Sequence[Sequence[str]]) -> str:
    out = ["| " + " | ".join(_md_escape(h) for h in header) + " |",
           "|" + "|".join("---" for _ in header) + "|"]
    for r in rows:
        out.append("| " + " | ".join(_md_escape(c) for c in r) + " |")
    return "\n".join(out)


_METRIC_HEADER = ("run", "status", "max |e_q| [mrad]", "RMS e_q [mrad]", "final e_q [mrad]", "max |e_qd| [mrad/s]",
                  "max |e_qdd| [rad/s²]", "max |u| [V]", "TV(u) [V/s]", "saturated [%]", "layer exits")


_METRIC_COLUMNS = (("max_e_q", 1e3, 4), ("rms_e_q", 1e3, 4), ("final_e_q", 1e3, 4), ("max_e_qd", 1e3, 4),
                   ("max_e_qdd", 1.0, 4), ("max_u", 1.0, 4), ("tv_u_per_s", 1.0, 4), ("frac_saturated", 100.0, 3),
                   ("layer_exits", 1.0, 4))


def status_text(r, physical: dict | None = None) -> str:
    """A run's status as the report shows it: ``ok``, ``diverged: ...``, or ``non-physical (...)`` when its peak
    voltage or current lies far beyond the drive's ratings (:func:`manipctl.report.numbers.physical_status`)."""
    info = (physical or {}).get(r.planned.run_key) or {}
    why = info.get("nonphysical")
    if r.status == "ok":
        base = "ok"
    elif not r.message:
        base = r.status
    else:
        base = r.message if r.message.startswith(r.status + " ") else f"{r.status}: {r.message}"
    if why:
        return f"non-physical ({base}): {why}"
    return base


def _metric_cells(r, scales: dict | None = None, physical: dict | None = None) -> list[str]:
    m = r.metrics
    scales = scales or {}
    return [r.label, status_text(r, physical)] + [_joined(m.get(k), sc, d, column_scale=scales.get(k))
                                                  for k, sc, d in _METRIC_COLUMNS]


def _study_metric_rows(res, physical: dict | None = None) -> list[list[str]]:
    from manipctl.report.numbers import column_scale

    recs = [r for r in res.records if r.kind == "simulation"]
    scales = {k: column_scale(r.metrics.get(k) or [] for r in recs) for k, _, _ in _METRIC_COLUMNS}
    return [_metric_cells(r, scales, physical) for r in recs]


def write_metrics(results: Sequence[Any], out_dir: str | Path, physical: dict | None = None) -> None:
    """``metrics.csv`` (every run, SI) and ``metrics.md`` (per study, errors in mrad)."""
    out_dir = Path(out_dir)
    atomic_write_text(out_dir / "metrics.csv", _csv_text(metrics_rows(results)))
    parts = ["# Metrics of every run", "",
             "Per joint values are listed joint 1 / joint 2 / joint 3. Errors are true (not measured) "
             "tracking errors over the control samples; TV(u) is the total variation of the applied voltage "
             "per second (a chattering measure). SI values are in metrics.csv.", ""]
    for res in results:
        rows = _study_metric_rows(res, physical)
        if not rows:
            continue
        parts += [f"## Study {res.study.id}: {res.study.title}", "", _md_table(_METRIC_HEADER, rows), ""]
    atomic_write_text(out_dir / "metrics.md", "\n".join(parts) + "\n")


# ------------------------------------------------------------------------------------------------
# tables (Table 5-1 / 5-2 analogues)
# ------------------------------------------------------------------------------------------------
def _value_of(r, name: str) -> Any:
    if name.startswith("cert."):
        return r.certificate.get(name[5:])
    vals = r.metrics.get(name)
    if not vals:
        return None
    return max(abs(v) for v in vals if v is not None)


def _row_key(r, rows: str) -> Any:
    if rows == "case_label":
        return r.planned.case_label
    return r.params.get(rows)


def table_rows(res, table) -> tuple[list[str], list[list[Any]]]:
    """(header, rows of raw values) of a study's table: one row per value of ``table.rows`` (a parameter,
    or ``case_label``: one row per case label)."""
    from manipctl.studies.rules import param_equal, select
    from manipctl.studies.runner import param_text

    keys: list[Any] = []
    for col in table.columns:
        for r in select(res.records, col.select):
            v = _row_key(r, table.rows)
            if not any(param_equal(v, k) for k in keys):
                keys.append(v)
    header = ["controller" if table.rows == "case_label" else table.rows]
    for col in table.columns:
        for name in col.values:
            header.append(f"{col.label}: {_value_label(name)}")
    rows = []
    for k in keys:
        row: list[Any] = [k if table.rows == "case_label" else param_text(table.rows, k)]
        for col in table.columns:
            recs = [r for r in select(res.records, col.select) if param_equal(_row_key(r, table.rows), k)]
            for name in col.values:
                row.append(_value_of(recs[0], name) if recs else None)
        rows.append(row)
    return header, rows


def _value_label(name: str) -> str:
    return {"cert.eta": "eta", "cert.test_matrix_min_eig": "λ_min(W)", "cert.holds": "holds",
            "cert.effective_min_eig": "effective λ_min", "cert.input_gain_kappa": "kappa",
            "max_e_q": "max |e_q| (worst joint)"}.get(name, name)


def _cell(name_header: str, v: Any) -> str:
    if "eta" in name_header and isinstance(v, float):
        return _eta_text(v)
    if "max |e_q|" in name_header and isinstance(v, float):
        return f"{v * 1e3:.4g} mrad"
    return _f(v)


def write_tables(results: Sequence[Any], out_dir: str | Path) -> list[dict]:
    """Write every study table as ``<name>.md`` and ``<name>.csv``; returns their descriptions."""
    out = []
    for res in results:
        for t in res.study.tables:
            header, rows = table_rows(res, t)
            md = [f"# {t.title}", "", f"Study {res.study.id} ({res.study.title}).", ""]
            md.append(_md_table(header, [[row[0]] + [_cell(h, v) for h, v in zip(header[1:], row[1:])] for row in rows]))
            if t.note:
                md += ["", t.note]
            atomic_write_text(Path(out_dir) / f"{t.name}.md", "\n".join(md) + "\n")
            csv_rows = [dict(zip(header, [row[0]] + list(row[1:]))) for row in rows]
            atomic_write_text(Path(out_dir) / f"{t.name}.csv", _csv_text(csv_rows))
            out.append({"study": res.study.id, "name": t.name, "title": t.title, "header": header, "rows": rows,
                        "note": t.note})
    return out


# ------------------------------------------------------------------------------------------------
# verdicts
# ------------------------------------------------------------------------------------------------
def write_verdicts(results: Sequence[Any], out_dir: str | Path, meta: dict | None = None) -> dict:
    """``verdicts.json``: every claim with its verdict, outcome and what it counts as (finding, sub-item of a
    finding, check), and a summary that counts findings, checks and expectations apart."""
    from manipctl.report.accounting import account, agrees, counts_as, outcome, summary_line

    acc = account(results)
    claims = [c.to_dict() | {"study_title": res.study.title, "outcome": outcome(c), "counts_as": counts_as(c),
                             "part_of": acc.part_of.get(c.claim.id), "agrees_with_expectation": agrees(c)}
              for res in results for c in res.claims]
    n_hold = sum(1 for c in claims if c["holds"])
    agree = [c["agrees_with_expectation"] for c in claims if c["agrees_with_expectation"] is not None]
    o = acc.outcomes()
    doc = {"meta": meta or {}, "summary": {"claims": len(claims), "hold": n_hold, "do_not_hold": len(claims) - n_hold,
                                           "with_expectation": len(agree), "agree": sum(agree),
                                           "disagree": len(agree) - sum(agree),
                                           "findings": len(acc.findings), "findings_hold": o["holds"],
                                           "findings_do_not_hold": o["does not hold"],
                                           "findings_no_measurable_difference": o["no measurable difference"],
                                           "sub_items": len(acc.part_of), "checks": len(acc.checks),
                                           "checks_pass": sum(1 for _, c in acc.checks if outcome(c) == "holds"),
                                           "line": summary_line(results)},
           "findings": [{"study": f.study, "id": f.head.claim.id, "outcome": outcome(f.head),
                         "sub_items": [{"study": sid, "id": c.claim.id, "outcome": outcome(c)} for sid, c in f.parts]}
                        for f in acc.findings],
           "checks": [{"study": sid, "id": c.claim.id, "outcome": outcome(c)} for sid, c in acc.checks],
           "claims": claims}
    atomic_write_json(Path(out_dir) / "verdicts.json", doc)
    return doc


_FINDINGS_HEADER = ("study", "finding", "sub-items (same result elsewhere)", "verdict", "deciding number", "expected",
                    "agrees")
_CHECKS_HEADER = ("study", "check of the implementation", "verdict", "deciding number")
_ALL_HEADER = ("study", "claim", "counts as", "verdict", "deciding number", "expected", "agrees")


def verdict_sections(results: Sequence[Any]) -> dict:
    """The Verdicts section shared by both reports: the summary line and three tables (rows + cell classes):
    ``findings`` (one row per finding, its sub-items named), ``checks`` (checks of the implementation) and
    ``claims`` (every claim, with what it counts as)."""
    from manipctl.report.accounting import account, outcome, summary_line

    acc = account(results)
    frows, fcls = [], []
    for f in acc.findings:
        c = f.head
        subs = "; ".join(f"{p.claim.id} (study {sid}): {outcome(p)}" for sid, p in f.parts) or "–"
        frows.append((str(f.study), f"{c.claim.id}: {c.claim.text}", subs, _verdict_word(c), _decisive_text(c),
                      _expect_text(c), _agree_text(c)))
        fcls.append(_claim_classes(c, 7, 3, 6))
    crows, ccls = [], []
    for sid, c in acc.checks:
        crows.append((str(sid), f"{c.claim.id}: {c.claim.text}", _verdict_word(c), _decisive_text(c)))
        ccls.append(_claim_classes(c, 4, 2, None))
    arows, acls = [], []
    for res in results:
        for c in res.claims:
            arows.append((str(res.study.id), f"{c.claim.id}: {c.claim.text}", _counts_text(c, acc.part_of),
                          _verdict_word(c), _decisive_text(c), _expect_text(c), _agree_text(c)))
            acls.append(_claim_classes(c, 7, 3, 6))
    return {"line": summary_line(results), "part_of": acc.part_of,
            "findings": (frows, fcls), "checks": (crows, ccls), "claims": (arows, acls)}


_VERDICTS_INTRO = ("A *finding* is one result, counted once: where other studies report the same result (the "
                   "same certificate failure, the same run) they are its sub-items. *Checks of the "
                   "implementation* (algebraic identities of the eta formula) are listed apart: they test the "
                   "code, not the thesis. A claim decided by a difference below the resolution its rule states "
                   "(e.g. 1 %) reads *no measurable difference*.")


def verdict_table_text(results: Sequence[Any], width: int = 60) -> list[tuple[str, ...]]:
    """Rows (study, claim, verdict, deciding number, expected, agrees) for terminals and READMEs."""
    rows = []
    for res in results:
        for c in res.claims:
            text = c.claim.text if len(c.claim.text) <= width else c.claim.text[: width - 1] + "…"
            rows.append((f"{res.study.id}", f"{c.claim.id}: {text}", _verdict_word(c), _decisive_text(c),
                         _expect_text(c), _agree_text(c)))
    return rows


# ------------------------------------------------------------------------------------------------
# per-study content shared by the Markdown and HTML reports
# ------------------------------------------------------------------------------------------------
def _designs(res) -> list[tuple[Any, list[Any]]]:
    """Unique designs of a study (records grouped by design key), in order."""
    groups: dict[str, list[Any]] = {}
    for r in res.records:
        if r.kind == "trajectory":
            continue
        groups.setdefault(r.planned.design_key, []).append(r)
    return [(v[0], v) for v in groups.values()]


_CERT_HEADER = ("design", "controller and options", "test matrix", "λ_min(W)", "effective λ_min", "eta (certified radius)",
                "certificate holds", "notes")


def _design_label(r) -> str:
    from manipctl.studies.runner import param_text
    from manipctl.studies.spec import _scenario_fields

    scen = set(_scenario_fields())
    parts = [r.planned.case_label] + ([] if r.robot_name in r.planned.case_label else [r.robot_name])
    for k, v in r.params.items():
        if k != "payload" and k not in scen:
            parts.append(param_text(k, v))
    return ", ".join(parts)


def _cert_cells(r) -> list[str]:
    c = r.certificate
    holds = c.get("holds")
    hold_text = "none (no robust certificate)" if holds is None else ("yes" if holds else "no")
    notes = list(c.get("notes") or [])
    if c.get("input_gain_kappa") is not None:
        notes = [f"input-gain uncertainty kappa = {c['input_gain_kappa']:.4g} (must be < 1)"] + \
                [n for n in notes if not n.startswith("input-gain")]
    return [_design_label(r), f"{r.controller}: {r.design_text}", c.get("name") or "–", _f(c.get("test_matrix_min_eig")),
            _f(c.get("effective_min_eig")), _eta_text(c.get("eta")), hold_text, "; ".join(notes) or "–"]



# ------------------------------------------------------------------------------------------------
# reproducibility block, shared warnings, parameters (shared by the Markdown and HTML reports)
# ------------------------------------------------------------------------------------------------
def _seconds(vals: Sequence[Any] | None) -> str:
    if not vals:
        return "–"
    return ", ".join(_f(v) for v in vals)


def reproducibility_rows(block: dict | None) -> list[tuple[str, str]]:
    """(field, value) rows of the reproducibility block (:func:`manipctl.report.provenance.reproducibility_block`)."""
    if not block:
        return []
    code = block.get("code") or {}
    if code.get("git_commit"):
        dirty = code.get("git_dirty")
        code_text = (f"git commit {code['git_commit']}" + (
            f" (dirty: {code.get('git_changed_paths', 0)} changed or untracked paths in the work tree)" if dirty
            else " (clean work tree)") + f"; manipctl {code.get('version', '')}")
    else:
        code_text = f"manipctl {code.get('version', '')} (not a git checkout: no commit)"
    versions = block.get("versions") or {}
    plat = block.get("platform") or {}
    mode = block.get("mode", "")
    mode_text = mode + (" (each study's quick settings: fewer loads, its quick step and horizon; "
                        "docs/reproduce.md, Quick and full)" if mode == "quick" else " (every load, the studies' own "
                                                                                     "step and horizon)")
    dec = block.get("decomposition") or {}
    return [("command", block.get("command") or "–"), ("mode", mode_text), ("code", code_text),
            ("versions", ", ".join(f"{k} {v}" for k, v in versions.items())),
            ("platform", f"{plat.get('platform', '')}; CPU {plat.get('cpu', '')} ({plat.get('cpus', '')} CPUs)"),
            ("configuration hash", f"sha256 {block.get('config_hash', '')} (of {block.get('config_hash_of', '')})"),
            ("decomposition", f"{dec.get('samples', '')} region samples, seed {dec.get('seed', '')}")]


_SETTINGS_HEADER = ("study", "mode", "runs", "RK4 step [s]", "control period [s]", "coordinator period [s]",
                    "horizon [s]")


def settings_rows(block: dict | None) -> list[list[str]]:
    """Per study: the steps, control periods, coordinator periods and horizons its runs used."""
    rows = []
    for st in (block or {}).get("studies") or []:
        rows.append([str(st.get("id")), st.get("mode", ""), str(st.get("runs", 0)), _seconds(st.get("step_s")),
                     _seconds(st.get("control_period_s")), _seconds(st.get("coordinator_period_s")),
                     _seconds(st.get("horizon_s"))])
    return rows


def shared_warnings(results: Sequence[Any]) -> list[tuple[str, str, list[int]]]:
    """Warnings (the runner's notes) that several studies raised: (id W1.., text, study ids), each once."""
    seen: dict[str, list[int]] = {}
    for res in results:
        for n in res.notes:
            ids = seen.setdefault(n, [])
            if res.study.id not in ids:
                ids.append(res.study.id)
    shared = [(n, ids) for n, ids in seen.items() if len(ids) > 1]
    return [(f"W{k + 1}", n, ids) for k, (n, ids) in enumerate(shared)]


def _study_notes(res, shared: Sequence[tuple[str, str, list[int]]]) -> list[str]:
    """A study's notes with the shared warnings replaced by one line naming them."""
    texts = {t: wid for wid, t, _ in shared}
    own = list(res.study.notes) + [n for n in res.notes if n not in texts]
    refs = [texts[n] for n in res.notes if n in texts]
    if refs:
        own.append(f"Also raised here: warning{'s' if len(refs) > 1 else ''} {', '.join(refs)} (listed once under "
                   "Warnings, with the studies that raised them).")
    return own


def _warning_line(wid: str, text: str, ids: Sequence[int]) -> str:
    return f"{wid} ({len(ids)} studies: {', '.join(str(i) for i in ids)}): {text}"


def _parameter_tables(parameters: dict | None) -> list[dict]:
    if not parameters:
        return []
    from manipctl.report.parameters import parameter_tables

    return parameter_tables(parameters)


_SUMMARY_INTRO = ("The whole reproduction at a glance, drawn from the records of every study in this report: "
                  "A, every law and baseline against the true payload per joint, with the certified radius where a "
                  "certificate holds; B, tracking error against feedback effort; C, which certificate holds for "
                  "which law and arm. The verdicts of the claims follow below.")

_PARAMETERS_INTRO = ("The values the runs used, taken from the objects the runner built: the robot files, each "
                     "design's description and each run's scenario (parameters.json holds them in full "
                     "precision). Designs are numbered D1, D2, ...; each study names the designs it uses.")

# ------------------------------------------------------------------------------------------------
# Markdown
# ------------------------------------------------------------------------------------------------
_HOW_TO_READ = (
    "Each case study of the thesis (methods §9.2) is simulated on a real arm model (`puma3`: the first three "
    "links of the PUMA 560 with motors and gears; `puma3-hd`: heavy-drive variant, methods §13.5). Controllers "
    "are designed once for the design payload range and are never told the true payload. Every claim of the "
    "thesis (and every expectation manipctl states for it) is decided by a rule computed from "
    "the metrics in this report; the verdict says whether it **holds** and gives the number that decides it "
    "(the worst case over every run and joint the rule checks). *Expected* is what the manipctl behaviour "
    "targets or the reference values of an independent prototype (methods §13) predict; *agrees* compares it with the verdict "
    "(– where nothing was predicted). A claim that does not hold is reported with its numbers. Certificates "
    "are the thesis's sufficient conditions: λ_min(W) > 0 for the test matrix and a finite certified radius "
    "eta (in scaled error coordinates; it bounds every joint's position error). Errors are in mrad, inputs in V.")


def write_report_md(results: Sequence[Any], out_dir: str | Path, tables: Sequence[dict], meta: dict,
                    parameters: dict | None = None, summary: Sequence[dict] = ()) -> Path:
    """``report.md`` with relative links to ``figures/*.png``; ``parameters`` from
    :func:`manipctl.report.parameters.collect_parameters` (the Parameters section and the physical labels)."""
    physical = (parameters or {}).get("physical") or {}
    shared = shared_warnings(results)
    L: list[str] = [f"# {meta.get('title', 'manipctl case studies')}", ""]
    L += [f"manipctl {meta.get('version', '')} · mode: {meta.get('mode', '')} · {meta.get('n_runs', 0)} runs · "
          f"wall time {meta.get('wall_time_s', 0):.0f} s", ""]
    if summary:
        L += ["## What the reproduction shows", "", _SUMMARY_INTRO, ""]
        for fi in summary:
            L += [f"![{fi['file']}](figures/{fi['file']})", "", f"*{fi['caption']}*", ""]
    block = meta.get("reproducibility")
    if block:
        L += ["## Reproducibility", "", _md_table(("field", "value"), reproducibility_rows(block)), "",
              "Settings the runs used, per study:", "", _md_table(_SETTINGS_HEADER, settings_rows(block)), ""]
    L += ["## How to read this report", "", _HOW_TO_READ, ""]
    vs = verdict_sections(results)
    L += ["## Verdicts", "", vs["line"], "", _VERDICTS_INTRO, "", "### Findings", "",
          _md_table(_FINDINGS_HEADER, vs["findings"][0]), ""]
    if vs["checks"][0]:
        L += ["### Checks of the implementation", "", _md_table(_CHECKS_HEADER, vs["checks"][0]), ""]
    L += ["### Every claim", "", _md_table(_ALL_HEADER, vs["claims"][0]), ""]
    if tables:
        L += ["## Tables", ""]
        for t in tables:
            L += [f"### {t['title']}", "",
                  _md_table(t["header"], [[row[0]] + [_cell(h, v) for h, v in zip(t["header"][1:], row[1:])]
                                          for row in t["rows"]]), ""]
            if t["note"]:
                L += [t["note"], ""]
    ptables = _parameter_tables(parameters)
    if ptables:
        L += ["## Parameters", "", _PARAMETERS_INTRO, ""]
        for t in ptables:
            L += [f"### {t['title']}", "", _md_table(t["header"], t["rows"]), ""]
            if t["note"]:
                L += [t["note"], ""]
    if shared:
        L += ["## Warnings", "", "Warnings raised in several studies, each listed once with the studies that "
              "raised it.", ""] + [f"- {_warning_line(*w)}" for w in shared] + [""]
    for res in results:
        s = res.study
        L += [f"## Study {s.id}: {s.title}", ""]
        ref = ", ".join(x for x in (f"thesis §{s.section}" if s.section else "",
                                    f"Figs {s.figure_numbers}" if s.figure_numbers else "") if x)
        if ref:
            L += [f"*{ref}*", ""]
        if s.summary:
            L += [s.summary.strip(), ""]
        L += ["### Claims", ""]
        L.append(_md_table(("claim", "verdict", "deciding number", "rule", "expected", "agrees"),
                           [(_claim_cell(c, vs["part_of"]), _verdict_word(c), _decisive_text(c), c.verdict.rule_text,
                             _expect_text(c), _agree_text(c)) for c in res.claims]))
        L.append("")
        cert_rows = [_cert_cells(r) for r, _ in _designs(res)]
        if cert_rows:  # a study without designs (the desired motion only) has no certificates
            L += ["### Certificates", "", _md_table(_CERT_HEADER, cert_rows), ""]
        if res.figures:
            L += ["### Figures", ""]
            for fi in res.figures:
                L += [f"![{fi['file']}](figures/{fi['file']})", "", f"*{fi['caption']}*", ""]
        rows = _study_metric_rows(res, physical)
        if rows:
            L += ["### Metrics", "", _md_table(_METRIC_HEADER, rows), ""]
        if parameters:
            from manipctl.report.parameters import design_ids

            ids = design_ids(parameters, s.id)
            if ids:
                L += [f"Designs of this study (see Parameters): {', '.join(ids)}.", ""]
        notes = _study_notes(res, shared)
        if notes:
            L += ["### Notes", ""] + [f"- {n}" for n in notes] + [""]
    path = Path(out_dir) / "report.md"
    atomic_write_text(path, "\n".join(L) + "\n")
    return path


# ------------------------------------------------------------------------------------------------
# HTML
# ------------------------------------------------------------------------------------------------
_CSS = """
body{font-family:-apple-system,Segoe UI,Helvetica,Arial,sans-serif;margin:0 auto;max-width:1200px;padding:0 1.2em 3em;
color:#1b1b1b;line-height:1.45}
h1{margin-top:1em}h2{border-bottom:2px solid #ddd;padding-bottom:.2em;margin-top:2.2em}
table{border-collapse:collapse;margin:.6em 0 1.2em;font-size:.86em;width:100%}
th,td{border:1px solid #ccc;padding:.25em .45em;vertical-align:top;text-align:left}
th{background:#f1f1f1}
td.holds{background:#dff3df;font-weight:bold;white-space:nowrap}td.fails{background:#f9dada;font-weight:bold;white-space:nowrap}
td.nmd{background:#eeeeee;font-weight:bold}
td.agree{color:#1c6b1c}td.disagree{color:#a00;font-weight:bold}
figure{margin:1em 0 1.6em}figure img{max-width:100%;border:1px solid #ddd}
figcaption{font-size:.88em;color:#333;margin-top:.3em}
.meta{color:#555}.ref{color:#555;font-style:italic}.small{font-size:.85em;color:#555}
nav ol{columns:2;font-size:.92em}
code{background:#f4f4f4;padding:0 .2em}
"""

_CHECK_JS = """
<script>
window.addEventListener('load', function () {
  var imgs = document.querySelectorAll('img.figure');
  var ok = 0, bad = [];
  imgs.forEach(function (im) { if (im.complete && im.naturalWidth > 0) { ok++; } else { bad.push(im.alt); } });
  var el = document.getElementById('figure-check');
  el.setAttribute('data-total', imgs.length);
  el.setAttribute('data-loaded', ok);
  el.setAttribute('data-failed', bad.join(','));
  el.textContent = ok + ' of ' + imgs.length + ' figures loaded' + (bad.length ? ' (failed: ' + bad.join(', ') + ')' : '');
});
</script>
"""


def _h(text: Any) -> str:
    return html.escape(str(text))


def _inline_md(text: str) -> str:
    """Escape ``text`` and turn its **bold**, *italic* and `code` spans into HTML."""
    import re

    t = _h(text)
    t = re.sub(r"\*\*(.+?)\*\*", r"<b>\1</b>", t)
    t = re.sub(r"\*(.+?)\*", r"<i>\1</i>", t)
    return re.sub(r"`(.+?)`", r"<code>\1</code>", t)


def _html_table(header: Sequence[str], rows: Sequence[Sequence[str]], classes: Sequence[Sequence[str]] | None = None,
                table_id: str | None = None) -> str:
    out = [f'<table{f" id={chr(34)}{table_id}{chr(34)}" if table_id else ""}>',
           "<thead><tr>" + "".join(f"<th>{_h(c)}</th>" for c in header) + "</tr></thead><tbody>"]
    for k, r in enumerate(rows):
        cls = classes[k] if classes else [""] * len(r)
        out.append("<tr>" + "".join(f'<td class="{c}">{_h(v)}</td>' if c else f"<td>{_h(v)}</td>"
                                    for v, c in zip(r, cls)) + "</tr>")
    out.append("</tbody></table>")
    return "\n".join(out)


def _claim_classes(c, n_cols: int, verdict_col: int, agree_col: int | None) -> list[str]:
    cls = [""] * n_cols
    from manipctl.report.accounting import agrees, outcome

    o = outcome(c)
    cls[verdict_col] = "holds" if o == "holds" else ("nmd" if o == "no measurable difference" else "fails")
    a = agrees(c)
    if agree_col is not None:
        cls[agree_col] = "" if a is None else ("agree" if a else "disagree")
    return cls


def _img_tag(path: Path, alt: str) -> str:
    data = base64.b64encode(path.read_bytes()).decode("ascii")
    return f'<img class="figure" alt="{_h(alt)}" src="data:image/png;base64,{data}">'


def write_report_html(results: Sequence[Any], out_dir: str | Path, tables: Sequence[dict], meta: dict,
                      parameters: dict | None = None, summary: Sequence[dict] = ()) -> Path:
    """``report.html``: self-contained (figures embedded as data: URIs), no network fetches."""
    out_dir = Path(out_dir)
    physical = (parameters or {}).get("physical") or {}
    shared = shared_warnings(results)
    H: list[str] = ["<!DOCTYPE html>", '<html lang="en"><head><meta charset="utf-8">',
                    f"<title>{_h(meta.get('title', 'manipctl case studies'))}</title>",
                    f"<style>{_CSS}</style></head><body>"]
    H.append(f"<h1>{_h(meta.get('title', 'manipctl case studies'))}</h1>")
    H.append(f'<p class="meta">manipctl {_h(meta.get("version", ""))} · mode: {_h(meta.get("mode", ""))} · '
             f'{meta.get("n_runs", 0)} runs · {meta.get("n_figures", 0)} figures · wall time '
             f'{meta.get("wall_time_s", 0):.0f} s · command: <code>{_h(meta.get("command", ""))}</code></p>')
    if summary:
        H.append(f'<h2 id="summary">What the reproduction shows</h2><p>{_inline_md(_SUMMARY_INTRO)}</p>')
        for fi in summary:
            H.append(f'<figure id="{_h(Path(fi["file"]).stem)}">{_img_tag(Path(fi["path"]), fi["file"])}'
                     f"<figcaption><b>{_h(fi['file'])}</b>: {_h(fi['caption'])}</figcaption></figure>")
    block = meta.get("reproducibility")
    if block:
        H.append('<h2 id="reproducibility">Reproducibility</h2>')
        H.append(_html_table(("field", "value"), reproducibility_rows(block), table_id="reproducibility-table"))
        H.append("<p>Settings the runs used, per study:</p>")
        H.append(_html_table(_SETTINGS_HEADER, settings_rows(block), table_id="settings-table"))
    H.append(f"<h2>How to read this report</h2><p>{_inline_md(_HOW_TO_READ)}</p>")
    vs = verdict_sections(results)
    H.append(f'<h2 id="verdicts">Verdicts</h2><p id="verdict-line"><b>{_h(vs["line"])}</b></p>'
             f"<p>{_inline_md(_VERDICTS_INTRO)}</p>")
    H.append("<h3>Findings</h3>")
    H.append(_html_table(_FINDINGS_HEADER, *vs["findings"], table_id="findings-table"))
    if vs["checks"][0]:
        H.append("<h3>Checks of the implementation</h3>")
        H.append(_html_table(_CHECKS_HEADER, *vs["checks"], table_id="checks-table"))
    H.append("<h3>Every claim</h3>")
    H.append(_html_table(_ALL_HEADER, *vs["claims"], table_id="verdict-table"))
    H.append("<nav><h2>Case studies</h2><ol>" + "".join(
        f'<li><a href="#{res.study.slug}">Study {res.study.id}: {_h(res.study.title)}</a></li>' for res in results)
        + "</ol></nav>")
    if tables:
        H.append("<h2>Tables</h2>")
        for t in tables:
            H.append(f"<h3>{_h(t['title'])}</h3>")
            H.append(_html_table(t["header"], [[row[0]] + [_cell(h, v) for h, v in zip(t["header"][1:], row[1:])]
                                               for row in t["rows"]]))
            if t["note"]:
                H.append(f'<p class="small">{_h(t["note"])}</p>')
    ptables = _parameter_tables(parameters)
    if ptables:
        H.append(f'<h2 id="parameters">Parameters</h2><p>{_h(_PARAMETERS_INTRO)}</p>')
        for t in ptables:
            H.append(f"<h3>{_h(t['title'])}</h3>")
            H.append(_html_table(t["header"], t["rows"]))
            if t["note"]:
                H.append(f'<p class="small">{_h(t["note"])}</p>')
    if shared:
        H.append('<h2 id="warnings">Warnings</h2><p>Warnings raised in several studies, each listed once with the '
                 'studies that raised it.</p><ul>' + "".join(f"<li>{_h(_warning_line(*w))}</li>" for w in shared)
                 + "</ul>")
    for res in results:
        s = res.study
        H.append(f'<h2 id="{s.slug}">Study {s.id}: {_h(s.title)}</h2>')
        ref = ", ".join(x for x in (f"thesis §{s.section}" if s.section else "",
                                    f"Figs {s.figure_numbers}" if s.figure_numbers else "") if x)
        if ref:
            H.append(f'<p class="ref">{_h(ref)}</p>')
        if s.summary:
            H.append(f"<p>{_h(s.summary.strip())}</p>")
        H.append("<h3>Claims</h3>")
        rows = [(_claim_cell(c, vs["part_of"]), _verdict_word(c), _decisive_text(c), c.verdict.rule_text,
                 _expect_text(c), _agree_text(c)) for c in res.claims]
        H.append(_html_table(("claim", "verdict", "deciding number", "rule", "expected", "agrees"), rows,
                             [_claim_classes(c, 6, 1, 5) for c in res.claims]))
        cert_rows = [_cert_cells(r) for r, _ in _designs(res)]
        if cert_rows:  # a study without designs (the desired motion only) has no certificates
            H.append("<h3>Certificates</h3>")
            H.append(_html_table(_CERT_HEADER, cert_rows))
        if res.figures:
            H.append("<h3>Figures</h3>")
            for fi in res.figures:
                H.append(f"<figure>{_img_tag(Path(fi['path']), fi['file'])}"
                         f"<figcaption><b>{_h(fi['file'])}</b>: {_h(fi['caption'])}</figcaption></figure>")
        mrows = _study_metric_rows(res, physical)
        if mrows:
            H.append("<h3>Metrics</h3>")
            H.append('<p class="small">Per-joint values: joint 1 / joint 2 / joint 3.</p>')
            H.append(_html_table(_METRIC_HEADER, mrows))
        if parameters:
            from manipctl.report.parameters import design_ids

            ids = design_ids(parameters, s.id)
            if ids:
                H.append(f'<p class="small">Designs of this study (see <a href="#parameters">Parameters</a>): '
                         f'{_h(", ".join(ids))}.</p>')
        notes = _study_notes(res, shared)
        if notes:
            H.append("<h3>Notes</h3><ul>" + "".join(f"<li>{_h(x)}</li>" for x in notes) + "</ul>")
    H.append('<hr><p class="small" id="figure-check" data-total="" data-loaded="">figure check runs when the page '
             'has loaded</p>')
    H.append(_CHECK_JS)
    H.append("</body></html>")
    path = out_dir / "report.html"
    atomic_write_text(path, "\n".join(H) + "\n")
    return path


def write_all(results: Sequence[Any], out_dir: str | Path, meta: dict, parameters: dict | None = None,
              summary: Sequence[dict] | None = None) -> dict:
    """Metrics, tables, verdicts, ``parameters.json`` (when ``parameters`` is given) and both reports (figures
    must have been rendered). ``summary``: the summary figures' descriptions
    (:func:`manipctl.report.summary.render_summary_figure`); drawn here from the records when not given.
    Returns the paths."""
    out_dir = Path(out_dir)
    if summary is None:
        from manipctl.report.summary import render_summary

        summary = render_summary(results, out_dir / "figures")
    physical = (parameters or {}).get("physical") or {}
    write_metrics(results, out_dir, physical)
    tables = write_tables(results, out_dir)
    meta = dict(meta)
    meta.setdefault("n_figures", sum(len(r.figures) for r in results) + len(summary))
    if parameters is not None:
        from manipctl.report.parameters import PARAMETERS_FILE

        atomic_write_json(out_dir / PARAMETERS_FILE, {"reproducibility": meta.get("reproducibility"), **parameters})
        # render from what the file holds, so a report regenerated from parameters.json is the same text
        import json

        parameters = json.loads((out_dir / PARAMETERS_FILE).read_text(encoding="utf-8"))
        parameters.pop("reproducibility", None)
    verdicts = write_verdicts(results, out_dir, meta)
    md = write_report_md(results, out_dir, tables, meta, parameters, summary)
    ht = write_report_html(results, out_dir, tables, meta, parameters, summary)
    return {"report_html": str(ht), "report_md": str(md), "verdicts": verdicts, "tables": [t["name"] for t in tables]}
