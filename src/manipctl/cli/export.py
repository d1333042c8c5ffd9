"""``manipctl export``: a saved design's laws as C for the drives (docs/export.md)."""

from __future__ import annotations

from manipctl.cli.common import EXIT_BAD_INPUT, EXIT_OK, console, owns_out, print_json


def add_export_parser(sub) -> None:
    """Register ``export`` on the ``manipctl`` sub-parsers."""
    s = sub.add_parser("export", help="export a saved design's control laws as C99 code for the joints' drives")
    s.add_argument("source", metavar="RUN_DIR|design.json",
                   help="a run folder written with --out (its scenario fixes the grid), or a design.json (the "
                        "design's own periods over its trajectory, the robot file's supply limit)")
    s.add_argument("--target", choices=("c",), required=True, help="the language: c (C99)")
    s.add_argument("--out", required=True, help="the export folder to write (a new folder, or an export folder "
                                                "with --overwrite)")
    s.add_argument("--precision", choices=("double", "float"), default="double",
                   help="scalar type of the generated code (default double: the simulator's bits)")
    s.add_argument("--robot", help="the robot file the design was saved for, when it is not the catalog's")
    s.add_argument("--duration", type=float, help="seconds of the schedules (default: the run's, or the "
                                                  "design's trajectory)")
    s.add_argument("--check", action="store_true",
                   help="compile every file with the system C compiler and the strict flags (exit 2 if there is "
                        "no compiler; the files are written either way)")
    s.add_argument("--overwrite", action="store_true", help="replace an existing export folder")
    s.add_argument("--json", action="store_true")
    s.set_defaults(func=owns_out("export", cmd_export))


def cmd_export(args) -> int:
    import sys

    from manipctl.export import exported_laws, write_export
    from manipctl.export.build import NoCompilerError, check_export
    from manipctl.export.source import export_source
    from manipctl.export.writer import STRICT_FLAGS, sources

    src = export_source(args.source, robot=args.robot, duration=args.duration)
    laws = exported_laws(src.model, src.design, src.scenario, src.design.trajectory)
    folder = write_export(laws, args.out, args.precision, overwrite=args.overwrite)
    out = {"folder": str(folder), "controller": laws.controller, "robot": laws.robot_name,
           "design_hash": laws.design_hash, "precision": args.precision, "grid_from": src.origin,
           "control_period_s": laws.control_period, "coordinator_period_s": laws.coordinator_period or None,
           "n_samples": laws.n_samples, "files": sorted(p.name for p in folder.iterdir()),
           "sources": sources(laws), "checked": None}
    code = EXIT_OK
    if args.check:
        try:
            cc = check_export(folder)
            out["checked"] = {"compiler": " ".join(cc), "flags": " ".join(("-O2", *STRICT_FLAGS)), "ok": True}
        except NoCompilerError as exc:
            sys.stderr.write(f"error: --check: {exc}; the files were written to {folder}\n")
            out["checked"] = {"ok": False, "error": str(exc)}
            code = EXIT_BAD_INPUT
    if args.json:
        print_json(out)
    else:
        con = console()
        con.print(f"{laws.robot_name} / {laws.controller}: {len(out['sources'])} C sources for "
                  f"{laws.n} joints{' and the coordinator' if laws.hierarchical else ''} in {folder} "
                  f"({args.precision}; T = {laws.control_period:g} s, {laws.n_samples} samples, grid from the "
                  f"{src.origin})")
        if out["checked"] and out["checked"].get("ok"):
            con.print(f"compiled warning-free: {out['checked']['compiler']} {out['checked']['flags']}")
    return code
