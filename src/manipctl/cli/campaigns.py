"""The campaigns' commands: ``manipctl campaign`` and ``manipctl campaign-report``.

Exit codes (with the mapping of :func:`manipctl.cli.main.run`): 0 success; 1 a scenario diverged
(results still written); 2 bad input (campaign file, option, design that cannot be built); 3 internal
error or chunks that failed for good (rerun to retry them); 130 interrupted (rerun the same command to
resume). One line per problem on stderr, no traceback unless ``--debug``.

The progress bar (rich, on stderr) shows done, diverged, failed and remaining scenario runs and the rate.
Everything numeric is done by :mod:`manipctl.campaigns.engine` and :mod:`manipctl.campaigns.report`.
"""

from __future__ import annotations

import argparse
import json
import sys

from manipctl.cli.common import EXIT_ANSWER_NO, EXIT_INTERNAL, EXIT_INTERRUPTED, EXIT_OK, console
from manipctl.errors import ConfigError

__all__ = ["add_campaign_parsers", "cmd_campaign", "cmd_campaign_report"]


def _positive_int(text: str) -> int:
    try:
        v = int(text)
    except ValueError:
        v = 0
    if v < 1:
        raise argparse.ArgumentTypeError(f"expected an integer >= 1 (got {text!r})")
    return v


def _positive(what: str):
    """An argparse type: a positive, finite float; ``what`` names it in the message."""
    def parse(text: str) -> float:
        try:
            v = float(text)
        except ValueError:
            v = -1.0
        if not 0 < v < float("inf"):
            raise argparse.ArgumentTypeError(f"expected {what} (got {text!r})")
        return v
    return parse


_positive_float = _positive("a positive number")
_tolerance = _positive("a positive, finite number of rad")


def add_campaign_parsers(subparsers) -> None:
    """Register the ``campaign`` and ``campaign-report`` subcommands on an argparse subparsers object.

    Each sets ``func`` to a function of the parsed arguments returning the exit code (bad input raises
    :class:`~manipctl.errors.ConfigError`, which the caller maps to exit 2).
    """
    s = subparsers.add_parser("campaign", help="run (or resume) a robustness campaign on Dask",
                              description="Run a campaign file: designs once, scenarios in chunks on a Dask "
                                          "cluster, results as Parquet in --out. Rerun the same command to "
                                          "resume after an interruption.")
    s.add_argument("campaign_file", metavar="FILE.yaml", help="the campaign file (docs/campaigns.md)")
    s.add_argument("--out", required=True, metavar="DIR", help="campaign folder (manifest.json, chunks/*.parquet)")
    s.add_argument("--scheduler", metavar="ADDRESS", help="address of a running `dask scheduler` "
                                                          "(default: start a local cluster)")
    s.add_argument("--workers", type=_positive_int, metavar="N",
                   help="local cluster size: N processes x 1 thread (default 2)")
    s.add_argument("--connect-timeout", type=_positive_float, default=30.0, metavar="S",
                   help="seconds to wait for the scheduler at --scheduler (default 30)")
    s.add_argument("--restart", action="store_true", help="discard the results already in DIR")
    s.add_argument("--overwrite", action="store_true",
                   help="replace the campaign folder DIR (as --restart; never a folder of another kind)")
    s.add_argument("--no-progress", action="store_true", help="no progress bar")
    s.add_argument("--json", action="store_true", help="print the outcome as JSON")
    s.set_defaults(func=cmd_campaign)

    s = subparsers.add_parser("campaign-report", help="statistics, plots and the worst cases of a campaign",
                              description="Write DIR/report/: report.html (self-contained), summary.json, "
                                          "figures/*.png and the worst-case scenario of each design replayed as "
                                          "a full run folder.")
    s.add_argument("folder", metavar="DIR", help="a campaign folder written by `manipctl campaign`")
    s.add_argument("--tolerance", type=_tolerance, default=None, metavar="RAD",
                   help="error tolerance of the 'fraction within tolerance' statistic, rad (default 0.01)")
    s.add_argument("--no-replay", action="store_true", help="do not replay the worst-case scenarios")
    s.add_argument("--partial", action="store_true", help="report on an unfinished campaign")
    s.add_argument("--json", action="store_true", help="print the summary as JSON")
    s.set_defaults(func=cmd_campaign_report)


# ------------------------------------------------------------------------------------------------
class _Bar:
    """A rich progress bar fed by :class:`~manipctl.campaigns.engine.CampaignProgress` reports."""

    def __init__(self, title: str):
        from rich.console import Console
        from rich.progress import (
            BarColumn,
            MofNCompleteColumn,
            Progress,
            TextColumn,
            TimeElapsedColumn,
            TimeRemainingColumn,
        )

        self.console = Console(stderr=True, highlight=False)
        self.progress = Progress(
            TextColumn("[bold]{task.description}"), BarColumn(), MofNCompleteColumn(),
            TextColumn("diverged [yellow]{task.fields[diverged]}[/]  failed [red]{task.fields[failed]}[/]  "
                       "remaining {task.fields[remaining]}  {task.fields[rate]}"),
            TimeElapsedColumn(), TimeRemainingColumn(), console=self.console, transient=False)
        self.title = title
        self.task = None

    def __enter__(self):
        self.progress.__enter__()
        return self

    def __exit__(self, *exc):
        return self.progress.__exit__(*exc)

    def __call__(self, p) -> None:
        fields = {"diverged": p.diverged, "failed": p.failed, "remaining": p.remaining,
                  "rate": f"{p.rate:.1f} runs/s" if p.rate > 0 else ""}
        if self.task is None:
            self.task = self.progress.add_task(self.title, total=p.total, completed=p.done, **fields)
        else:
            self.progress.update(self.task, completed=p.done, **fields)
        if p.phase == "retry" and p.message:
            self.console.print(f"[yellow]warning:[/] {p.message}")


def cmd_campaign(args) -> int:
    """``manipctl campaign FILE --out DIR [--scheduler ADDRESS] [--workers N]``."""
    from manipctl.results.folders import check_out, hold
    from manipctl.campaigns.engine import check_scheduler_address, load_campaign

    if args.scheduler is not None:
        check_scheduler_address(args.scheduler)
    if args.scheduler is not None and args.workers is not None:
        raise ConfigError("--workers: applies to the local cluster only (the scheduler at --scheduler has its "
                          "own workers)")
    args.restart = args.restart or args.overwrite
    # the folder first (before the campaign file is even designed): a new, empty or campaign folder
    # (resumed in place); its writer's lock is held for the whole run
    out = check_out(args.out, "campaign", overwrite=args.restart, resume=True)
    with hold(out):
        campaign = load_campaign(args.campaign_file)
        return _cmd_campaign(args, campaign)


def _cmd_campaign(args, campaign) -> int:
    from manipctl.campaigns.engine import run_campaign

    show = not args.no_progress and not args.json
    try:
        if show:
            with _Bar(f"{campaign.name}") as bar:
                outcome = run_campaign(campaign, args.out, scheduler=args.scheduler, workers=args.workers,
                                       progress=bar, restart=args.restart, connect_timeout_s=args.connect_timeout)
        else:
            outcome = run_campaign(campaign, args.out, scheduler=args.scheduler, workers=args.workers,
                                   restart=args.restart, connect_timeout_s=args.connect_timeout)
    except KeyboardInterrupt:
        sys.stderr.write(f"interrupted: finished chunks are kept in {args.out}; rerun the same command to resume\n")
        return EXIT_INTERRUPTED
    summary = {"folder": str(outcome.folder), "complete": outcome.complete, "rows": outcome.total,
               "done": outcome.done, "diverged": outcome.diverged, "rejected": outcome.rejected,
               "resampled": outcome.resampled, "reused_chunks": outcome.reused_chunks,
               "computed_chunks": outcome.computed_chunks, "recomputed_chunks": list(outcome.recomputed),
               "failed_chunks": list(outcome.failed_chunks), "wall_s": round(outcome.wall_s, 3)}
    if args.json:
        sys.stdout.write(json.dumps(summary, indent=2) + "\n")
    else:
        sys.stdout.write(f"{campaign.name}: {outcome.done} of {outcome.total} runs done "
                         f"({outcome.diverged} diverged, {outcome.rejected} rejected draws, {outcome.resampled} "
                         f"redraws); {outcome.computed_chunks} chunks computed, {outcome.reused_chunks} reused"
                         + (f", {len(outcome.recomputed)} recomputed (missing or corrupt)" if outcome.recomputed
                            else "") + f" in {outcome.wall_s:.1f} s\n")
        sys.stdout.write(f"results: {outcome.folder}/chunks/*.parquet, manifest {outcome.folder}/manifest.json\n")
    if outcome.failed_chunks:
        sys.stderr.write(f"error: {len(outcome.failed_chunks)} chunks failed (ids {list(outcome.failed_chunks)}); "
                         "rerun the same command to retry them\n")
        return EXIT_INTERNAL
    return EXIT_ANSWER_NO if outcome.diverged else EXIT_OK


def cmd_campaign_report(args) -> int:
    """``manipctl campaign-report DIR``."""
    from manipctl.campaigns.report import DEFAULT_TOLERANCE, write_campaign_report

    tol = DEFAULT_TOLERANCE if args.tolerance is None else args.tolerance
    rep = write_campaign_report(args.folder, tolerance=tol, replay=not args.no_replay, allow_partial=args.partial)
    if args.json:
        sys.stdout.write(rep.summary_json.read_text(encoding="utf-8"))
    else:
        from rich.table import Table

        con = console()
        t = Table(title=f"campaign {rep.summary['campaign']} ({rep.summary['n_scenarios']} scenarios)")
        for col in ("design", "controller", "runs", "diverged", "rejected", "worst max |e_q| [mrad]",
                    "q50", "q95", "q99", f"within {tol:g} rad"):
            t.add_column(col)
        for name, d in rep.summary["designs"].items():
            q = d.get("max_error_quantiles") or {}

            def mr(v):
                return "-" if v is None else f"{1e3 * v:.4g}"
            t.add_row(name, d["controller"], str(d["runs"]), f"{d['fraction_diverged']:.2%}", str(d["rejected"]),
                      mr(d.get("worst", {}).get("max_error")), mr(q.get("0.5")), mr(q.get("0.95")), mr(q.get("0.99")),
                      "-" if d.get("fraction_within_tolerance") is None else f"{d['fraction_within_tolerance']:.2%}")
        con.print(t)
        con.print(f"report: {rep.html}")
    return EXIT_OK
