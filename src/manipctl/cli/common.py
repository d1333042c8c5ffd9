"""What every ``manipctl`` command shares: exit codes, the parser class, option values (vectors, ranges,
the design options), strict JSON and the console. Parsing and checking only: no numerics here.
"""

from __future__ import annotations

import argparse
import functools
import json
import math
import re
import sys
from typing import Callable, Sequence

import numpy as np

from manipctl.errors import ConfigError
from manipctl.limits import MAX_PAYLOAD_KG

EXIT_OK, EXIT_ANSWER_NO, EXIT_BAD_INPUT, EXIT_INTERNAL, EXIT_INTERRUPTED = 0, 1, 2, 3, 130


#: A value that starts like a negative number ("-0.5,0.2", "-.5", "-1e-3;2,3"), not like an option.
_NEGATIVE_VALUE = re.compile(r"-\.?\d")


def join_negative_values(parser: argparse.ArgumentParser, args: Sequence[str]) -> list[str]:
    """``--opt -0.5,0.2`` -> ``--opt=-0.5,0.2`` for every option of ``parser`` that takes one value.

    argparse reads a token starting with '-' as an option unless it is a plain negative number
    ("-0.5"), so a value list whose first value is negative ("--q -0.5,0.2,0.1") would be "expected one
    argument". A token that starts with '-' followed by a digit or '.'+digit, right after an option
    string of this parser (exact spelling) that takes exactly one value, is joined to it with '='.
    Tokens after "--" are left alone.
    """
    actions = parser._option_string_actions  # noqa: SLF001 - argparse's option table (stable since 2.7)
    out: list[str] = []
    i, args = 0, list(args)
    while i < len(args):
        tok = args[i]
        if tok == "--":
            out.extend(args[i:])
            break
        act = actions.get(tok)
        if (act is not None and act.nargs is None and i + 1 < len(args) and args[i + 1] not in actions
                and _NEGATIVE_VALUE.match(args[i + 1])):
            out.append(f"{tok}={args[i + 1]}")
            i += 2
            continue
        out.append(tok)
        i += 1
    return out


class CLIParser(argparse.ArgumentParser):
    """argparse that raises ConfigError instead of exiting, so all bad input maps to exit 2.

    Values of single-value options may start with a minus sign (``--q -0.5,0.2,0.1``, as well as
    ``--q=-0.5,0.2,0.1``): see :func:`join_negative_values` (each subcommand's parser applies it to
    its own options).
    """

    def error(self, message: str):  # noqa: D401
        raise ConfigError(f"{self.prog}: {message}")

    def parse_known_args(self, args=None, namespace=None):
        args = sys.argv[1:] if args is None else args
        return super().parse_known_args(join_negative_values(self, args), namespace)


def parse_vector(text: str, name: str, n: int | None = None) -> np.ndarray:
    """Parse a comma-separated vector option; ConfigError naming the option on failure.

    Every item must be a finite number: an empty item ("0,,0", "1,2,") is an error, not skipped.
    """
    items = text.split(",")
    if any(t.strip() == "" for t in items):
        raise ConfigError(f"--{name}: empty value in the comma-separated list (got {text!r})")
    try:
        vals = [float(t) for t in items]
    except ValueError:
        raise ConfigError(f"--{name}: expected comma-separated numbers (got {text!r})") from None
    if not vals or not all(math.isfinite(v) for v in vals):
        raise ConfigError(f"--{name}: expected finite comma-separated numbers (got {text!r})")
    if n is not None and len(vals) != n:
        raise ConfigError(f"--{name}: expected {n} values, one per joint (got {len(vals)}: {text!r})")
    return np.array(vals)


def strict_json(obj, bad: list | None = None):
    """A JSON-safe copy of ``obj``: non-finite floats become None; their paths are appended to ``bad``."""
    from manipctl.serialization import nonfinite_paths, plain

    if bad is not None:
        bad.extend(nonfinite_paths(obj))
    return plain(obj, nonfinite="none")


def print_json(obj) -> None:
    """Strict JSON on stdout (no NaN / Infinity tokens: they become null)."""
    sys.stdout.write(json.dumps(strict_json(obj), indent=2, allow_nan=False) + "\n")


def console(*, soft_wrap: bool = True):
    """The rich console of the commands' tables on stdout (160 columns when not a terminal)."""
    from rich.console import Console

    width = None if sys.stdout.isatty() else 160
    return Console(highlight=False, soft_wrap=soft_wrap, width=width)


# --------------------------------------------------------------------------------------------
def add_design_options(s: argparse.ArgumentParser, *, controller_required: bool = True) -> None:
    """The design options shared by ``design``, ``eta-table`` and ``simulate``."""
    from manipctl.design.feedforward import FEEDFORWARD_MODELS
    from manipctl.design.options import CONTROLLERS

    s.add_argument("--controller", required=controller_required, choices=CONTROLLERS)
    s.add_argument("--bounds", choices=("element", "ratio"), default="element",
                   help="element: faithful separate bounds; ratio: affine-in-b ratio bounds (docs/methods.md §12.5)")
    s.add_argument("--eps", help="boundary layers eps_i, comma-separated (default: the thesis set)")
    s.add_argument("--q-scale", help="Q_i = q I in the scaled error coordinates (one value or one per joint)")
    s.add_argument("--poles", help="three closed-loop poles of each decoupled subsystem (default -20,-150,-250)")
    s.add_argument("--error-scaling", type=float, default=20.0,
                   help="omega_c of the state scaling S = diag(1, 1/w, 1/w^2) (docs/methods.md §12.9; default 20; 1 = unscaled)")
    s.add_argument("--boundary-layer", choices=("constant", "sampled"), default="constant")
    s.add_argument("--feedforward", action="store_true", help="add a feed-forward voltage (--feedforward-model)")
    s.add_argument("--feedforward-model", choices=FEEDFORWARD_MODELS, default="joint",
                   help="joint: each joint's nominal feed-forward (default); inverse-dynamics: the nominal full "
                        "model's inverse at the middle payload (implies --feedforward; docs/certificates.md)")
    s.add_argument("--coordinator-period", type=float, help="T_c of hier1/hier2, s (default 0.01)")
    s.add_argument("--control-period", type=float, default=1e-3, help="controller sample period, s")
    s.add_argument("--layer-period", type=float,
                   help="--boundary-layer sampled: the period its gain is designed for, s (default: the control "
                        "period; longer lowers the gain inside the layer)")
    s.add_argument("--payload-range", help="design payload range LO,HI in kg (default: the robot file's)")
    s.add_argument("--beta", help="weights beta_i of the composite Lyapunov function")
    s.add_argument("--input-coupling", choices=("bound", "neglect"), default="bound")
    s.add_argument("--surface", choices=("cl81", "leitmann81"), default="cl81")
    s.add_argument("--linear-method", choices=("poles", "lqr"), default="poles")
    s.add_argument("--coordinator-scaled", action="store_true", help="Method 2 coordinator divides by 1 - delta")
    s.add_argument("--coordinator-sends", choices=("correction", "rho"), default="correction")
    s.add_argument("--samples", type=int, default=20000, help="region samples of the bounds (default 20000)")
    s.add_argument("--region", choices=("trajectory", "limits"), default="trajectory",
                   help="bound over the trajectory envelope + margin (default) or the whole joint-limit box")
    s.add_argument("--seed", type=int, default=0, help="seed of the bound sampling")


def options_from_args(args, n: int):
    """DesignOptions from parsed CLI options (ConfigError naming the option on bad values)."""
    from manipctl.design.options import DesignOptions

    kw = dict(controller=args.controller, bounds=args.bounds, boundary_layer=args.boundary_layer,
              feedforward=args.feedforward or args.feedforward_model != "joint",
              feedforward_model=args.feedforward_model, control_period_s=args.control_period,
              coordinator_period_s=args.coordinator_period, input_coupling=args.input_coupling,
              surface=args.surface, linear_method=args.linear_method, coordinator_scaled=args.coordinator_scaled,
              coordinator_sends=args.coordinator_sends, error_scaling=args.error_scaling,
              layer_period_s=getattr(args, "layer_period", None))
    if args.eps is not None:
        kw["eps"] = tuple(_in_range(parse_vector(args.eps, "eps", n), "eps", *_VECTOR_RANGES["eps"]))
    if args.q_scale is not None:
        kw["q_scale"] = tuple(_in_range(parse_vector(args.q_scale, "q-scale"), "q-scale", *_VECTOR_RANGES["q-scale"]))
    if args.poles is not None:
        kw["poles"] = tuple(_in_range(parse_vector(args.poles, "poles", 3), "poles", *_VECTOR_RANGES["poles"]))
    if args.beta is not None:
        kw["beta"] = tuple(_in_range(parse_vector(args.beta, "beta"), "beta", *_VECTOR_RANGES["beta"]))
    return DesignOptions(**kw)


#: Ranges of the vector design options: (lo, hi, lo_open, hi_open).
_VECTOR_RANGES = {"eps": (0.0, 1e3, True, False), "q-scale": (0.0, 1e6, True, False),
                  "poles": (-1e5, -1e-3, False, False), "beta": (0.0, 1e6, True, False)}


def _in_range(values: np.ndarray, name: str, lo: float, hi: float, lo_open: bool, hi_open: bool) -> np.ndarray:
    """Every value of a vector option within its range; ConfigError naming the option and the value."""
    from manipctl.limits import check_real

    for v in values:
        check_real(float(v), f"--{name}", lo=lo, hi=hi, lo_open=lo_open, hi_open=hi_open)
    return values


def payload_range(args, robot):
    """``--payload-range LO,HI`` as a pair of floats, or None when not given."""
    if args.payload_range is None:
        return None
    lo, hi = parse_vector(args.payload_range, "payload-range", 2)
    if lo < 0 or lo > hi or hi > MAX_PAYLOAD_KG:
        raise ConfigError(f"--payload-range: need 0 <= LO <= HI <= {MAX_PAYLOAD_KG:g} kg (got {args.payload_range!r})")
    return (float(lo), float(hi))


def build_design(args):
    """robot -> model -> region -> decomposition -> design, from CLI options. Returns the DesignBundle."""
    from manipctl.description import load_robot
    from manipctl.design import design_for_robot

    robot = load_robot(args.robot)
    opts = options_from_args(args, robot.n)
    if args.samples < 100:
        raise ConfigError(f"--samples: must be >= 100 (got {args.samples})")
    return design_for_robot(robot, opts, payload_range=payload_range(args, robot), samples=args.samples,
                            seed=args.seed, region=args.region)


def fmt(v, digits=4):
    """A number for a table cell: ``digits`` significant digits, "-" for None."""
    if v is None:
        return "-"
    if isinstance(v, float) and not math.isfinite(v):
        return "inf" if v > 0 else "-inf"
    return f"{v:.{digits}g}"


class Unset:
    """Default of the simulate command's design options: tells "not given" from "given the default"."""

    def __repr__(self) -> str:
        return "<not given>"


UNSET = Unset()


def flag(dest: str) -> str:
    """The option string of an argparse ``dest`` (``q_scale`` -> ``--q-scale``)."""
    return "--" + dest.replace("_", "-")


#: The stated range of every numeric scalar option (dest: (kind, lo, hi, lo_open)); checked by
#: :func:`check_option_ranges` before a command computes anything.
_SCALAR_RANGES = {
    "seed": ("int", 0, None, False),
    "samples": ("int", 100, None, False),
    "error_scaling": ("real", 0.0, 1e4, True),
    "control_period": ("real", 1e-5, 1.0, False),
    "coordinator_period": ("real", 1e-5, 10.0, False),
    "payload": ("real", 0.0, MAX_PAYLOAD_KG, False),
    "duration": ("real", 0.0, None, True),
    "step": ("real", 1e-7, 1.0, False),
    "voltage_limit": ("real", 0.0, 1e5, True),
    "noise": ("real", 0.0, 1.0, False),
}


def check_option_ranges(args) -> None:
    """ConfigError naming the first numeric option outside its stated range (docs/cli.md, "Ranges")."""
    from manipctl.limits import MAX_DURATION_S, MAX_REGION_SAMPLES, MAX_SEED, check_int, check_real

    his = {"seed": MAX_SEED, "samples": MAX_REGION_SAMPLES, "duration": MAX_DURATION_S}
    for dest, (kind, lo, hi, lo_open) in _SCALAR_RANGES.items():
        value = getattr(args, dest, None)
        if value is None or isinstance(value, Unset):
            continue
        hi = his.get(dest, hi)
        name = flag(dest) if "_" not in dest else f"{flag(dest)} ({dest})"  # the option and the field
        if kind == "int":
            check_int(value, name, lo=lo, hi=hi)
        else:
            check_real(value, name, lo=lo, hi=hi, lo_open=lo_open)
    for dest, name in (("eps", "eps"), ("q_scale", "q-scale"), ("poles", "poles"), ("beta", "beta")):
        text = getattr(args, dest, None)
        if isinstance(text, str):
            _in_range(parse_vector(text, name), name, *_VECTOR_RANGES[name])
    cp, tc, dur = (getattr(args, k, None) for k in ("control_period", "coordinator_period", "duration"))
    cp = None if isinstance(cp, Unset) else cp
    tc = None if isinstance(tc, Unset) else tc
    if tc is not None and cp is not None and tc < cp:
        raise ConfigError(f"--coordinator-period: must not be shorter than the control period {cp:g} s (got {tc:g})")
    if tc is not None and dur is not None and tc > dur:
        raise ConfigError(f"--coordinator-period: must not exceed the run's duration {dur:g} s (got {tc:g}): the "
                          "coordinator would never sample")


def owns_out(kind: str, func: Callable) -> Callable:
    """``func(args)`` behind the checks every writing command makes BEFORE computing: option ranges, then
    the output folder (``args.out``: see :func:`manipctl.results.folders.check_out`, with ``--overwrite``),
    whose writer's lock is held for the whole command."""
    @functools.wraps(func)
    def wrapper(args) -> int:
        check_option_ranges(args)
        if getattr(args, "out", None) is None:
            return func(args)
        from manipctl.results.folders import check_out, hold

        out = check_out(args.out, kind, overwrite=getattr(args, "overwrite", False))
        with hold(out):
            return func(args)
    return wrapper


def checked(func: Callable) -> Callable:
    """``func(args)`` after :func:`check_option_ranges` (the commands that write nothing)."""
    @functools.wraps(func)
    def wrapper(args) -> int:
        check_option_ranges(args)
        return func(args)
    return wrapper

