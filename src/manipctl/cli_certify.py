"""``manipctl certify`` and ``manipctl check-certificate``: parse, call :mod:`manipctl.design.certify`,
print, save. No numerics here."""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

from manipctl.errors import ConfigError

EXIT_OK, EXIT_NO, EXIT_BAD = 0, 1, 2
CERTIFICATE_FILE = "certificate.json"
DESIGN_FILE = "design.json"
ENVELOPE_FIGURE = "envelope.png"


def add_certify_parsers(sub) -> None:
    """Register ``certify`` and ``check-certificate`` on the ``manipctl`` sub-parsers."""
    from manipctl.cli import add_design_options, owns_out

    s = sub.add_parser("certify", help="certify a design: proven bounds, LMI Lyapunov certificate of the "
                                       "digital controller, envelopes")
    s.add_argument("robot", help="catalog name or path to a robot YAML file")
    add_design_options(s)
    s.add_argument("--certificate", choices=("lmi", "thesis"), default="lmi",
                   help="lmi: decentralized (block-diagonal) Lyapunov certificate by SDP, sampled-data "
                        "(default); thesis: the design's scalar test matrix, continuous-time")
    s.add_argument("--bounds-method", choices=("interval", "sampled"), default="interval",
                   help="interval: proven enclosures (default); sampled: an estimate")
    s.add_argument("--envelope", choices=("payload", "gear"),
                   help="payload: largest certified payload range [LO, hi]; gear: smallest uniform gear scale")
    s.add_argument("--region-margins", help="error margins Q,QD,QDD (rad, rad/s, rad/s^2) of the certificate's "
                                            "region around the desired motion (default 0.1,0.5,10)")
    s.add_argument("--continuous-time", action="store_true",
                   help="certify the continuous-time loop (the zero-order hold of the digital controller is "
                        "not covered; control_period 0 in the answer)")
    s.add_argument("--json", action="store_true")
    s.add_argument("--out", help="write certificate.json and design.json (and the envelope) into this new folder")
    s.add_argument("--overwrite", action="store_true", help="replace an existing certificate folder")
    s.set_defaults(func=owns_out("certificate", cmd_certify))

    s = sub.add_parser("check-certificate", help="re-verify a saved certificate without the SDP solver")
    s.add_argument("folder", help="a folder written by `manipctl certify --out` (or its certificate.json)")
    s.add_argument("--json", action="store_true")
    s.set_defaults(func=cmd_check_certificate)


def _write_folder(out: Path, files: dict) -> None:
    """Write ``files`` {name: bytes | callable(path)} as the certificate folder ``out``, one unit
    (:func:`manipctl.results.folders.write_folder`: temporary sibling, digests in manifest.json, swapped
    into place; the old folder, if any, is removed only after the new one is complete)."""
    from manipctl import __version__
    from manipctl.results.folders import write_folder

    def build(tmp: Path) -> dict:
        for name, content in files.items():
            path = tmp / name
            if callable(content):
                content(path)
            else:
                path.write_bytes(content)
        return {"package": "manipctl", "version": __version__, "files": sorted(files)}

    write_folder(out, "certificate", build, overwrite=True)


def _design_json(design, robot, build: dict) -> bytes:
    """``design.json`` in the run folders' format, so that ``simulate ROBOT --design DIR`` runs exactly the
    certified controller."""
    from manipctl import serialization as ser
    from manipctl.results.store import design_file_data

    return ser.dumps(design_file_data(design, robot, build)).encode()


def _fmt(v, digits=4):
    if v is None:
        return "-"
    v = float(v)
    return f"{v:.{digits}g}" if math.isfinite(v) else ("inf" if v > 0 else "-inf")


def cmd_certify(args) -> int:
    from manipctl.cli import _payload_range, options_from_args
    from manipctl.description import load_robot
    from manipctl.design.certify import certify, gear_envelope, payload_envelope

    out = None if args.out is None else Path(args.out)  # checked (and locked) by cli.owns_out before this
    robot = load_robot(args.robot)
    opts = options_from_args(args, robot.n)
    pr = _payload_range(args, robot)
    if args.samples < 100:
        raise ConfigError(f"--samples: must be >= 100 (got {args.samples})")
    kw = dict(certificate=args.certificate, bounds_method=args.bounds_method, samples=args.samples,
              seed=args.seed, region=args.region, continuous_time=args.continuous_time)
    if args.region_margins is not None:
        from manipctl.cli import parse_vector

        m = parse_vector(args.region_margins, "region-margins", 3)
        if not all(v > 0 for v in m):
            raise ConfigError(f"--region-margins: three values > 0 (got {args.region_margins!r})")
        kw["margins"] = tuple(float(v) for v in m)
    rep = certify(robot, opts, payload_range=pr, **kw)
    envelope = None
    if args.envelope == "payload":
        lo, hi = pr if pr is not None else robot.payload.mass_range
        envelope = payload_envelope(robot, opts, lo=lo, hi=hi, **kw)
    elif args.envelope == "gear":
        envelope = gear_envelope(robot, opts, payload_range=pr, **kw)
    if envelope is not None:
        from dataclasses import replace

        rep = replace(rep, envelope=envelope)
    answer = rep.to_dict()
    if out is not None:
        saved = answer | {"detail": rep.detail, "robot_description": robot.name,
                          "design_options": rep.design.options.to_dict(),
                          "enclosure": None if rep.enclosure is None else rep.enclosure.to_dict(),
                          "decomposition": None if rep.decomposition is None else rep.decomposition.to_dict()}
        from manipctl.design.types import _jsonable

        files = {CERTIFICATE_FILE: (json.dumps(_jsonable(saved), indent=1, sort_keys=True, allow_nan=False)
                                    + "\n").encode(),
                 DESIGN_FILE: _design_json(rep.design, robot, {"command": "certify", "samples": args.samples,
                                                               "seed": args.seed, "region": args.region})}
        if envelope is not None:
            from manipctl.report.certificate_plots import envelope_figure

            files[ENVELOPE_FIGURE] = lambda p: envelope_figure(envelope, p, title=f"{robot.name} / {rep.controller}")
        _write_folder(out, files)
        answer["out"] = str(out)
    if args.json:
        sys.stdout.write(json.dumps(answer, indent=2, allow_nan=False) + "\n")
    else:
        _print_report(rep, answer)
    return EXIT_OK if rep.holds else EXIT_NO


def _print_report(rep, answer) -> None:
    from manipctl.cli import _console

    con = _console()
    label = "proven" if rep.bounds_rigorous else "estimate"
    verdict = "HOLDS" if rep.holds else "DOES NOT HOLD"
    period = (f"control period {rep.control_period * 1e3:.4g} ms" if rep.control_period > 0
              else "continuous time (the hold is not covered)")
    con.print(f"{rep.robot} / {rep.controller}: {rep.certificate} certificate over payload "
              f"{list(rep.payload_range)} kg, bounds {rep.bounds_method} ({label}), {period}: {verdict}")
    if rep.failure:
        con.print(f"  fails: {rep.failure}")
    if rep.decay_rate is not None:
        con.print(f"  decay rate {_fmt(rep.decay_rate)} 1/s; reaching time {_fmt(rep.reach_time_s)} s")
    if rep.eta is not None:
        con.print("  eta (rad): " + ", ".join(_fmt(v) for v in rep.eta))
        con.print("  eta velocity (rad/s): " + ", ".join(_fmt(v) for v in rep.eta_velocity))
        con.print("  eta acceleration (rad/s^2): " + ", ".join(_fmt(v) for v in rep.eta_acceleration))
    if rep.u_bound is not None:
        con.print("  |u| bound (V): " + ", ".join(_fmt(v) for v in rep.u_bound))
    con.print(f"  certified ball inside the region: {rep.region_contains_ball}")
    for note in rep.notes:
        con.print(f"  - {note}")
    env = rep.envelope
    if env is not None:
        if env["kind"] == "payload":
            con.print(f"  payload envelope: [{_fmt(env['lo'])}, {_fmt(env['hi'])}] kg (searched "
                      f"{env['searched']})")
        else:
            con.print(f"  gear envelope: smallest uniform gear scale {_fmt(env['scale'])} (searched {env['searched']})")
        for r in env["rows"]:
            con.print(f"    {_fmt(r['value'])}: {'holds' if r['holds'] else 'does not hold'}"
                      + (f" ({r['failure']})" if r["failure"] else ""))
    if "out" in answer:
        con.print(f"certificate folder: {answer['out']}")


def cmd_check_certificate(args) -> int:
    from manipctl.design.certify_check import check_saved_certificate

    path = Path(args.folder)
    file = path / CERTIFICATE_FILE if path.is_dir() else path
    if not file.is_file():
        raise ConfigError(f"{args.folder}: no {CERTIFICATE_FILE} there")
    try:
        saved = json.loads(file.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ConfigError(f"{file}: not a readable certificate ({exc})") from None
    design = None
    folder = file.parent
    if (folder / DESIGN_FILE).is_file():
        from manipctl.results.store import load_design

        design = load_design(folder / DESIGN_FILE)
    ok, problems, margin = check_saved_certificate(saved, design=design)
    if args.json:
        sys.stdout.write(json.dumps({"ok": ok, "problems": problems, "min_margin": margin,
                                     "file": str(file)}, indent=2, allow_nan=False) + "\n")
    else:
        print(f"{file}: {'certificate verified' if ok else 'CERTIFICATE DOES NOT HOLD'} (smallest margin "
              f"{_fmt(margin)})")
        for p in problems:
            print(f"  - {p}")
    return EXIT_OK if ok else EXIT_NO
