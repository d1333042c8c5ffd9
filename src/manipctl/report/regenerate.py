"""Regenerate a finished study folder's tables and reports without simulating: ``manipctl report DIR``.

A study folder written by :func:`manipctl.report.reproduce.run_studies` holds, besides the report,

    records.json        every record of every study (planned run, status, metrics, certificate, labels, run
                        folder; floats exact, non-finite values and tuples tagged) and the report's meta
    studies/<slug>.yaml the study files that ran (checked, when written, to parse to the studies that ran)
    parameters.json     the Parameters section's data and the reproducibility block

:func:`regenerate_report` reads them back, decides every claim again from the stored metrics and
certificates (the rules of :mod:`manipctl.studies.rules`; nothing is simulated or designed), and writes
``metrics.csv``, ``metrics.md``, every study table (``<name>.md`` / ``.csv``), ``verdicts.json``,
``report.md`` and ``report.html`` again, byte-identical to the originals on the same code. When every run
folder the figures use holds its time series (the default in both modes; quick mode stores those runs'
series compressed), the figures are drawn again from them; otherwise the stored PNGs are kept. The
summary figures are drawn from the records, always. The folder's manifest is rewritten with the new digests.
"""

from __future__ import annotations

import json
import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from manipctl.errors import ConfigError
from manipctl.serialization import decode, encode

__all__ = ["RECORDS_FILE", "STUDIES_DIR", "RegenerateResult", "load_results", "regenerate_report", "write_records"]

RECORDS_FILE = "records.json"
STUDIES_DIR = "studies"
RECORDS_FORMAT = "manipctl.study-records/1"


def _planned_data(p) -> dict:
    return {"study_id": p.study_id, "study_slug": p.study_slug, "case": p.case, "kind": p.kind, "label": p.label,
            "case_label": p.case_label, "params": p.params, "robot_ref": p.robot_ref,
            "payload_range": p.payload_range, "trajectory": p.trajectory,
            "options": None if p.options is None else p.options.to_dict(),
            "scenario": None if p.scenario is None else p.scenario.to_dict(), "design_key": p.design_key,
            "run_key": p.run_key, "folder_name": p.folder_name, "certify": p.certify}


def _record_data(r) -> dict:
    return {"planned": _planned_data(r.planned), "robot_name": r.robot_name, "joints": r.joints, "status": r.status,
            "message": r.message, "metrics": r.metrics, "certificate": r.certificate, "design_text": r.design_text,
            "run_folder": r.run_folder, "wall_time_s": r.wall_time_s}


def _study_text(study) -> str | None:
    """The text of the file ``study`` was loaded from, if it can be found and still parses to ``study``."""
    from manipctl.report.provenance import _study_data
    from manipctl.studies.spec import beyond_study_files, study_from_text, thesis_study_files

    text = None
    if study.base_dir is not None:
        p = Path(study.base_dir) / study.source
        if p.is_file():
            text = p.read_text(encoding="utf-8")
    else:
        for f in list(thesis_study_files()) + list(beyond_study_files()):
            if f.name == study.source:
                text = f.read_text(encoding="utf-8")
                break
    if text is None:
        return None
    try:
        again = study_from_text(text, source=study.source)
    except ConfigError:
        return None
    return text if _study_data(again) == _study_data(study) else None


def write_records(results: Sequence[Any], out_dir: str | os.PathLike, meta: dict) -> None:
    """``records.json`` and ``studies/<slug>.yaml`` (what :func:`regenerate_report` needs)."""
    from manipctl.results.atomic import atomic_write_text

    out_dir = Path(out_dir)
    studies = []
    for res in results:
        s = res.study
        text = _study_text(s)
        rel = None
        if text is not None:
            rel = f"{STUDIES_DIR}/{s.slug}.yaml"
            (out_dir / STUDIES_DIR).mkdir(parents=True, exist_ok=True)
            atomic_write_text(out_dir / rel, text)
        figures = [{k: v for k, v in fi.items() if k != "path"} for fi in res.figures]
        studies.append({"id": s.id, "slug": s.slug, "source": s.source, "study_file": rel, "quick": res.quick,
                        "notes": list(res.notes), "figures": figures, "wall_time_s": res.wall_time_s,
                        "records": [_record_data(r) for r in res.records]})
    doc = {"format": RECORDS_FORMAT, "meta": meta, "studies": studies}
    # insertion order kept (not sorted): the regenerated report lists everything in the original order
    atomic_write_text(out_dir / RECORDS_FILE, json.dumps(encode(doc, tuples=True), indent=1, allow_nan=False) + "\n")


# ------------------------------------------------------------------------------------------------
# reading back
# ------------------------------------------------------------------------------------------------
def _planned(d: dict):
    from manipctl.design.options import DesignOptions
    from manipctl.simulation.scenario import Scenario
    from manipctl.studies.runner import PlannedRun

    opts = None
    if d["options"] is not None:
        opts = DesignOptions(**{k: (tuple(v) if isinstance(v, list) else v) for k, v in d["options"].items()})
    sc = None if d["scenario"] is None else Scenario.from_dict(
        {k: (list(v) if isinstance(v, tuple) else v) for k, v in d["scenario"].items()})
    return PlannedRun(study_id=d["study_id"], study_slug=d["study_slug"], case=d["case"], kind=d["kind"],
                      label=d["label"], case_label=d["case_label"], params=d["params"], robot_ref=d["robot_ref"],
                      payload_range=d["payload_range"], trajectory=d["trajectory"], options=opts, scenario=sc,
                      design_key=d["design_key"], run_key=d["run_key"], folder_name=d["folder_name"],
                      certify=d["certify"])


def load_results(folder: str | os.PathLike) -> tuple[list[Any], dict]:
    """The StudyResults of a study folder (claims decided again from the stored records) and the meta."""
    from manipctl.studies.runner import Record, StudyResult, decide_claims
    from manipctl.studies.spec import study_from_text

    folder = Path(folder)
    path = folder / RECORDS_FILE
    if not path.is_file():
        raise ConfigError(f"{folder}: no {RECORDS_FILE} (the folder was written by an older manipctl, or is not a "
                          "study folder); run the study again to get a folder that can be regenerated")
    doc = decode(json.loads(path.read_text(encoding="utf-8")))
    if doc.get("format") != RECORDS_FORMAT:
        raise ConfigError(f"{path}: format must be {RECORDS_FORMAT!r} (got {doc.get('format')!r})")
    results = []
    for st in doc["studies"]:
        if not st.get("study_file"):
            raise ConfigError(f"{path}: study {st['id']} ({st['source']}) has no stored study file (it was not a "
                              "file, or it changed while the study ran); its report cannot be regenerated")
        text = (folder / st["study_file"]).read_text(encoding="utf-8")
        study = study_from_text(text, source=st["source"])
        records = []
        for rd in st["records"]:
            records.append(Record(planned=_planned(rd["planned"]), robot_name=rd["robot_name"],
                                  joints=tuple(rd["joints"]), status=rd["status"], message=rd["message"],
                                  metrics=rd["metrics"], certificate=rd["certificate"], design_text=rd["design_text"],
                                  run_folder=rd["run_folder"], wall_time_s=rd["wall_time_s"]))
        res = StudyResult(study=study, quick=st["quick"], records=records,
                          claims=decide_claims(study, records, st["quick"]), notes=list(st["notes"]),
                          wall_time_s=st["wall_time_s"])
        res.figures = [dict(fi, path=str(folder / "figures" / fi["file"])) for fi in st["figures"]]
        results.append(res)
    return results, doc["meta"]


def _attach_series(results: Sequence[Any], folder: Path) -> bool:
    """Give every simulation record a figure plots its stored time series and every record its desired motion;
    False (and nothing attached) when one of those run folders has no time series."""
    from manipctl.description import load_robot
    from manipctl.results.store import read_run
    from manipctl.studies.rules import select
    from manipctl.studies.runner import _trajectory

    needed = {id(r) for res in results for spec in res.study.figures if not (res.quick and not spec.quick)
              for r in select(res.records, spec.select) if r.kind == "simulation"}
    recs = [r for res in results for r in res.records]
    if any(id(r) in needed and not (r.run_folder and (folder / r.run_folder / "timeseries.nc").is_file())
           for r in recs):
        return False
    cache: dict[str, Any] = {}
    robots: dict[str, Any] = {}  # the default move depends on the arm's joint limits
    for r in recs:
        if id(r) in needed:
            if r.run_folder not in cache:
                cache[r.run_folder] = read_run(folder / r.run_folder)
            r.result = cache[r.run_folder]
        ref = r.planned.robot_ref
        if ref not in robots:
            robots[ref] = load_robot(ref)
        r.trajectory = _trajectory(r.planned.trajectory, robots[ref])
    return True


class RegenerateResult(dict):
    """What :func:`regenerate_report` wrote: ``report_html``, ``report_md``, ``tables``, ``figures_redrawn``."""


def regenerate_report(folder: str | os.PathLike, *, figures: bool = True) -> RegenerateResult:
    """Rewrite the tables, verdicts and reports of a finished study folder from its stored records (and, with
    every time series stored and ``figures``, its figures); returns what was written.

    Raises
    ------
    ConfigError
        If ``folder`` is not a complete study folder with stored records.
    """
    from manipctl.report.parameters import PARAMETERS_FILE
    from manipctl.report.study_report import write_all
    from manipctl.results.folders import finish_manifest, folder_kind, read_manifest, verify_files

    folder = Path(folder)
    if folder_kind(folder) != "study":
        raise ConfigError(f"{folder}: not a study folder (no manifest.json of kind 'study')")
    manifest = read_manifest(folder)
    checked = manifest
    if figures and isinstance(manifest.get("sha256"), dict):
        # deleted figures are allowed: they are drawn again (a missing one fails below if it cannot be)
        checked = dict(manifest, sha256={k: v for k, v in manifest["sha256"].items()
                                         if not (k.startswith("figures/") and not (folder / k).exists())})
    verify_files(folder, checked)
    results, meta = load_results(folder)
    pfile = folder / PARAMETERS_FILE
    parameters = None
    if pfile.is_file():
        parameters = json.loads(pfile.read_text(encoding="utf-8"))
        parameters.pop("reproducibility", None)
    redrawn = False
    if figures and _attach_series(results, folder):
        from manipctl.report.reproduce import _FigurePool
        from manipctl.report.study_report import figure_jobs

        with _FigurePool(min(2, os.cpu_count() or 1)) as pool:  # the reproduction's figure workers
            futures = [(res, pool.submit(job)) for res in results for job in figure_jobs(res, folder / "figures")]
            for res in results:
                res.figures = []
            for res, fut in futures:
                res.figures.append(dict(fut.result(), study=res.study.id))
        redrawn = True
    missing = [fi["file"] for res in results for fi in res.figures if not (folder / "figures" / fi["file"]).is_file()]
    if missing:
        raise ConfigError(f"{folder}: figures {', '.join(missing[:5])}{' ...' if len(missing) > 5 else ''} are "
                          "missing and cannot be drawn again (their runs' time series are not stored)")
    paths = write_all(results, folder, meta, parameters=parameters)
    m = {k: v for k, v in manifest.items() if k not in ("sha256", "kind")}
    finish_manifest(folder, "study", m)
    return RegenerateResult(paths, figures_redrawn=redrawn)
