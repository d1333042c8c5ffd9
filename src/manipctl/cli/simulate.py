"""``manipctl simulate``: design (or reload a saved design), simulate on the true plant, print, write
the run folder. Parse and call :mod:`manipctl.simulation` and :mod:`manipctl.results`; no numerics here."""

from __future__ import annotations

import math

import numpy as np

from manipctl.cli.common import (
    EXIT_ANSWER_NO,
    EXIT_OK,
    UNSET,
    add_design_options,
    build_design,
    console,
    flag,
    options_from_args,
    owns_out,
    parse_vector,
    payload_range,
    print_json,
)
from manipctl.errors import ConfigError, ScenarioFieldError


def add_simulate_parser(sub) -> None:
    """Register ``simulate`` on the ``manipctl`` sub-parsers."""
    s = sub.add_parser("simulate", help="simulate a design as a digital controller on the true plant")
    s.add_argument("robot")
    add_design_options(s, controller_required=False)
    s.add_argument("--design", metavar="RUN_DIR|design.json",
                   help="rerun a saved design (a run folder written with --out, or its design.json) instead of "
                        "designing anew; design options given with it must equal the saved ones")
    s.set_defaults(_design_defaults={a.dest: a.default for a in s._actions if a.dest in _SIM_DESIGN_DESTS})
    s.set_defaults(**{dest: UNSET for dest in _SIM_DESIGN_DESTS})
    s.add_argument("--payload", type=float, help="true payload, kg (default: the middle of the range)")
    s.add_argument("--duration", type=float, default=3.0, help="s (default 3)")
    s.add_argument("--step", type=float, default=1e-4, help="RK4 base step, s (default 1e-4)")
    s.add_argument("--voltage-limit", type=float, help="supply saturation |u| <= V")
    s.add_argument("--robot-voltage-limit", action="store_true", help="saturate at the robot file's voltage_limit")
    s.add_argument("--current-limit", metavar="A|A1,A2,..|none",
                   help="the drives' armature-current limit, A: one value for every joint or one per joint; "
                        "'none': no limit (default: the robot file's peak_torque / torque_constant or "
                        "current_limit; none for a joint without a rating)")
    s.add_argument("--noise", type=float, help="measurement noise std of q (rad); qd, qdd get 10x, 100x")
    s.add_argument("--delay", action="store_true", help="one-sample computation delay")
    s.add_argument("--sensing", choices=("ideal", "encoder"), default="ideal",
                   help="ideal: q, qd, qdd measured (default); encoder: the quantised angle only, qd and qdd from "
                        "the --observer")
    s.add_argument("--encoder-counts", metavar="N", default="8000",
                   help="encoder counts per revolution (default 8000 = 2,000 lines x 4)")
    s.add_argument("--encoder-side", choices=("motor", "link"), default="motor",
                   help="encoder on the motor shaft (resolution 2 pi / (counts x gear ratio); default) or the link")
    s.add_argument("--observer", choices=("none", "filtered-difference", "kalman", "kalman-disturbance"),
                   help="each joint's estimator of qd, qdd from its angle (default: kalman-disturbance with "
                        "--sensing encoder, none with ideal sensing)")
    s.add_argument("--observer-cutoff", metavar="HZ", help="the filtered-difference low-pass cutoff, Hz (default 300)")
    s.add_argument("--observer-jerk", metavar="STD",
                   help="the Kalman observers' process-noise std on the jerk, rad/s^3 per sample")
    s.add_argument("--current-sensing", action="store_true",
                   help="each drive also measures its armature current; a Kalman observer reads it (with a "
                        "current-bias state for the load)")
    s.add_argument("--current-resolution", metavar="A|A1,A2,..",
                   help="the current sensor's resolution, A, one value or one per joint (default 20/4096 A: a 12-bit "
                        "converter over +-10 A; 0: exact)")
    s.add_argument("--observer-current-bias", metavar="STD",
                   help="the current-bias state's random-walk std per sample, A (default 3e-3)")
    s.add_argument("--start", choices=("rest", "bumpless"), default="rest",
                   help="rest: the law's output from t = 0 as it is (default); bumpless: offset by the voltage that "
                        "held the arm at t = 0 (the drives' currents read once), observers started at rest")
    s.add_argument("--measurement-delay", metavar="S", default="0",
                   help="sensor delay, s: the law at t_k reads the plant at t_k - S (a multiple of --step; default 0)")
    s.add_argument("--perturbation", help="interconnection matrix E: a number, S0..S4 (methods §7.4) or rows")
    s.add_argument("--out", help="write the run folder (timeseries.nc, manifest.json, metrics.json, design.json, "
                                 "decomposition.json) here")
    s.add_argument("--json", action="store_true")
    s.add_argument("--overwrite", action="store_true",
                   help="replace an existing run folder at --out (never a folder of another kind)")
    s.set_defaults(func=owns_out("run", cmd_simulate))


#: Largest accepted --current-limit, A (as the robot files' current_limit).
_MAX_CURRENT_A = 1e5


def parse_current_limit(text: str | None, n: int | None = None):
    """``--current-limit``: None (not given: the robot file's, ``"robot"``), ``"none"`` -> None, one current
    (float) or one per joint (tuple of N floats), each in (0, 1e5] A. ConfigError naming the option."""
    if text is None:
        return "robot"
    t = text.strip()
    if t.lower() == "none":
        return None
    vals = parse_vector(t, "current-limit")
    for v in vals:
        if not (0.0 < v <= _MAX_CURRENT_A):
            raise ConfigError(f"--current-limit: each current must be in (0, {_MAX_CURRENT_A:g}] A, or 'none' "
                              f"(got {text!r})")
    if vals.size == 1:
        return float(vals[0])
    if n is not None and vals.size != n:
        raise ConfigError(f"--current-limit: expected one value or {n}, one per joint (got {vals.size}: {text!r})")
    return tuple(float(v) for v in vals)


#: Scenario fields of the sensing options -> their flags (a scenario's error names the flag).
_SENSING_FLAGS = {"sensing": "--sensing", "encoder_counts": "--encoder-counts", "encoder_side": "--encoder-side",
                  "observer": "--observer", "observer_cutoff": "--observer-cutoff",
                  "observer_jerk": "--observer-jerk", "measurement_delay": "--measurement-delay", "start": "--start",
                  "current_sensing": "--current-sensing", "current_resolution": "--current-resolution",
                  "observer_current_bias": "--observer-current-bias",
                  "noise_qd": "--noise", "noise_qdd": "--noise"}


def _number(text, flag_name: str, kind=float):
    """A number option given as text: ConfigError naming the flag if it is not one."""
    if text is None:
        return None
    try:
        v = kind(text)
    except (TypeError, ValueError):
        raise ConfigError(f"{flag_name}: expected {'an integer' if kind is int else 'a number'} (got {text!r})") \
            from None
    if kind is float and not math.isfinite(v):
        raise ConfigError(f"{flag_name}: must be finite (got {text!r})")
    return v


def sensing_options(args) -> dict:
    """The scenario fields of the sensing flags (``--sensing`` .. ``--measurement-delay``)."""
    return {"sensing": args.sensing, "encoder_counts": _number(args.encoder_counts, "--encoder-counts", int),
            "encoder_side": args.encoder_side, "observer": args.observer,
            "observer_cutoff": _number(args.observer_cutoff, "--observer-cutoff"),
            "observer_jerk": _number(args.observer_jerk, "--observer-jerk"),
            "measurement_delay": _number(args.measurement_delay, "--measurement-delay"), "start": args.start,
            "current_sensing": bool(args.current_sensing),
            "current_resolution": _numbers(args.current_resolution, "--current-resolution"),
            "observer_current_bias": _number(args.observer_current_bias, "--observer-current-bias")}


def _numbers(text, flag_name: str):
    """One number or a comma-separated list of them (one per joint), given as text; ConfigError naming the flag."""
    if text is None:
        return None
    vals = tuple(_number(t.strip(), flag_name) for t in str(text).split(","))
    return vals[0] if len(vals) == 1 else vals


def build_scenario(**fields):
    """``Scenario(**fields)``; a sensing field's error names its flag."""
    from manipctl.simulation import Scenario

    try:
        return Scenario(**fields)
    except ScenarioFieldError as exc:
        if exc.field in _SENSING_FLAGS:
            raise ConfigError(f"{_SENSING_FLAGS[exc.field]}: {exc.rule}") from None
        raise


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



def _simulate_design_given(args) -> set[str]:
    """The design options given on the command line; the others get their usual defaults."""
    given = set()
    for dest in _SIM_DESIGN_DESTS:
        if getattr(args, dest) is UNSET:
            setattr(args, dest, args._design_defaults[dest])
        else:
            given.add(dest)
    return given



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
               "layer_period": "layer_period_s", "q_scale": "q_scale"}
        for dest in opt_given:
            k = key.get(dest, dest)
            if wanted.get(k) != saved_opts.get(k):  # an option left at its default is not in to_dict
                raise ConfigError(f"--design: {flag(dest)} {wanted.get(k)!r} differs from the saved design's "
                                  f"{saved_opts.get(k)!r} ({where}); drop the option or design anew")
    for dest in sorted(given & set(_SIM_BUILD_DESTS)):
        value = payload_range(args, robot) if dest == "payload_range" else getattr(args, dest)
        rec = (saved.build or {}).get(dest, UNSET)
        if dest == "payload_range" and isinstance(rec, list):
            rec = tuple(rec)
        if rec is UNSET:
            raise ConfigError(f"--design: {flag(dest)} cannot be checked against {where} (not recorded); "
                              "drop the option or design anew")
        if rec != value:
            raise ConfigError(f"--design: {flag(dest)} {value!r} differs from the saved design's {rec!r} "
                              f"({where}); drop the option or design anew")
    decomposition = None
    if saved.decomposition_path is not None and args.out is not None:
        from manipctl.results.store import load_decomposition

        decomposition = load_decomposition(saved.decomposition_path)
    return d, decomposition, saved.build



def _current_limit_out(result) -> list:
    """The run's drive current limits per joint, A (None: none)."""
    import json

    attr = result._attr("drive_currents")
    return list((json.loads(attr) if isinstance(attr, str) else attr)["current_limit"])


def cmd_simulate(args) -> int:
    from pathlib import Path

    from manipctl.results.flags import physical_flags
    from manipctl.results.metrics import compute_metrics
    from manipctl.results.store import write_run
    from manipctl.simulation import Scenario, simulate

    given = _simulate_design_given(args)
    parse_current_limit(args.current_limit)  # its form, before anything is computed
    sensing = sensing_options(args)
    noise0 = 0.0 if args.noise is None else args.noise
    observed = sensing["observer"] not in (None, "none") or sensing["sensing"] == "encoder"
    build_scenario(duration=args.duration, step=args.step, noise_q=noise0, **sensing)  # bad values: before designing
    if args.design is None and args.controller is not None:
        from manipctl.description import load_robot

        parse_current_limit(args.current_limit, load_robot(args.robot).n)  # and its length, before designing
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
        pr = payload_range(args, robot)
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
    # with an observer only the angle is measured: --noise is the angle's
    nqd, nqdd = (0.0, 0.0) if observed else (10 * noise, 100 * noise)
    scenario = build_scenario(payload=payload, duration=args.duration, step=args.step,
                              control_period=control_period, coordinator_period=coordinator_period,
                              voltage_limit=vlim, noise_q=noise, noise_qd=nqd, noise_qdd=nqdd,
                              delay=args.delay, perturbation=parse_perturbation(args.perturbation, n), seed=args.seed,
                              current_limit=parse_current_limit(args.current_limit, n), **sensing)
    result = simulate(model, design, scenario, design.trajectory)
    metrics = compute_metrics(result)
    out = {
        "status": result.status, "message": result.message, "diverged_at": result.diverged_at,
        "robot": model.robot.name, "controller": design.controller, "payload": payload,
        "joints": metrics["joints"], "max_abs_error": metrics["max_e_q"], "rms_error": metrics["rms_e_q"],
        "max_abs_voltage": metrics["max_u"], "peak_current": metrics["peak_current"],
        "peak_torque": metrics["peak_torque"], "current_limit": _current_limit_out(result),
        "current_limit_exceeded": metrics["current_limit_exceeded"], "metrics": metrics,
        "certificate_holds": design.certificate.holds, "eta": design.certificate.eta,
        "design_hash": design.content_hash(),
    }
    flags = physical_flags(model, design, result, metrics, payload)
    out.update(flags)
    if len(result.time) > 1:
        from manipctl.results.effort import effort_metrics

        out["effort"] = effort_metrics(result, design)  # u = u_ff + u_linear + u_robust per joint
    if args.out is not None:
        folder = write_run(result, Path(args.out), design=design, decomposition=decomposition, build=build,
                           flags=flags)
        out["run_folder"] = str(folder)
    if args.json:
        from manipctl.serialization import plain

        print_json(plain(out, nonfinite="null", str_keys=False))
    else:
        con = console()
        con.print(f"{out['robot']} / {out['controller']} at {payload} kg: status {result.status}"
                  + (f" ({result.message})" if result.message else ""))
        from rich.table import Table

        t = Table(title="per-joint metrics")
        for col in ("joint", "max |e_q| [mrad]", "rms e_q [mrad]", "final e_q [mrad]", "max |u| [V]",
                    "TV(u) [V/s]", "saturated", "peak |i_a| [A]", "current limit [A]"):
            t.add_column(col)
        for i, j in enumerate(metrics["joints"]):
            def mr(key, scale=1e3):
                v = metrics[key][i]
                return "-" if v is None else f"{v * scale:.4g}"
            lim = out["current_limit"][i]
            t.add_row(j, mr("max_e_q"), mr("rms_e_q"), mr("final_e_q"), mr("max_u", 1), mr("tv_u_per_s", 1),
                      mr("frac_saturated", 1), mr("peak_current", 1), "none" if lim is None else f"{lim:.4g}")
        con.print(t)
        if metrics["current_limit_exceeded"]:
            con.print("current limit reached: some drive's current was at its limit (or above its rating)")
        if "run_folder" in out:
            con.print(f"run folder: {out['run_folder']}")
    return EXIT_ANSWER_NO if result.status != "ok" else EXIT_OK
