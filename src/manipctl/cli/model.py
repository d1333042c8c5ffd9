"""The robot model's commands: ``manipctl robots``, ``describe`` and ``dynamics`` (parse, call
:mod:`manipctl.description` and :mod:`manipctl.dynamics.integrated`, print)."""

from __future__ import annotations

import math

import numpy as np

from manipctl.cli.common import (
    EXIT_ANSWER_NO,
    EXIT_OK,
    checked,
    console,
    parse_vector,
    print_json,
    strict_json,
)
from manipctl.errors import ConfigError
from manipctl.limits import MAX_PAYLOAD_KG


def add_model_parsers(sub) -> None:
    """Register ``robots``, ``describe`` and ``dynamics`` on the ``manipctl`` sub-parsers."""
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


def cmd_robots(args) -> int:
    from manipctl.description import list_robots

    entries = list_robots()
    if args.json:
        print_json([{"name": e.name, "n_joints": e.n_joints, "description": e.description,
                      "path": str(e.path)} for e in entries])
        return EXIT_OK
    from rich.table import Table

    t = Table(title="manipctl robot catalog")
    for col in ("name", "joints", "description"):
        t.add_column(col)
    for e in entries:
        t.add_row(e.name, str(e.n_joints), e.description)
    console().print(t)
    return EXIT_OK


def cmd_describe(args) -> int:
    from manipctl.description import load_robot
    from manipctl.dynamics.integrated import build_model

    model = build_model(load_robot(args.robot))
    d = model.describe()
    if args.json:
        print_json(d)
        return EXIT_OK
    from rich.table import Table

    con = console()
    con.print(f"[bold]{d['name']}[/bold]: {d['description']}")
    con.print(f"source: {d['source']}")
    con.print(f"gravity {d['gravity']} m/s^2; payload {d['payload']['mass_range']} kg at "
              f"{d['payload']['com']} m (frame {d['n_joints']})")
    frames = "dh" not in d["joints"][0]  # joint placements (URDF form)
    t = Table(title="links (joint placements, link inertials in the joint frames; SI)" if frames
              else "links (standard D-H; SI)")
    geo_cols = ("origin xyz", "axis") if frames else ("a", "alpha", "d", "offset")
    for col in ("joint", *geo_cols, "q limits", "mass", "com", "I_xx,I_yy,I_zz"):
        t.add_column(col)
    for j in d["joints"]:
        I = np.array(j["link"]["inertia"])
        geo = ([", ".join(f"{v:.4g}" for v in j["origin"]["xyz"]), ", ".join(f"{v:.4g}" for v in j["axis"])]
               if frames else [f"{j['dh'][k]:.4g}" for k in ("a", "alpha", "d", "offset")])
        t.add_row(j["name"], *geo, "[{:.3g}, {:.3g}]".format(*j["limits"]["q"]),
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
        print_json(out)
        return EXIT_OK if not bad else EXIT_ANSWER_NO
    con = console()
    con.print(f"{robot.name} at q = {q.tolist()}, qd = {qd.tolist()}, qdd = {qdd.tolist()}, payload {payload} kg")
    con.print("mass matrix M(q) [kg m^2]:\n" + np.array2string(M, precision=5))
    con.print(f"coriolis [N m]: {np.array2string(cor, precision=5)}")
    con.print(f"gravity  [N m]: {np.array2string(grav, precision=5)}")
    con.print(f"tau = M qdd + coriolis + gravity [N m]: {np.array2string(tau, precision=5)}")
    return EXIT_OK
