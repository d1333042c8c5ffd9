"""The design stage's commands: ``manipctl design``, ``eta-table``, ``certify`` and ``check-certificate``.

Parse, call :mod:`manipctl.design` (:mod:`manipctl.design.certify` for the certificates), print, save.
No numerics here.
"""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

import numpy as np

from manipctl.cli.common import (
    EXIT_ANSWER_NO,
    EXIT_OK,
    add_design_options,
    build_design,
    checked,
    console,
    fmt,
    options_from_args,
    owns_out,
    parse_vector,
    payload_range,
    print_json,
)
from manipctl.errors import ConfigError

CERTIFICATE_FILE = "certificate.json"
DESIGN_FILE = "design.json"
ENVELOPE_FIGURE = "envelope.png"


def add_design_parser(sub) -> None:
    """Register ``design`` on the ``manipctl`` sub-parsers."""
    s = sub.add_parser("design", help="decompose, bound and design a controller with its certificate")
    s.add_argument("robot")
    add_design_options(s)
    s.add_argument("--search", action="store_true",
                   help="search omega_c, poles, beta and Q_i for a certificate that holds (or the best margin)")
    s.add_argument("--json", action="store_true")
    s.set_defaults(func=checked(cmd_design))


def add_eta_table_parser(sub) -> None:
    """Register ``eta-table`` on the ``manipctl`` sub-parsers."""
    s = sub.add_parser("eta-table", help="the analogues of the thesis's Tables 5-1 and 5-2 (eta per eps set, per Q)")
    s.add_argument("robot")
    add_design_options(s)
    s.add_argument("--json", action="store_true")
    s.set_defaults(func=checked(cmd_eta_table))


def add_certify_parsers(sub) -> None:
    """Register ``certify`` and ``check-certificate`` on the ``manipctl`` sub-parsers."""
    from manipctl.design.certify import LMI_FORMS, TUBE_FEEDBACK_VOLTAGE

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
    s.add_argument("--lmi-form", choices=LMI_FORMS, default="region",
                   help="region: enclose model B over boxes of the region (default); tube: the error dynamics "
                        "along the desired motion, mean-value form (sampled or interval bounds; docs/certificates.md §8)")
    s.add_argument("--tube-feedback-voltage", type=float, default=TUBE_FEEDBACK_VOLTAGE,
                   help="tube form, sampled bounds: feedback voltage range (V) its Jacobian samples assume "
                        f"(default {TUBE_FEEDBACK_VOLTAGE:g})")
    s.add_argument("--tube-segments", type=int, default=None,
                   help="tube form: time segments of the move, one LMI box each (default 16 with sampled bounds, "
                        "64 with interval bounds)")
    s.add_argument("--sector", choices=("cube", "layer"), default=None,
                   help="robust laws: cover the sector gain at every vertex of [0, 1]^N (cube) or prove the "
                        "certified set inside the boundary layer, where the term is -g s (layer); default "
                        "layer with --lmi-form tube, cube otherwise")
    s.add_argument("--continuous-time", action="store_true",
                   help="certify the continuous-time loop (the zero-order hold of the digital controller is "
                        "not covered; control_period 0 in the answer)")
    s.add_argument("--objective", choices=("worst", "eta"), default=None,
                   help="what the SDP minimises: eta, the certified angle radii with every extent inside "
                        "(default with --lmi-form tube); worst, the largest normalised extent (default otherwise)")
    s.add_argument("--structures", choices=("auto", "block,full", "block"), default="auto",
                   help="LMI structures solved: the block-diagonal P (decentralized; it decides the verdict) "
                        "and, as a separate weaker result, a full P; auto (default): the full P only when the "
                        "block P fails (where the block P holds, so does the full one); block,full: both; "
                        "block: the block P only (on puma3's sampled tube a full-P SDP costs about six block ones)")
    s.add_argument("--workers", type=int, default=None,
                   help="worker processes that solve the SDPs (one per decay rate and LMI structure) side by "
                        "side (default: every available core; 1: in this process; the certificate is the same)")
    s.add_argument("--json", action="store_true")
    s.add_argument("--out", help="write certificate.json and design.json (and the envelope) into this new folder")
    s.add_argument("--overwrite", action="store_true", help="replace an existing certificate folder")
    s.set_defaults(func=owns_out("certificate", cmd_certify))

    s = sub.add_parser("check-certificate", help="re-verify a saved certificate without the SDP solver")
    s.add_argument("folder", help="a folder written by `manipctl certify --out` (or its certificate.json)")
    s.add_argument("--json", action="store_true")
    s.set_defaults(func=cmd_check_certificate)


def print_design_report(bundle) -> None:
    from rich.table import Table

    d, dec = bundle.design, bundle.decomposition
    con = console()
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
        t.add_row(s.name, fmt(s.b_min), fmt(s.b_max), fmt(float(cs.delta_bar[i]), 3), fmt(float(hs[i])),
                  ", ".join(fmt(float(k)) for k in s.K),
                  ", ".join(fmt(float(p.real), 3) for p in s.closed_loop_poles), fmt(s.PB_norm),
                  fmt(s.eps), fmt(s.rho1))
    con.print(t)
    if c.test_matrix is not None:
        con.print(f"test matrix {c.name}:\n" + np.array2string(np.asarray(c.test_matrix), precision=4))
        con.print(f"lambda_min({c.name}) = {fmt(c.test_matrix_min_eig)}")
    if c.input_gain_kappa is not None:
        con.print(f"input-gain uncertainty kappa = {fmt(c.input_gain_kappa)} (must be < 1)")
    if c.holds is None:
        con.print(f"certificate: none ({d.controller} is a baseline without a robust certificate)")
    else:
        verdict = "[green]HOLDS[/green]" if c.holds else "[red]DOES NOT HOLD[/red]"
        con.print(f"certificate: {verdict}; eta = {fmt(c.eta)} (scaled coordinates; bounds every position "
                  f"error), eta in original units = {fmt(c.eta_original)}")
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
        print_json(out)
    else:
        if search is not None:
            from rich.table import Table

            t = Table(title=f"automatic search: {len(search.tried)} candidates (omega_c, poles, beta, Q_i)")
            for col in ("how", "omega_c", "poles", "beta", "q", "lambda_min(W)", "margin", "holds", "eta"):
                t.add_column(col)
            for r in search.tried:
                if "error" in r:
                    t.add_row(r["how"], fmt(r["error_scaling"]), str(r["poles"]), "-", "-", "-", "-", "error", r["error"])
                    continue
                t.add_row(r["how"], fmt(r["error_scaling"]), ",".join(fmt(p, 3) for p in r["poles"]),
                          ",".join(fmt(b, 3) for b in r["beta"]), ",".join(fmt(q, 3) for q in r["q_scale"]),
                          fmt(r["test_matrix_min_eig"]), fmt(r["normalised_margin"]), str(r["holds"]), fmt(r["eta"]))
            console().print(t)
            console().print("best candidate:" + (" certificate holds" if search.holds else " no candidate holds"))
        print_design_report(bundle)
    return EXIT_ANSWER_NO if d.certificate.holds is False else EXIT_OK


#: Controllers without a robust certificate (no eta to tabulate).
_NO_CERTIFICATE = ("linear", "pd", "matched-linear", "pd-gravity", "computed-torque")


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
        from manipctl.serialization import plain

        print_json(plain({"robot": dec.robot_name, "controller": base.controller, "bounds": base.bounds,
                          "table_5_1": rows_eps, "table_5_2": rows_q}, nonfinite="null", str_keys=False))
        return EXIT_OK
    from rich.table import Table

    con = console()
    t = Table(title=f"Table 5-1 analogue: eta of {base.controller} for each eps set ({dec.robot_name}, "
                    f"{base.bounds} bounds)")
    for col in ("eps", "eta", "lambda_min(W)", "holds"):
        t.add_column(col)
    for r in rows_eps:
        t.add_row(", ".join(str(e) for e in r["eps"]), fmt(r["eta"]), fmt(r["test_matrix_min_eig"]), str(r["holds"]))
    con.print(t)
    t = Table(title="Table 5-2 analogue: eta for Q_i = q I_3")
    for col in ("q", "eta", "lambda_min(W)", "holds"):
        t.add_column(col)
    for r in rows_q:
        t.add_row(fmt(r["q"]), fmt(r["eta"]), fmt(r["test_matrix_min_eig"]), str(r["holds"]))
    con.print(t)
    return EXIT_OK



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


def _fmt_float(v, digits=4):
    """A certificate's number as text: ``digits`` significant digits, "-" for None, +-inf past the finite."""
    if v is None:
        return "-"
    v = float(v)
    return f"{v:.{digits}g}" if math.isfinite(v) else ("inf" if v > 0 else "-inf")


def cmd_certify(args) -> int:
    from manipctl.description import load_robot
    from manipctl.design.certify import certify, gear_envelope, payload_envelope
    from manipctl.design.sdp_pool import check_workers

    out = None if args.out is None else Path(args.out)  # checked (and locked) by owns_out before this
    robot = load_robot(args.robot)
    opts = options_from_args(args, robot.n)
    pr = payload_range(args, robot)
    if args.samples < 100:
        raise ConfigError(f"--samples: must be >= 100 (got {args.samples})")
    kw = dict(certificate=args.certificate, bounds_method=args.bounds_method, samples=args.samples,
              seed=args.seed, region=args.region, continuous_time=args.continuous_time, form=args.lmi_form,
              tube_feedback_voltage=args.tube_feedback_voltage, tube_segments=args.tube_segments,
              sector=args.sector, workers=check_workers(args.workers), objective=args.objective,
              structures=tuple(args.structures.split(",")))
    if args.region_margins is not None:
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
        from manipctl.serialization import plain

        text = json.dumps(plain(saved, nonfinite="null", str_keys=False), indent=1, sort_keys=True, allow_nan=False)
        files = {CERTIFICATE_FILE: (text + "\n").encode(),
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
    return EXIT_OK if rep.holds else EXIT_ANSWER_NO


def _print_report(rep, answer) -> None:
    con = console()
    label = "proven" if rep.bounds_rigorous else "estimate"
    verdict = "HOLDS" if rep.holds else "DOES NOT HOLD"
    period = (f"control period {rep.control_period * 1e3:.4g} ms" if rep.control_period > 0
              else "continuous time (the hold is not covered)")
    con.print(f"{rep.robot} / {rep.controller}: {rep.certificate} certificate over payload "
              f"{list(rep.payload_range)} kg, bounds {rep.bounds_method} ({label}), {period}: {verdict}")
    if rep.failure:
        con.print(f"  fails: {rep.failure}")
    if rep.decay_rate is not None:
        con.print(f"  decay rate {_fmt_float(rep.decay_rate)} 1/s; reaching time {_fmt_float(rep.reach_time_s)} s")
    if rep.eta is not None:
        con.print("  eta (rad): " + ", ".join(_fmt_float(v) for v in rep.eta))
        con.print("  eta velocity (rad/s): " + ", ".join(_fmt_float(v) for v in rep.eta_velocity))
        con.print("  eta acceleration (rad/s^2): " + ", ".join(_fmt_float(v) for v in rep.eta_acceleration))
    if rep.u_bound is not None:
        con.print("  |u| bound (V): " + ", ".join(_fmt_float(v) for v in rep.u_bound))
    con.print(f"  certified ball inside the region: {rep.region_contains_ball}")
    for note in rep.notes:
        con.print(f"  - {note}")
    env = rep.envelope
    if env is not None:
        if env["kind"] == "payload":
            con.print(f"  payload envelope: [{_fmt_float(env['lo'])}, {_fmt_float(env['hi'])}] kg (searched "
                      f"{env['searched']})")
        else:
            con.print(f"  gear envelope: smallest uniform gear scale {_fmt_float(env['scale'])} (searched {env['searched']})")
        for r in env["rows"]:
            con.print(f"    {_fmt_float(r['value'])}: {'holds' if r['holds'] else 'does not hold'}"
                      + (f" ({r['failure']})" if r["failure"] else ""))
    if "out" in answer:
        con.print(f"certificate folder: {answer['out']}")


def _check_digests(folder: Path) -> str:
    """'verified' when ``folder`` is a certificate folder whose manifest's SHA-256 digests match every file,
    'mismatch: <which file and why>' when one does not, 'none' for a certificate file outside such a folder."""
    from manipctl.results.folders import MANIFEST, folder_kind, read_manifest, verify_files

    if not (folder / MANIFEST).is_file():
        return "none"
    manifest = read_manifest(folder)
    if manifest is None:
        return f"mismatch: {folder / MANIFEST}: unreadable"
    if folder_kind(folder) != "certificate":
        return "none"
    try:
        verify_files(folder, manifest)
    except ConfigError as exc:
        return f"mismatch: {exc}"
    return "verified" if manifest.get("sha256") else "none"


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
    digests = _check_digests(folder)  # a file changed after it was written: reported, not loaded as is
    if (folder / DESIGN_FILE).is_file() and not digests.startswith("mismatch"):
        from manipctl.results.store import load_design

        design = load_design(folder / DESIGN_FILE)
    ok, problems, margin = check_saved_certificate(saved, design=design)
    if digests.startswith("mismatch"):
        ok = False
        problems = [f"folder: {digests[len('mismatch: '):]}", *problems]
    if args.json:
        sys.stdout.write(json.dumps({"ok": ok, "problems": problems, "min_margin": margin,
                                     "digests": digests.split(":")[0], "file": str(file)},
                                    indent=2, allow_nan=False) + "\n")
    else:
        print(f"{file}: {'certificate verified' if ok else 'CERTIFICATE DOES NOT HOLD'} (smallest margin "
              f"{_fmt_float(margin)})")
        for p in problems:
            print(f"  - {p}")
    return EXIT_OK if ok else EXIT_ANSWER_NO
