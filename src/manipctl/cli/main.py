"""The ``manipctl`` command line: a thin layer that parses, calls the library, prints, maps errors.

This module assembles the parser from the command modules (:mod:`manipctl.cli.model`,
:mod:`~manipctl.cli.design`, :mod:`~manipctl.cli.simulate`, :mod:`~manipctl.cli.studies`,
:mod:`~manipctl.cli.campaigns`, :mod:`~manipctl.cli.export`) and holds the ONE mapping of errors to exit codes (:func:`run`).

Exit codes (docs/cli.md): 0 success; 1 a certificate does not hold or a run diverged (results still
written); 2 bad input (robot file, option); 3 internal error. One line per problem on stderr, no
traceback unless ``--debug``.
"""

from __future__ import annotations

import argparse
import errno
import sys
import traceback
from typing import Callable, Sequence

from manipctl.cli import campaigns, design, export, model, simulate, studies
from manipctl.cli.common import EXIT_BAD_INPUT, EXIT_INTERNAL, EXIT_INTERRUPTED, CLIParser
from manipctl.errors import ConfigError, DesignError, ManipctlError, RobotFileError


def build_parser() -> argparse.ArgumentParser:
    """The ``manipctl`` parser with every sub-command (in the order of ``manipctl --help``)."""
    p = CLIParser(prog="manipctl", description="Decentralized and hierarchical robust control of robot manipulators.")
    p.add_argument("--debug", action="store_true", help="show tracebacks on errors (accepted anywhere)")
    sub = p.add_subparsers(dest="command", required=True, parser_class=CLIParser)
    model.add_model_parsers(sub)
    design.add_design_parser(sub)
    simulate.add_simulate_parser(sub)
    design.add_eta_table_parser(sub)
    studies.add_study_parsers(sub)
    campaigns.add_campaign_parsers(sub)
    design.add_certify_parsers(sub)
    export.add_export_parser(sub)
    return p


def run(parser: argparse.ArgumentParser, argv: Sequence[str] | None = None) -> int:
    """Parse ``argv`` with ``parser`` and run the chosen command's ``func``; returns the exit code.

    The one error mapping of the manipctl command line: bad input (robot file, option, design that cannot be
    built) -> one ``error:`` line per problem and exit 2; other manipctl errors and anything unexpected
    -> exit 3; Ctrl-C -> 130; warnings printed once each as ``warning:`` lines. ``--debug`` anywhere
    in ``argv`` adds the traceback. Never raises.

    Start-up, before anything compiles: :func:`manipctl.configure_simd` (512-bit vectors on AVX-512
    CPUs; also written to ``os.environ``, so the Dask workers of a local campaign cluster inherit it).
    """
    from manipctl._jit.simd import configure_simd

    configure_simd()
    argv = list(sys.argv[1:] if argv is None else argv)
    debug = "--debug" in argv
    argv = [a for a in argv if a != "--debug"]
    tb = None
    try:
        args = parser.parse_args(argv)
        func: Callable = args.func
        import warnings

        from manipctl.cli.notices import compile_notice

        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            try:
                with compile_notice():
                    code = int(func(args))
            finally:
                _print_warnings(caught)
        return code
    except RobotFileError as exc:
        tb = traceback.format_exc()
        for prob in exc.problems:
            sys.stderr.write(f"error: {_one_line(f'{exc.source}: {prob}')}\n")
        code = EXIT_BAD_INPUT
    except (ConfigError, DesignError) as exc:
        tb = traceback.format_exc()
        for line in str(exc).splitlines() or [type(exc).__name__]:
            sys.stderr.write(f"error: {line}\n")
        code = EXIT_BAD_INPUT
    except ManipctlError as exc:
        tb = traceback.format_exc()
        sys.stderr.write(f"error: {_one_line(str(exc))}\n")
        code = EXIT_INTERNAL
    except KeyboardInterrupt:
        tb = traceback.format_exc()
        sys.stderr.write("interrupted\n")
        code = EXIT_INTERRUPTED
    except OSError as exc:
        # the machine, not the program: a full disk, a read-only or missing folder, an unreadable file
        tb = traceback.format_exc()
        code = EXIT_BAD_INPUT if exc.errno in _ENVIRONMENT_ERRNOS else EXIT_INTERNAL
        where = f"{exc.filename}: " if exc.filename else ""
        label = "error" if code == EXIT_BAD_INPUT else "internal error"
        sys.stderr.write(f"{label}: {_one_line(where + (exc.strerror or str(exc)))}"
                         f"{'' if exc.errno is None else f' [errno {exc.errno}]'}; nothing was left half-written"
                         + ("" if code == EXIT_BAD_INPUT or debug else " (run with --debug for the traceback)")
                         + "\n")
    except MemoryError:
        tb = traceback.format_exc()
        sys.stderr.write("internal error: out of memory (reduce sample counts, durations or sizes)\n")
        code = EXIT_INTERNAL
    except RecursionError:
        tb = traceback.format_exc()
        sys.stderr.write("internal error: RecursionError: maximum recursion depth exceeded (run with --debug for "
                         "the traceback)\n")
        code = EXIT_INTERNAL
    except Exception as exc:  # noqa: BLE001 - the CLI's last line of defence
        tb = traceback.format_exc()
        sys.stderr.write(f"internal error: {type(exc).__name__}: {_one_line(str(exc))}"
                         + ("" if debug else " (run with --debug for the traceback)") + "\n")
        code = EXIT_INTERNAL
    if debug and tb:
        sys.stderr.write(tb)
    return code


#: errno values of an OSError that say the environment is at fault (exit 2), not manipctl (exit 3).
_ENVIRONMENT_ERRNOS = frozenset(getattr(errno, n) for n in (
    "ENOSPC", "EDQUOT", "EROFS", "EACCES", "EPERM", "ENOENT", "ENOTDIR", "EISDIR", "EEXIST", "ENOTEMPTY",
    "EFBIG", "ENAMETOOLONG", "ELOOP", "EMFILE", "ENFILE", "EXDEV", "EIO", "ETXTBSY", "EBUSY") if hasattr(errno, n))


def _one_line(text: str) -> str:
    return " ".join(str(text).split())


def _print_warnings(caught) -> None:
    seen = set()
    for w in caught:
        lines = str(w.message).splitlines()
        text = lines[0] if lines else type(w.message).__name__
        if text not in seen:
            seen.add(text)
            sys.stderr.write(f"warning: {text}\n")


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``manipctl`` command; returns the exit code."""
    return run(build_parser(), argv)

