"""The case studies' commands: ``manipctl study FILE.yaml --out DIR``,
``manipctl reproduce [--quick] [--only N,..] --out DIR`` and ``manipctl report DIR`` (the tables and the
report of a finished folder written again from its stored records, without simulating).

Thin: parse, call :func:`manipctl.report.reproduce.run_study_file` / :func:`~manipctl.report.reproduce.reproduce`,
draw a rich progress bar from the library's progress callback, print the verdict table and the report's
path. Bad input raises :class:`~manipctl.errors.ConfigError` (the CLI maps it to exit code 2).

Exit codes: 0 when every verdict agrees with its stated expectation (a claim the thesis makes that the
behaviour targets or the prototype values of docs/methods.md §13 expect to fail, and that fails, agrees); 1 when some verdict contradicts its
expectation (the report is written all the same).
"""

from __future__ import annotations

import argparse
from typing import Any

from manipctl.cli.common import EXIT_ANSWER_NO, EXIT_OK, console, owns_out

__all__ = ["add_study_parsers", "cmd_report", "cmd_reproduce", "cmd_study", "print_summary"]


def add_study_parsers(subparsers: Any) -> None:
    """Register the ``study`` and ``reproduce`` sub-commands on an argparse ``subparsers`` object."""
    s = subparsers.add_parser("study", help="run a case-study YAML file and write its report")
    s.add_argument("file", help="study YAML file (format: docs/reproduce.md)")
    s.add_argument("--out", required=True, help="output folder (figures/, runs/, metrics, report.html, ...)")
    s.add_argument("--quick", action="store_true", help="the study's quick settings (fewer loads, larger step)")
    s.add_argument("--timeseries", action="store_true",
                   help="keep every run's timeseries.nc (quick mode keeps only the runs its figures plot)")
    s.add_argument("--no-progress", action="store_true", help="no progress bar")
    s.add_argument("--overwrite", action="store_true", help="replace an existing study folder at --out")
    s.set_defaults(func=_owned(cmd_study))

    s = subparsers.add_parser("reproduce", help="reproduce the thesis's 17 case studies: figures, tables, verdicts")
    s.add_argument("--out", required=True, help="output folder")
    s.add_argument("--quick", action="store_true",
                   help="fewer loads and the larger RK4 step (under 3 minutes on 2 cores)")
    s.add_argument("--only", help="comma-separated study numbers, e.g. 2,4,16 (default: all 17)")
    s.add_argument("--timeseries", action="store_true",
                   help="keep every run's timeseries.nc (quick mode keeps only the runs its figures plot)")
    s.add_argument("--no-progress", action="store_true", help="no progress bar")
    s.add_argument("--overwrite", action="store_true", help="replace an existing study folder at --out")
    s.set_defaults(func=_owned(cmd_reproduce))

    s = subparsers.add_parser("report", help="regenerate a finished study folder's tables and report (no simulation)")
    s.add_argument("dir", help="a folder written by 'manipctl study' or 'manipctl reproduce'")
    s.add_argument("--no-figures", action="store_true",
                   help="keep the stored figures even when the run folders hold their time series")
    s.set_defaults(func=cmd_report)


def _owned(func):
    """The command behind the output-folder check and lock (before any computation: see
    :func:`manipctl.cli.common.owns_out`)."""
    return owns_out("study", func)


def _console():
    """The console of the progress bar and the verdict table (no soft wrapping: the table folds)."""
    return console(soft_wrap=False)


class _Bar:
    """A rich progress bar fed by the library's ProgressEvent callback."""

    def __init__(self, enabled: bool):
        self.enabled = enabled
        self.progress = None
        self.task = None

    def __enter__(self):
        if self.enabled:
            from rich.progress import (
                BarColumn,
                MofNCompleteColumn,
                Progress,
                TextColumn,
                TimeElapsedColumn,
            )

            self.progress = Progress(TextColumn("[bold]{task.fields[phase]:>7}"), BarColumn(), MofNCompleteColumn(),
                                     TimeElapsedColumn(), TextColumn("{task.description}"),
                                     console=_console(), transient=False)
            self.progress.__enter__()
            self.task = self.progress.add_task("planning", total=None, phase="plan")
        return self

    def __call__(self, event) -> None:
        if self.progress is None:
            return
        text = event.text if len(event.text) <= 70 else event.text[:69] + "…"
        self.progress.update(self.task, completed=event.done, total=event.total or None, description=text,
                             phase=event.phase)

    def __exit__(self, *exc):
        if self.progress is not None:
            self.progress.__exit__(*exc)
        return False


def print_summary(result) -> None:
    """Print the verdict table, the counts and the report's path."""
    from rich.table import Table

    from manipctl.report.study_report import verdict_table_text

    con = _console()
    t = Table(title="verdicts (the number that decides each claim; expected = behaviour target / prototype, docs/methods.md §13)",
              show_lines=False)
    for col in ("study", "claim", "verdict", "deciding number", "expected", "agrees"):
        t.add_column(col, overflow="fold")
    for row in verdict_table_text(result.results, width=70):
        style = "green" if row[2] == "HOLDS" else "red"
        agree = row[5]
        t.add_row(row[0], row[1], f"[{style}]{row[2]}[/{style}]", row[3], row[4],
                  f"[red]{agree}[/red]" if agree == "NO" else agree)
    con.print(t)
    from manipctl.report.accounting import summary_line

    claims = result.claims
    with_exp = [c for c in claims if c.agrees is not None]
    disagree = [c for c in with_exp if not c.agrees]
    con.print(summary_line(result.results))  # findings, sub-items, checks and expectations counted apart
    for c in disagree:
        con.print(f"[red]unexpected[/red]: study {c.study_id} claim {c.claim.id}: {c.verdict.summary}")
    con.print(f"wall time {result.wall_time_s:.0f} s")
    con.print(f"report: {result.report_html}")


def _command(args, name: str) -> str:
    """The command line as given (every option that changes what is written), shell-quoted."""
    import shlex

    parts = ["manipctl", name]
    if getattr(args, "file", None):
        parts.append(str(args.file))
    if args.quick:
        parts.append("--quick")
    if getattr(args, "only", None):
        parts += ["--only", args.only]
    if getattr(args, "timeseries", False):
        parts.append("--timeseries")
    parts += ["--out", str(args.out)]
    if getattr(args, "overwrite", False):
        parts.append("--overwrite")
    if getattr(args, "no_progress", False):
        parts.append("--no-progress")
    return " ".join(shlex.quote(p) for p in parts)


def cmd_study(args: argparse.Namespace) -> int:
    """``manipctl study FILE.yaml --out DIR``: returns the exit code."""
    from manipctl.report.reproduce import run_study_file

    with _Bar(not args.no_progress) as bar:
        result = run_study_file(args.file, args.out, quick=args.quick,
                                store_timeseries=True if args.timeseries else None, progress=bar,
                                command=_command(args, "study"), overwrite=args.overwrite)
    print_summary(result)
    return EXIT_OK if result.all_agree else EXIT_ANSWER_NO


def cmd_report(args: argparse.Namespace) -> int:
    """``manipctl report DIR``: rewrite the tables, verdicts and reports of a study folder from its stored
    records (figures from the stored time series when every run has them); returns the exit code."""
    from manipctl.report.regenerate import regenerate_report
    from manipctl.results.folders import hold

    with hold(args.dir, option="DIR"):
        out = regenerate_report(args.dir, figures=not args.no_figures)
    con = _console()
    con.print(f"tables: {', '.join(out['tables']) or 'none'}; figures "
              f"{'drawn again from the stored time series' if out['figures_redrawn'] else 'kept as stored'}")
    con.print(f"report: {out['report_html']}")
    return EXIT_OK


def cmd_reproduce(args: argparse.Namespace) -> int:
    """``manipctl reproduce [--quick] [--only N,..] --out DIR``: returns the exit code."""
    from manipctl.report.reproduce import parse_only, reproduce

    only = parse_only(args.only)
    with _Bar(not args.no_progress) as bar:
        result = reproduce(args.out, quick=args.quick, only=only, store_timeseries=True if args.timeseries else None,
                           progress=bar, command=_command(args, "reproduce"), overwrite=args.overwrite)
    print_summary(result)
    return EXIT_OK if result.all_agree else EXIT_ANSWER_NO
