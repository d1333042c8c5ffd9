"""The ``manipctl`` command line: a thin layer that parses, calls the library, prints, maps errors.

Exit codes (docs/cli.md): 0 success; 1 a certificate does not hold or a run diverged (results still
written); 2 bad input (robot file, option); 3 internal error. One line per problem on stderr, no
traceback unless ``--debug``.
"""

from __future__ import annotations

import argparse
import errno
import functools
import json
import math
import re
import sys
import traceback
from typing import Callable, Sequence

import numpy as np

from manipctl.errors import ConfigError, DesignError, ManipctlError, RobotFileError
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


def strict_json(obj, path: str = "", bad: list | None = None):
    """A JSON-safe copy of ``obj``: non-finite floats become None; their paths are appended to ``bad``."""
    if isinstance(obj, (float, np.floating)):
        x = float(obj)
        if math.isfinite(x):
            return x
        if bad is not None:
            bad.append(path or "(top level)")
        return None
    if isinstance(obj, (np.integer,)):
        return int(obj)
    if isinstance(obj, np.ndarray):
        return strict_json(obj.tolist(), path, bad)
    if isinstance(obj, dict):
        return {str(k): strict_json(v, f"{path}.{k}" if path else str(k), bad) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [strict_json(v, f"{path}[{i}]", bad) for i, v in enumerate(obj)]
    return obj


def _print_json(obj) -> None:
    """Strict JSON on stdout (no NaN / Infinity tokens: they become null)."""
    sys.stdout.write(json.dumps(strict_json(obj), indent=2, allow_nan=False) + "\n")


def _console():
    from rich.console import Console

    width = None if sys.stdout.isatty() else 160
    return Console(highlight=False, soft_wrap=True, width=width)


# --------------------------------------------------------------------------------------------
def cmd_robots(args) -> int:
    from manipctl.description import list_robots

    entries = list_robots()
    if args.json:
        _print_json([{"name": e.name, "n_joints": e.n_joints, "description": e.description,
                      "path": str(e.path)} for e in entries])
        return EXIT_OK
    from rich.table import Table

    t = Table(title="manipctl robot catalog")
    for col in ("name", "joints", "description"):
        t.add_column(col)
    for e in entries:
        t.add_row(e.name, str(e.n_joints), e.description)
    _console().print(t)
    return EXIT_OK


def cmd_describe(args) -> int:
    from manipctl.description import load_robot
    from manipctl.dynamics.integrated import build_model

    model = build_model(load_robot(args.robot))
    d = model.describe()
    if args.json:
        _print_json(d)
        return EXIT_OK
    from rich.table import Table

    con = _console()
    con.print(f"[bold]{d['name']}[/bold]: {d['description']}")
    con.print(f"source: {d['source']}")
    con.print(f"gravity {d['gravity']} m/s^2; payload {d['payload']['mass_range']} kg at "
              f"{d['payload']['com']} m (frame {d['n_joints']})")
    t = Table(title="links (standard D-H; SI)")
    for col in ("joint", "a", "alpha", "d", "offset", "q limits", "mass", "com", "I_xx,I_yy,I_zz"):
        t.add_column(col)
    for j in d["joints"]:
        I = np.array(j["link"]["inertia"])
        t.add_row(j["name"], f"{j['dh']['a']:.4g}", f"{j['dh']['alpha']:.4g}", f"{j['dh']['d']:.4g}",
                  f"{j['dh']['offset']:.4g}", "[{:.3g}, {:.3g}]".format(*j["limits"]["q"]),
                  f"{j['link']['mass']:.4g}", ", ".join(f"{v:.4g}" for v in j["link"]["com"]),
                  ", ".join(f"{v:.4g}" for v in np.diag(I)))
    con.print(t)
    t = Table(title="motors and gears (motor side) with joint-side derived quantities")
    cols = ("joint", "J_m", "B_m", "K_a", "K_b", "R_a", "L_a", "gear", "J_r", "K_r", "K_u", "R/L", "V max")
    for col in cols:
        t.add_column(col)
    der = d["derived"]
    for k, j in enumerate(d["joints"]):
        mo = j["motor"]
        t.add_row(j["name"], *(f"{mo[x]:.4g}" for x in ("rotor_inertia", "viscous_friction", "torque_constant",
                                                          "back_emf_constant", "resistance", "inductance",
                                                          "gear_ratio")),
                  f"{der['reflected_inertia'][k]:.4g}", f"{der['torque_per_ampere_joint'][k]:.4g}",
                  f"{der['K_u'][k]:.4g}", f"{der['electrical_pole'][k]:.4g}",
                  "-" if mo["voltage_limit"] is None else f"{mo['voltage_limit']:.4g}")
    con.print(t)
    z = d["at_zero_pose"]
    con.print("M(0) at min payload [kg m^2]:\n" + np.array2string(np.array(z["mass_matrix_min_payload"]), precision=4))
    con.print("M(0) at max payload [kg m^2]:\n" + np.array2string(np.array(z["mass_matrix_max_payload"]), precision=4))
    con.print(f"G(0) at min / max payload [N m]: {np.round(z['gravity_min_payload'], 4).tolist()} / "
              f"{np.round(z['gravity_max_payload'], 4).tolist()}")
    con.print("state layout, model A: " + ", ".join(d["state_layout"]["A"]))
    con.print("state layout, model B: " + ", ".join(d["state_layout"]["B"]))
    return EXIT_OK


def cmd_dynamics(args) -> int:
    from manipctl.description import load_robot
    from manipctl.dynamics.integrated import build_model

    robot = load_robot(args.robot)
    n = robot.n
    q = parse_vector(args.q, "q", n)
    qd = parse_vector(args.qd, "qd", n) if args.qd is not None else np.zeros(n)
    qdd = parse_vector(args.qdd, "qdd", n) if args.qdd is not None else np.zeros(n)
    lo, hi = robot.payload.mass_range
    payload = lo if args.payload is None else args.payload
    if not math.isfinite(payload) or payload < 0 or payload > MAX_PAYLOAD_KG:
        raise ConfigError(f"--payload: must be a finite mass in [0, {MAX_PAYLOAD_KG:g}] kg (got {args.payload})")
    model = build_model(robot)
    M = model.mass_matrix(q, payload)
    cor = model.coriolis(q, qd, payload)
    grav = model.gravity(q, payload)
    tau = model.inverse_dynamics(q, qd, qdd, payload)
    out = {
        "robot": robot.name,
        "q": q.tolist(), "qd": qd.tolist(), "qdd": qdd.tolist(), "payload": payload,
        "mass_matrix": M.tolist(), "coriolis": cor.tolist(), "gravity": grav.tolist(), "tau": tau.tolist(),
    }
    bad: list[str] = []
    out = strict_json(out, bad=bad)
    out["status"] = "ok" if not bad else "non-finite"
    out["non_finite"] = bad
    if bad:
        import warnings

        warnings.warn(f"dynamics: {len(bad)} non-finite values (shown as null), first {bad[0]}", UserWarning,
                      stacklevel=2)
    if args.json:
        _print_json(out)
        return EXIT_OK if not bad else EXIT_ANSWER_NO
    con = _console()
    con.print(f"{robot.name} at q = {q.tolist()}, qd = {qd.tolist()}, qdd = {qdd.tolist()}, payload {payload} kg")
    con.print("mass matrix M(q) [kg m^2]:\n" + np.array2string(M, precision=5))
    con.print(f"coriolis [N m]: {np.array2string(cor, precision=5)}")
    con.print(f"gravity  [N m]: {np.array2string(grav, precision=5)}")
    con.print(f"tau = M qdd + coriolis + gravity [N m]: {np.array2string(tau, precision=5)}")
    return EXIT_OK


# --------------------------------------------------------------------------------------------
def add_design_options(s: argparse.ArgumentParser, *, controller_required: bool = True) -> None:
    """The design options shared by ``design``, ``eta-table`` and ``simulate``."""
    from manipctl.design.options import CONTROLLERS

    s.add_argument("--controller", required=controller_required, choices=CONTROLLERS)
    s.add_argument("--bounds", choices=("element", "ratio"), default="element",
                   help="element: faithful separate bounds; ratio: affine-in-b ratio bounds (spec Q5)")
    s.add_argument("--eps", help="boundary layers eps_i, comma-separated (default: the thesis set)")
    s.add_argument("--q-scale", help="Q_i = q I in the scaled error coordinates (one value or one per joint)")
    s.add_argument("--poles", help="three closed-loop poles of each decoupled subsystem (default -20,-150,-250)")
    s.add_argument("--error-scaling", type=float, default=20.0,
                   help="omega_c of the state scaling S = diag(1, 1/w, 1/w^2) (spec Q9; default 20; 1 = unscaled)")
    s.add_argument("--boundary-layer", choices=("constant", "sampled"), default="constant")
    s.add_argument("--feedforward", action="store_true", help="add the decentralized nominal feed-forward")
    s.add_argument("--coordinator-period", type=float, help="T_c of hier1/hier2, s (default 0.01)")
    s.add_argument("--control-period", type=float, default=1e-3, help="controller sample period, s")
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
              feedforward=args.feedforward, control_period_s=args.control_period,
              coordinator_period_s=args.coordinator_period, input_coupling=args.input_coupling,
              surface=args.surface, linear_method=args.linear_method, coordinator_scaled=args.coordinator_scaled,
              coordinator_sends=args.coordinator_sends, error_scaling=args.error_scaling)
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


def _payload_range(args, robot):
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
    return design_for_robot(robot, opts, payload_range=_payload_range(args, robot), samples=args.samples,
                            seed=args.seed, region=args.region)


def _fmt(v, digits=4):
    if v is None:
        return "-"
    if isinstance(v, float) and not math.isfinite(v):
        return "inf" if v > 0 else "-inf"
    return f"{v:.{digits}g}"


def print_design_report(bundle) -> None:
    from rich.table import Table

    d, dec = bundle.design, bundle.decomposition
    con = _console()
    c = d.certificate
    con.print(f"[bold]{d.controller}[/bold] design for {d.robot_name} (bounds: {d.bounds_mode}; "
              f"payload {list(dec.region.payload)} kg; {dec.n_samples} region samples, inflation "
              f"{dec.inflation:.0%})")
    cs = dec.constants(d.bounds_mode)
    t = Table(title="subsystem bounds and gains (b in rad/(V s^3))")
    for col in ("joint", "b_min", "b_max", "delta_bar", "h^ (scaled)", "K", "poles", "||P B||", "eps", "rho1"):
        t.add_column(col)
    hs = d.decomposition_summary.get("h_hat_scaled", [0] * d.n)
    for i, s in enumerate(d.subsystems):
        t.add_row(s.name, _fmt(s.b_min), _fmt(s.b_max), _fmt(float(cs.delta_bar[i]), 3), _fmt(float(hs[i])),
                  ", ".join(_fmt(float(k)) for k in s.K),
                  ", ".join(_fmt(float(p.real), 3) for p in s.closed_loop_poles), _fmt(s.PB_norm),
                  _fmt(s.eps), _fmt(s.rho1))
    con.print(t)
    if c.test_matrix is not None:
        con.print(f"test matrix {c.name}:\n" + np.array2string(np.asarray(c.test_matrix), precision=4))
        con.print(f"lambda_min({c.name}) = {_fmt(c.test_matrix_min_eig)}")
    if c.input_gain_kappa is not None:
        con.print(f"input-gain uncertainty kappa = {_fmt(c.input_gain_kappa)} (must be < 1)")
    if c.holds is None:
        con.print("certificate: none (the linear baseline has no robust certificate)")
    else:
        verdict = "[green]HOLDS[/green]" if c.holds else "[red]DOES NOT HOLD[/red]"
        con.print(f"certificate: {verdict}; eta = {_fmt(c.eta)} (scaled coordinates; bounds every position "
                  f"error), eta in original units = {_fmt(c.eta_original)}")
    for note in c.notes:
        con.print(f"  - {note}")


def cmd_design(args) -> int:
    from dataclasses import replace

    bundle = build_design(args)
    search = None
    if args.search:
        from manipctl.design.search import search_certificate

        search = search_certificate(bundle.decomposition, bundle.design.options, bundle.design.trajectory)
        bundle = replace(bundle, design=search.best)
    d = bundle.design
    if args.json:
        out = d.to_dict() | {"decomposition": bundle.decomposition.to_dict()}
        if search is not None:
            out["search"] = search.to_dict()
        _print_json(out)
    else:
        if search is not None:
            from rich.table import Table

            t = Table(title=f"automatic search: {len(search.tried)} candidates (omega_c, poles, beta, Q_i)")
            for col in ("how", "omega_c", "poles", "beta", "q", "lambda_min(W)", "margin", "holds", "eta"):
                t.add_column(col)
            for r in search.tried:
                if "error" in r:
                    t.add_row(r["how"], _fmt(r["error_scaling"]), str(r["poles"]), "-", "-", "-", "-", "error", r["error"])
                    continue
                t.add_row(r["how"], _fmt(r["error_scaling"]), ",".join(_fmt(p, 3) for p in r["poles"]),
                          ",".join(_fmt(b, 3) for b in r["beta"]), ",".join(_fmt(q, 3) for q in r["q_scale"]),
                          _fmt(r["test_matrix_min_eig"]), _fmt(r["normalised_margin"]), str(r["holds"]), _fmt(r["eta"]))
            _console().print(t)
            _console().print("best candidate:" + (" certificate holds" if search.holds else " no candidate holds"))
        print_design_report(bundle)
    return EXIT_ANSWER_NO if d.certificate.holds is False else EXIT_OK


#: Controllers without a robust certificate (no eta to tabulate).
_NO_CERTIFICATE = ("linear", "pd")


def cmd_eta_table(args) -> int:
    from manipctl.design import THESIS_EPS_SETS, design

    if args.controller in _NO_CERTIFICATE:
        raise ConfigError(f"--controller {args.controller}: has no robust certificate, so no eta to tabulate; "
                          "use local, global, centralized, hier1 or hier2")
    bundle = build_design(args)
    dec, base, traj = bundle.decomposition, bundle.design.options, bundle.design.trajectory
    if dec.n != 3:
        raise ConfigError("eta-table: the thesis eps sets are for 3 joints")
    rows_eps = []
    for eps in THESIS_EPS_SETS:
        c = design(dec, base.with_changes(eps=eps), traj).certificate
        rows_eps.append({"eps": list(eps), "eta": c.eta, "holds": c.holds, "test_matrix_min_eig": c.test_matrix_min_eig})
    rows_q = []
    for q in (0.5, 1.0, 1.1, 1.5, 2.0, 5.0):
        c = design(dec, base.with_changes(q_scale=(q,)), traj).certificate
        rows_q.append({"q": q, "eta": c.eta, "holds": c.holds, "test_matrix_min_eig": c.test_matrix_min_eig})
    if args.json:
        from manipctl.design.types import _jsonable

        _print_json(_jsonable({"robot": dec.robot_name, "controller": base.controller, "bounds": base.bounds,
                               "table_5_1": rows_eps, "table_5_2": rows_q}))
        return EXIT_OK
    from rich.table import Table

    con = _console()
    t = Table(title=f"Table 5-1 analogue: eta of {base.controller} for each eps set ({dec.robot_name}, "
                    f"{base.bounds} bounds)")
    for col in ("eps", "eta", "lambda_min(W)", "holds"):
        t.add_column(col)
    for r in rows_eps:
        t.add_row(", ".join(str(e) for e in r["eps"]), _fmt(r["eta"]), _fmt(r["test_matrix_min_eig"]), str(r["holds"]))
    con.print(t)
    t = Table(title="Table 5-2 analogue: eta for Q_i = q I_3")
    for col in ("q", "eta", "lambda_min(W)", "holds"):
        t.add_column(col)
    for r in rows_q:
        t.add_row(_fmt(r["q"]), _fmt(r["eta"]), _fmt(r["test_matrix_min_eig"]), str(r["holds"]))
    con.print(t)
    return EXIT_OK


def parse_perturbation(text: str | None, n: int):
    if text is None:
        return None
    t = text.strip()
    if t.upper().startswith("S") and len(t) == 2:
        from manipctl.studies.presets import perturbation_preset

        try:
            E = perturbation_preset(t.upper(), n)
        except ConfigError as exc:
            raise ConfigError(f"--{exc}") from None
        return tuple(tuple(float(v) for v in row) for row in E)
    if ";" in t:
        rows = [parse_vector(r, "perturbation", n) for r in t.split(";")]
        if len(rows) != n:
            raise ConfigError(f"--perturbation: expected {n} rows separated by ';' (got {len(rows)})")
        return tuple(tuple(float(v) for v in r) for r in rows)
    try:
        v = float(t)
    except ValueError:
        raise ConfigError(f"--perturbation: expected a number, S0..S4 or an N x N matrix (got {text!r})") from None
    if not math.isfinite(v) or v < 0:
        raise ConfigError(f"--perturbation: must be finite and >= 0 (got {text!r})")
    return v


#: Options of ``simulate`` that make the design (``add_design_options``); with ``--design`` each one given
#: must equal the saved value. ``--seed`` is not among them: with ``--design`` it is the scenario's seed only.
_SIM_DESIGN_DESTS = ("controller", "bounds", "eps", "q_scale", "poles", "error_scaling", "boundary_layer",
                     "feedforward", "coordinator_period", "control_period", "payload_range", "beta",
                     "input_coupling", "surface", "linear_method", "coordinator_scaled", "coordinator_sends",
                     "samples", "region")
#: Options that build the decomposition rather than the DesignOptions (checked against design.json's build).
_SIM_BUILD_DESTS = ("samples", "region", "payload_range")


class _Unset:
    """Default of the simulate command's design options: tells "not given" from "given the default"."""

    def __repr__(self) -> str:
        return "<not given>"


_UNSET = _Unset()


def _simulate_design_given(args) -> set[str]:
    """The design options given on the command line; the others get their usual defaults."""
    given = set()
    for dest in _SIM_DESIGN_DESTS:
        if getattr(args, dest) is _UNSET:
            setattr(args, dest, args._design_defaults[dest])
        else:
            given.add(dest)
    return given


def _flag(dest: str) -> str:
    return "--" + dest.replace("_", "-")


def _saved_design(args, robot, given: set[str]):
    """The design of ``--design`` for ``robot``, after checking the robot and the design options given."""
    from manipctl.results.store import read_design_file

    saved = read_design_file(args.design)
    d = saved.design
    where = str(saved.path)
    saved_name = saved.robot_name or d.robot_name
    if robot.name != saved_name or d.robot_name != saved_name:
        raise ConfigError(f"--design: {where} was saved for robot {saved_name!r}, not for {robot.name!r}")
    if saved.robot_hash is not None and saved.robot_hash != robot.content_hash():
        raise ConfigError(f"--design: {where} was saved for a robot {d.robot_name!r} with other parameters "
                          f"(content {saved.robot_hash[:12]}) than {robot.origin or robot.name!r} "
                          f"(content {robot.content_hash()[:12]})")
    opt_given = sorted(given - set(_SIM_BUILD_DESTS))
    if opt_given:
        if "controller" not in given:
            args.controller = d.options.controller
        wanted = options_from_args(args, robot.n).to_dict()
        saved_opts = d.options.to_dict()
        key = {"control_period": "control_period_s", "coordinator_period": "coordinator_period_s",
               "q_scale": "q_scale"}
        for dest in opt_given:
            k = key.get(dest, dest)
            if wanted[k] != saved_opts[k]:
                raise ConfigError(f"--design: {_flag(dest)} {wanted[k]!r} differs from the saved design's "
                                  f"{saved_opts[k]!r} ({where}); drop the option or design anew")
    for dest in sorted(given & set(_SIM_BUILD_DESTS)):
        value = _payload_range(args, robot) if dest == "payload_range" else getattr(args, dest)
        rec = (saved.build or {}).get(dest, _UNSET)
        if dest == "payload_range" and isinstance(rec, list):
            rec = tuple(rec)
        if rec is _UNSET:
            raise ConfigError(f"--design: {_flag(dest)} cannot be checked against {where} (not recorded); "
                              "drop the option or design anew")
        if rec != value:
            raise ConfigError(f"--design: {_flag(dest)} {value!r} differs from the saved design's {rec!r} "
                              f"({where}); drop the option or design anew")
    decomposition = None
    if saved.decomposition_path is not None and args.out is not None:
        from manipctl.results.store import load_decomposition

        decomposition = load_decomposition(saved.decomposition_path)
    return d, decomposition, saved.build


def physical_flags(model, design, result, metrics: dict, payload: float) -> dict:
    """What a run's answer must say about its physics, with a warning line for each problem:

    * ``payload_outside_design_range``: the true payload lies outside the payload range the design was
      bounded for; then the design's certificate says nothing about this run (``certificate_applies``
      false, ``certificate_holds`` null; the design's own verdict stays in ``design_certificate_holds``);
    * ``beyond_drive_rating``: joints whose peak |u| exceeds the robot file's ``voltage_limit``, or whose
      peak |i_a| exceeds the stall current at that voltage (``voltage_limit / resistance``).
    """
    import warnings

    region = (getattr(design, "decomposition_summary", None) or {}).get("region") or {}
    pr = region.get("payload")
    flags: dict = {"design_payload_range": None if pr is None else [float(pr[0]), float(pr[1])]}
    outside = pr is not None and not (float(pr[0]) <= payload <= float(pr[1]))
    flags["payload_outside_design_range"] = bool(outside)
    holds = design.certificate.holds
    flags["design_certificate_holds"] = holds
    flags["certificate_applies"] = holds is not None and not outside
    if outside:
        flags["certificate_holds"] = None
        warnings.warn(f"payload {payload:g} kg is outside the design's payload range [{float(pr[0]):g}, "
                      f"{float(pr[1]):g}] kg: the design's certificate does not apply to this run", UserWarning,
                      stacklevel=2)
    joints = list(metrics["joints"])
    vlim = np.asarray(model.motors.voltage_limit, dtype=float)
    ilim = vlim / np.asarray(model.motors.resistance, dtype=float)
    umax = np.array([np.nan if v is None else float(v) for v in metrics["max_u"]])
    try:
        ia = np.asarray(result["i_a"], dtype=float)
        imax = np.nanmax(np.abs(ia), axis=0) if ia.size else np.full(len(joints), np.nan)
    except (KeyError, ValueError):
        imax = np.full(len(joints), np.nan)
    over_v = [j for j, u, v in zip(joints, umax, vlim) if np.isfinite(v) and np.isfinite(u) and u > v * (1 + 1e-9)]
    over_i = [j for j, i, c in zip(joints, imax, ilim) if np.isfinite(c) and np.isfinite(i) and i > c * (1 + 1e-9)]
    flags["drive_rating"] = {"voltage_limit": [float(v) if np.isfinite(v) else None for v in vlim],
                             "stall_current": [float(c) if np.isfinite(c) else None for c in ilim],
                             "max_abs_current": [float(i) if np.isfinite(i) else None for i in imax]}
    flags["beyond_drive_rating"] = {"voltage": over_v, "current": over_i}
    if over_v:
        k = joints.index(over_v[0])
        warnings.warn(f"|u| beyond the drive's voltage rating on {', '.join(over_v)} (e.g. {over_v[0]}: "
                      f"{umax[k]:.4g} V > {vlim[k]:.4g} V; simulate with --robot-voltage-limit to saturate)",
                      UserWarning, stacklevel=2)
    if over_i:
        k = joints.index(over_i[0])
        warnings.warn(f"|i_a| beyond the drive's stall current on {', '.join(over_i)} (e.g. {over_i[0]}: "
                      f"{imax[k]:.4g} A > {ilim[k]:.4g} A = voltage_limit / resistance)", UserWarning, stacklevel=2)
    return flags


def cmd_simulate(args) -> int:
    from pathlib import Path

    from manipctl.results.metrics import compute_metrics
    from manipctl.results.store import write_run
    from manipctl.simulation import Scenario, simulate

    given = _simulate_design_given(args)
    if args.design is not None:
        from manipctl.description import load_robot
        from manipctl.dynamics.integrated import build_model

        robot = load_robot(args.robot)
        design, decomposition, build = _saved_design(args, robot, given)
        model = build_model(robot)
        control_period = args.control_period if "control_period" in given else design.options.control_period_s
        coordinator_period = (args.coordinator_period if "coordinator_period" in given
                              else design.options.coordinator_period_s)
    else:
        if args.controller is None:
            raise ConfigError("manipctl simulate: the following arguments are required: --controller "
                              "(or --design RUN_DIR|design.json)")
        bundle = build_design(args)
        model, design, decomposition = bundle.model, bundle.design, bundle.decomposition
        robot = model.robot
        control_period, coordinator_period = args.control_period, args.coordinator_period
        pr = _payload_range(args, robot)
        build = {"samples": args.samples, "seed": args.seed, "region": args.region,
                 "payload_range": None if pr is None else list(pr)}
    n = model.n
    payload = args.payload
    if payload is None:
        payload = model.robot.payload.nominal_mass
    vlim = None
    if args.voltage_limit is not None:
        vlim = args.voltage_limit
    elif args.robot_voltage_limit:
        v = model.motors.voltage_limit
        vlim = None if not np.all(np.isfinite(v)) else tuple(float(x) for x in v)
    noise = 0.0 if args.noise is None else args.noise
    scenario = Scenario(payload=payload, duration=args.duration, step=args.step,
                        control_period=control_period, coordinator_period=coordinator_period,
                        voltage_limit=vlim, noise_q=noise, noise_qd=10 * noise, noise_qdd=100 * noise,
                        delay=args.delay, perturbation=parse_perturbation(args.perturbation, n), seed=args.seed)
    result = simulate(model, design, scenario, design.trajectory)
    metrics = compute_metrics(result)
    out = {
        "status": result.status, "message": result.message, "diverged_at": result.diverged_at,
        "robot": model.robot.name, "controller": design.controller, "payload": payload,
        "joints": metrics["joints"], "max_abs_error": metrics["max_e_q"], "rms_error": metrics["rms_e_q"],
        "max_abs_voltage": metrics["max_u"], "metrics": metrics,
        "certificate_holds": design.certificate.holds, "eta": design.certificate.eta,
        "design_hash": design.content_hash(),
    }
    flags = physical_flags(model, design, result, metrics, payload)
    out.update(flags)
    if args.out is not None:
        folder = write_run(result, Path(args.out), design=design, decomposition=decomposition, build=build,
                           flags=flags)
        out["run_folder"] = str(folder)
    if args.json:
        from manipctl.design.types import _jsonable

        _print_json(_jsonable(out))
    else:
        con = _console()
        con.print(f"{out['robot']} / {out['controller']} at {payload} kg: status {result.status}"
                  + (f" ({result.message})" if result.message else ""))
        from rich.table import Table

        t = Table(title="per-joint metrics")
        for col in ("joint", "max |e_q| [mrad]", "rms e_q [mrad]", "final e_q [mrad]", "max |u| [V]",
                    "TV(u) [V/s]", "saturated"):
            t.add_column(col)
        for i, j in enumerate(metrics["joints"]):
            def mr(key, scale=1e3):
                v = metrics[key][i]
                return "-" if v is None else f"{v * scale:.4g}"
            t.add_row(j, mr("max_e_q"), mr("rms_e_q"), mr("final_e_q"), mr("max_u", 1), mr("tv_u_per_s", 1),
                      mr("frac_saturated", 1))
        con.print(t)
        if "run_folder" in out:
            con.print(f"run folder: {out['run_folder']}")
    return EXIT_ANSWER_NO if result.status != "ok" else EXIT_OK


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
        if value is None or isinstance(value, _Unset):
            continue
        hi = his.get(dest, hi)
        name = _flag(dest) if "_" not in dest else f"{_flag(dest)} ({dest})"  # the option and the field
        if kind == "int":
            check_int(value, name, lo=lo, hi=hi)
        else:
            check_real(value, name, lo=lo, hi=hi, lo_open=lo_open)
    for dest, name in (("eps", "eps"), ("q_scale", "q-scale"), ("poles", "poles"), ("beta", "beta")):
        text = getattr(args, dest, None)
        if isinstance(text, str):
            _in_range(parse_vector(text, name), name, *_VECTOR_RANGES[name])
    cp, tc, dur = (getattr(args, k, None) for k in ("control_period", "coordinator_period", "duration"))
    cp = None if isinstance(cp, _Unset) else cp
    tc = None if isinstance(tc, _Unset) else tc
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


def build_parser() -> argparse.ArgumentParser:
    p = CLIParser(prog="manipctl", description="Decentralized and hierarchical robust control of robot manipulators.")
    p.add_argument("--debug", action="store_true", help="show tracebacks on errors (accepted anywhere)")
    sub = p.add_subparsers(dest="command", required=True, parser_class=CLIParser)

    s = sub.add_parser("robots", help="list the robot catalog")
    s.add_argument("--json", action="store_true")
    s.set_defaults(func=cmd_robots)

    s = sub.add_parser("describe", help="parameters, derived quantities and state layout of a robot")
    s.add_argument("robot", help="catalog name or path to a robot YAML file")
    s.add_argument("--json", action="store_true")
    s.set_defaults(func=cmd_describe)

    s = sub.add_parser("dynamics", help="link dynamics M, coriolis, gravity, tau at a state")
    s.add_argument("robot")
    s.add_argument("--q", required=True, help="joint angles, rad, comma-separated")
    s.add_argument("--qd", help="joint velocities, rad/s (default 0)")
    s.add_argument("--qdd", help="joint accelerations, rad/s^2 (default 0)")
    s.add_argument("--payload", type=float, help="payload mass, kg (default: lower end of the range)")
    s.add_argument("--json", action="store_true")
    s.set_defaults(func=checked(cmd_dynamics))

    s = sub.add_parser("design", help="decompose, bound and design a controller with its certificate")
    s.add_argument("robot")
    add_design_options(s)
    s.add_argument("--search", action="store_true",
                   help="search omega_c, poles, beta and Q_i for a certificate that holds (or the best margin)")
    s.add_argument("--json", action="store_true")
    s.set_defaults(func=checked(cmd_design))

    s = sub.add_parser("simulate", help="simulate a design as a digital controller on the true plant")
    s.add_argument("robot")
    add_design_options(s, controller_required=False)
    s.add_argument("--design", metavar="RUN_DIR|design.json",
                   help="rerun a saved design (a run folder written with --out, or its design.json) instead of "
                        "designing anew; design options given with it must equal the saved ones")
    s.set_defaults(_design_defaults={a.dest: a.default for a in s._actions if a.dest in _SIM_DESIGN_DESTS})
    s.set_defaults(**{dest: _UNSET for dest in _SIM_DESIGN_DESTS})
    s.add_argument("--payload", type=float, help="true payload, kg (default: the middle of the range)")
    s.add_argument("--duration", type=float, default=3.0, help="s (default 3)")
    s.add_argument("--step", type=float, default=1e-4, help="RK4 base step, s (default 1e-4)")
    s.add_argument("--voltage-limit", type=float, help="supply saturation |u| <= V")
    s.add_argument("--robot-voltage-limit", action="store_true", help="saturate at the robot file's voltage_limit")
    s.add_argument("--noise", type=float, help="measurement noise std of q (rad); qd, qdd get 10x, 100x")
    s.add_argument("--delay", action="store_true", help="one-sample computation delay")
    s.add_argument("--perturbation", help="interconnection matrix E: a number, S0..S4 (spec §7.4) or rows")
    s.add_argument("--out", help="write the run folder (timeseries.nc, manifest.json, metrics.json, design.json, "
                                 "decomposition.json) here")
    s.add_argument("--json", action="store_true")
    s.add_argument("--overwrite", action="store_true",
                   help="replace an existing run folder at --out (never a folder of another kind)")
    s.set_defaults(func=owns_out("run", cmd_simulate))

    s = sub.add_parser("eta-table", help="the analogues of the thesis's Tables 5-1 and 5-2 (eta per eps set, per Q)")
    s.add_argument("robot")
    add_design_options(s)
    s.add_argument("--json", action="store_true")
    s.set_defaults(func=checked(cmd_eta_table))

    from manipctl.studies.campaign_cli import add_campaign_parsers
    from manipctl.studies.study_cli import add_study_parsers

    add_study_parsers(sub)
    add_campaign_parsers(sub)
    from manipctl.cli_certify import add_certify_parsers

    add_certify_parsers(sub)
    return p


def run(parser: argparse.ArgumentParser, argv: Sequence[str] | None = None) -> int:
    """Parse ``argv`` with ``parser`` and run the chosen command's ``func``; returns the exit code.

    The one error mapping of every manipctl command line (``manipctl``, and the standalone
    ``python -m manipctl.studies.campaign_cli``): bad input (robot file, option, design that cannot be
    built) -> one ``error:`` line per problem and exit 2; other manipctl errors and anything unexpected
    -> exit 3; Ctrl-C -> 130; warnings printed once each as ``warning:`` lines. ``--debug`` anywhere
    in ``argv`` adds the traceback. Never raises.

    Start-up, before anything compiles: :func:`manipctl.configure_simd` (512-bit vectors on AVX-512
    CPUs; also written to ``os.environ``, so the Dask workers of a local campaign cluster inherit it).
    """
    from manipctl.simd import configure_simd

    configure_simd()
    argv = list(sys.argv[1:] if argv is None else argv)
    debug = "--debug" in argv
    argv = [a for a in argv if a != "--debug"]
    tb = None
    try:
        args = parser.parse_args(argv)
        func: Callable = args.func
        import warnings

        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            try:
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


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
