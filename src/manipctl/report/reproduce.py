"""Run studies end to end and write their report: ``reproduce`` (the thesis's 17 case studies) and
``run_study_file`` (a user's study file).

Both write the output folder described in :mod:`manipctl.report.study_report` (figures, run folders,
metrics, tables, verdicts, report.md, report.html). Every study is planned and checked before the
first run (a bad study file fails fast with a :class:`~manipctl.errors.ConfigError`); designs and
runs shared between studies are computed once.

Quick mode (``quick=True``) runs fewer loads (each study's ``quick.loads``; where a case lists three
loads it keeps those the study's verdicts need) with the larger RK4 step ``quick.step``; its run folders
hold ``manifest.json``, ``metrics.json`` and the time series as zlib-compressed NetCDF (``timeseries.nc``,
so that ``manipctl report DIR`` draws the figures again from the data; ``store_timeseries=False`` leaves
it out).
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from manipctl.errors import ConfigError
from manipctl.studies.runner import (
    DEFAULT_SAMPLES,
    DEFAULT_SEED,
    ProgressEvent,
    Record,
    Runner,
    StudyResult,
)
from manipctl.studies.spec import Study, load_packaged_studies, load_study

__all__ = ["TITLE", "ReproduceResult", "parse_only", "reproduce", "run_studies", "run_study_file"]

TITLE = "manipctl: the case studies of Osman (1991), reproduced on a PUMA-560 arm model"
#: Studies 1..THESIS_STUDIES are the thesis's; later ids are beyond it (studies/beyond/).
THESIS_STUDIES = 17


@dataclass(frozen=True)
class ReproduceResult:
    """What a reproduce / study run produced: the study results and the written files."""

    results: tuple[StudyResult, ...]
    out_dir: str
    report_html: str
    report_md: str
    verdicts: dict
    wall_time_s: float
    timings: dict

    @property
    def claims(self) -> list:
        return [c for r in self.results for c in r.claims]

    @property
    def all_agree(self) -> bool:
        """True when no verdict contradicts its stated expectation (an outcome of 'no measurable difference'
        confirms none)."""
        from manipctl.report.accounting import agrees

        return all(agrees(c) is not False for c in self.claims)


def parse_only(text: str | None) -> tuple[int, ...] | None:
    """Parse ``--only 2,4,16`` (study ids); ConfigError naming the option on bad input."""
    if text is None:
        return None
    out = []
    for tok in str(text).split(","):
        tok = tok.strip()
        if not tok:
            continue
        try:
            out.append(int(tok))
        except ValueError:
            raise ConfigError(f"--only: expected comma-separated study numbers, e.g. 2,4,16 (got {text!r})") from None
    if not out:
        raise ConfigError(f"--only: expected comma-separated study numbers, e.g. 2,4,16 (got {text!r})")
    return tuple(out)


def _light_run_folder(record: Record, folder: Path, timeseries: bool = True) -> tuple:
    """What a quick-mode run folder holds, as the picklable arguments of :func:`_write_light_folder`: the
    folder, the plotted variables of the run's time series (or None), its metrics and its manifest fields."""
    from manipctl import __version__
    from manipctl.report.plots import VARIABLES

    res = record.result
    data = None
    if timeseries:
        ds = res.dataset
        data = ds[[v for v in ds.data_vars if v in VARIABLES]]  # the variables the figures plot
    fields = {
        "package": "manipctl", "version": __version__, "status": res.status, "message": res.message,
        "diverged_at": res.diverged_at, "cause_code": res.cause_code, "seed": res.seed, "robot": res.robot,
        "design": res.design, "scenario": res.scenario, "wall_time_s": res.wall_time_s,
        **({} if timeseries else {"timeseries": "not stored (the figures do not plot this run)"})}
    return (str(folder), data, record.metrics, fields)


def _write_light_folder(folder: str, data, metrics: dict, fields: dict) -> str:
    """Write a quick-mode run folder: ``metrics.json``, ``manifest.json`` (the keys of write_run's) and, when
    ``data`` is given, those time series as zlib-compressed NetCDF-4 (``timeseries.nc``, float64: what
    ``manipctl report DIR`` draws the figures again from). Runs in a figure worker."""
    from manipctl.results.folders import finish_manifest
    from manipctl.results.store import METRICS, TIMESERIES, atomic_write, atomic_write_json

    folder_p = Path(folder)
    folder_p.mkdir(parents=True, exist_ok=True)
    files = [METRICS]
    if data is not None:
        # one chunk per variable: without chunk sizes an in-memory NetCDF-4 is written uncompressed
        enc = {v: {"zlib": True, "complevel": QUICK_COMPLEVEL, "shuffle": True, "chunksizes": data[v].shape}
               for v in data.data_vars if data[v].dtype.kind in "fiu" and data[v].ndim > 0 and data[v].size > 1}
        blob = bytes(data.to_netcdf(engine="h5netcdf", encoding=enc))  # in memory: see results.store.netcdf_bytes

        def write_nc(tmp: Path) -> None:
            with open(tmp, "wb") as fh:
                fh.write(blob)

        atomic_write(folder_p / TIMESERIES, write_nc)
        files.insert(0, TIMESERIES)
    atomic_write_json(folder_p / METRICS, metrics)
    finish_manifest(folder_p, "run", {**fields, "files": files})
    return folder


#: zlib level of the quick mode's time series (level 1-2 gives most of the size at a fraction of the time).
QUICK_COMPLEVEL = 2


def plotted_runs(plans: Sequence[tuple[Study, Sequence[Any]]], quick: bool) -> set[str]:
    """The run keys the studies' figures (those drawn in this mode) select."""
    from manipctl.studies.rules import select
    from manipctl.studies.runner import _StubRecord

    out: set[str] = set()
    for study, planned in plans:
        recs = [_StubRecord(p) for p in planned]
        for f in study.figures:
            if quick and not f.quick:
                continue
            out.update(r.planned.run_key for r in select(recs, f.select) if r.planned.run_key is not None)
    return out


def physical_runs(results: Sequence[StudyResult], robot_of: Callable[[str], Any]) -> dict:
    """Per run (by run key): the peak |i_a| per joint and why the run is non-physical (None when it is within
    :data:`manipctl.report.numbers.NONPHYSICAL_FACTOR` of the robot file's drive ratings)."""
    import warnings

    import numpy as np

    from manipctl.report.numbers import physical_status

    out: dict[str, dict] = {}
    for res in results:
        for r in res.records:
            key = r.planned.run_key
            if r.kind != "simulation" or key is None or key in out:
                continue
            robot = robot_of(r.planned.robot_ref)
            imax = None
            try:
                ia = np.abs(np.asarray(r.result["i_a"], dtype=float))
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore", RuntimeWarning)  # an all-NaN column: no valid sample
                    m = np.nanmax(ia, axis=0) if ia.size else None
                imax = None if m is None else [float(x) if np.isfinite(x) else None for x in m]
            except (KeyError, TypeError, ValueError):
                pass
            why = physical_status(r.metrics.get("max_u"), imax, [j.motor.voltage_limit for j in robot.joints],
                                  [j.motor.resistance for j in robot.joints], list(r.joints))
            out[key] = {"max_abs_current": imax, "nonphysical": why}
    return out


def _worker_start(parent_pid: int) -> None:
    """First thing in a figure worker: end with the parent (a ``kill -9`` of reproduce leaves no worker)."""
    from manipctl.children import die_with_parent

    die_with_parent(parent_pid)


def _warm_up() -> None:
    """Import the plotting stack in a figure worker."""
    import manipctl.report.plots

    manipctl.report.plots._plt()


class _Inline:
    """A finished 'future' (figures drawn in this process)."""

    def __init__(self, value):
        self.value = value

    def done(self) -> bool:
        return True

    def result(self):
        return self.value


class _FigurePool:
    """Draws figures in ``n`` spawned worker processes (or inline for n = 0), results in submission order."""

    def __init__(self, n: int):
        self.n = n
        self.ex = None

    def __enter__(self):
        if self.n > 0:
            import multiprocessing
            from concurrent.futures import ProcessPoolExecutor

            # fork where available (no re-import of the caller's __main__, which spawn needs guarded), and
            # fork early: the workers start before this process runs any numba or BLAS threads
            methods = multiprocessing.get_all_start_methods()
            ctx = multiprocessing.get_context("fork" if "fork" in methods else "spawn")
            self.ex = ProcessPoolExecutor(max_workers=self.n, mp_context=ctx, initializer=_worker_start,
                                          initargs=(os.getpid(),))
            for f in [self.ex.submit(_warm_up) for _ in range(self.n)]:
                f.result()
        return self

    def submit(self, job, fn=None):
        """Draw ``fn(*job)`` (default :func:`manipctl.report.plots.render_figure`) in a worker."""
        if fn is None:
            from manipctl.report.plots import render_figure as fn
        if self.ex is None:
            return _Inline(fn(*job))
        return self.ex.submit(fn, *job)

    def __exit__(self, *exc):
        if self.ex is not None:
            self.ex.shutdown(wait=True, cancel_futures=exc[0] is not None)
        return False


def run_studies(studies: Sequence[Study], out_dir: str | os.PathLike, *, quick: bool = False,
                store_timeseries: bool | None = None, progress: Callable[[ProgressEvent], None] | None = None,
                workers: int = 1, figure_workers: int | None = None, samples: int = DEFAULT_SAMPLES,
                seed: int = DEFAULT_SEED, title: str = TITLE, command: str = "",
                overwrite: bool = True) -> ReproduceResult:
    """Run ``studies`` and write their report into ``out_dir``.

    Parameters
    ----------
    studies : sequence of Study
    out_dir : path
        The study folder, written as one unit (:func:`manipctl.results.folders.write_folder`: built in a
        temporary sibling, swapped into place when complete; ``manifest.json`` has ``kind: study`` and the
        SHA-256 of every file). A new path, an empty folder or (with ``overwrite``) a study folder,
        whose old content is removed entirely (no old run folder stays beside the new report).
    quick : bool
        Fewer loads and the larger step of each study's ``quick`` settings.
    store_timeseries : bool, optional
        Keep ``timeseries.nc`` in the run folders. Default: every run's in full mode; in quick mode those of
        the runs the figures plot (zlib-compressed, the plotted variables); True: every run's in both modes;
        False: none.
    progress : callable, optional
        ``progress(ProgressEvent)`` for every design, run, figure and report step.
    workers : int
        Worker processes for the simulations (results do not depend on it).
    figure_workers : int, optional
        Processes that draw the figures while the next studies run (default: min(2, CPUs); 0: draw
        them in this process). The PNGs do not depend on it.
    samples, seed : int
        Region samples and seed of every decomposition.

    Returns
    -------
    ReproduceResult

    Raises
    ------
    ConfigError
        If a study cannot be planned (bad case, a claim or figure that selects nothing).
    """
    from manipctl.report.study_report import figure_jobs, write_all
    from manipctl.results.folders import finish_manifest, write_folder
    from manipctl.results.store import write_run_files

    if not studies:
        raise ConfigError("no studies to run")
    if figure_workers is None:
        figure_workers = min(2, os.cpu_count() or 1)
    if not isinstance(figure_workers, int) or figure_workers < 0:
        raise ConfigError(f"figure_workers: must be an integer >= 0 (got {figure_workers!r})")
    t0 = time.perf_counter()
    out = Path(out_dir)
    keep_ts = True if store_timeseries is None else bool(store_timeseries)
    runner = Runner(samples=samples, seed=seed, workers=workers, progress=progress)
    runner._emit("plan", f"planning {len(studies)} studies")
    plans = [(s, runner.plan(s, quick)) for s in studies]
    keys = {p.run_key for _, planned in plans for p in planned if p.run_key is not None}
    plotted = plotted_runs(plans, quick)
    from manipctl.report.summary import SUMMARY_FILES

    n_figs = sum(1 for s in studies for f in s.figures if not quick or f.quick) + len(SUMMARY_FILES)
    runner.total = len(keys) + n_figs + 1
    done: dict[str, Any] = {}
    from manipctl.report.provenance import config_data

    config = config_data(plans, quick=quick, samples=samples, seed=seed,
                         robot_hash=lambda ref: runner.robots.robot(ref).content_hash())
    cmd_text = command or (f"python: manipctl.report.reproduce.run_studies(studies={[s.id for s in studies]}, "
                           f"quick={quick})")

    def build(tmp: Path) -> dict:
        """Everything is written into the temporary folder ``tmp``, swapped into place when complete."""
        fig_dir, run_dir = tmp / "figures", tmp / "runs"
        used: dict[str, str] = {}

        def on_run(record: Record) -> None:
            name = record.planned.folder_name
            if used.get(name, record.planned.run_key) != record.planned.run_key:  # two runs with one readable name
                name = f"{name}-{record.planned.run_key[:8]}"
            used[name] = record.planned.run_key
            folder = run_dir / name
            if keep_ts and not quick:
                finish_manifest(folder, "run", write_run_files(record.result, folder))
            else:  # quick mode: the time series of the runs the figures plot, compressed, written by a worker
                job = _light_run_folder(record, folder, timeseries=keep_ts and (
                    store_timeseries is True or record.planned.run_key in plotted))
                writes.append(pool_ref[0].submit(job, _write_light_folder))
            record.run_folder = os.path.relpath(folder, tmp)

        results = []
        pending: list[tuple[StudyResult, Any]] = []
        writes: list[Any] = []
        pool_ref: list[Any] = []
        t_fig = 0.0
        with _FigurePool(figure_workers) as pool:
            pool_ref.append(pool)
            def collect(block: bool) -> None:
                while pending and (block or pending[0][1].done()):
                    res, fut = pending.pop(0)
                    info = fut.result()
                    info["study"] = res.study.id
                    res.figures.append(info)
                    runner._emit("figure", info["file"], res.study.id, advance=1)

            for s, planned in plans:
                res = runner.run(s, quick, planned, on_run=on_run)
                tf = time.perf_counter()
                res.figures = []
                for job in figure_jobs(res, fig_dir):
                    pending.append((res, pool.submit(job)))
                collect(block=False)
                t_fig += time.perf_counter() - tf
                results.append(res)
            tf = time.perf_counter()
            from manipctl.report.summary import SUMMARY_FILES, render_summary_figure, summary_data

            sdata = summary_data(results)  # the summary figures, drawn from the records of every study
            summary_futs = [pool.submit((name, sdata, str(fig_dir / name)), render_summary_figure)
                            for name in SUMMARY_FILES]
            collect(block=True)
            summary = [info for info in (f.result() for f in summary_futs) if info is not None]
            for w in writes:  # every run folder is complete before the report is written
                w.result()
            for info in summary:
                runner._emit("figure", info["file"], None, advance=1)
            t_fig += time.perf_counter() - tf
        runner._emit("report", "writing the report")
        from manipctl import __version__
        from manipctl.report.parameters import collect_parameters
        from manipctl.report.provenance import reproducibility_block

        repro = reproducibility_block(results, command=cmd_text, quick=quick, config=config, samples=samples,
                                      seed=seed)
        params = collect_parameters(results, runner.robots.robot, runner._designs.__getitem__)
        params["physical"] = physical_runs(results, runner.robots.robot)
        wall = time.perf_counter() - t0
        meta = {"title": title, "version": __version__, "mode": "quick" if quick else "full", "n_runs": len(keys),
                "studies": [s.id for s in studies], "wall_time_s": wall, "command": cmd_text,
                "timeseries_stored": keep_ts, "reproducibility": repro,
                "summary_figures": [{k: v for k, v in fi.items() if k != "path"} for fi in summary]}
        paths = write_all(results, tmp, meta, parameters=params, summary=summary)
        from manipctl.report.regenerate import write_records

        write_records(results, tmp, meta)  # what `manipctl report DIR` regenerates the report from
        # figure paths as they will be once the folder is in place
        for info in [fi for res in results for fi in res.figures] + summary:
            for k in ("file", "path"):
                if isinstance(info.get(k), str) and info[k].startswith(str(tmp)):
                    info[k] = str(out) + info[k][len(str(tmp)):]
        done.update(results=results, paths=paths, t_fig=t_fig)
        return {"package": "manipctl", "version": __version__, "title": title, "command": cmd_text,
                "mode": meta["mode"], "studies": meta["studies"], "n_runs": len(keys), "reproducibility": repro}

    write_folder(out, "study", build, overwrite=overwrite)
    runner._emit("report", "report written", advance=1)
    results, paths = done["results"], done["paths"]
    timings = dict(runner.timings, figures_wait=done["t_fig"], total=time.perf_counter() - t0)
    return ReproduceResult(results=tuple(results), out_dir=str(out),
                           report_html=str(out / Path(paths["report_html"]).name),
                           report_md=str(out / Path(paths["report_md"]).name), verdicts=paths["verdicts"],
                           wall_time_s=time.perf_counter() - t0, timings=timings)


def reproduce(out_dir: str | os.PathLike, *, quick: bool = False, only: Sequence[int] | None = None,
              store_timeseries: bool | None = None, progress: Callable[[ProgressEvent], None] | None = None,
              workers: int = 1, figure_workers: int | None = None, command: str = "",
              overwrite: bool = True) -> ReproduceResult:
    """Run the thesis's case studies (all 17, or the ids in ``only``) and write the report.

    Raises
    ------
    ConfigError
        If ``only`` names a study that does not exist.
    """
    studies = load_packaged_studies()
    if only is None and quick:
        # the studies beyond the thesis (certificates: SDPs over enclosures) run in the full reproduction,
        # or in quick mode when named with --only
        studies = [s for s in studies if s.id <= THESIS_STUDIES]
    if only is not None:
        ids = {s.id for s in studies}
        bad = [i for i in only if i not in ids]
        if bad:
            raise ConfigError(f"--only: no case study {', '.join(map(str, bad))} (the studies are "
                              f"{min(ids)}..{max(ids)})")
        studies = [s for s in studies if s.id in set(only)]
    return run_studies(studies, out_dir, quick=quick, store_timeseries=store_timeseries, progress=progress,
                       workers=workers, figure_workers=figure_workers, command=command, overwrite=overwrite)


def run_study_file(path: str | os.PathLike, out_dir: str | os.PathLike, *, quick: bool = False,
                   store_timeseries: bool | None = None, progress: Callable[[ProgressEvent], None] | None = None,
                   workers: int = 1, figure_workers: int | None = None, command: str = "",
                   overwrite: bool = True) -> ReproduceResult:
    """Run one study file (the same runner and report as :func:`reproduce`)."""
    study = load_study(path)
    return run_studies([study], out_dir, quick=quick, store_timeseries=store_timeseries, progress=progress,
                       workers=workers, figure_workers=figure_workers,
                       title=f"manipctl study {study.id}: {study.title}", command=command, overwrite=overwrite)
