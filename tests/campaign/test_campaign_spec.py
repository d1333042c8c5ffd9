"""Campaign files: the issue's form parses as documented; every class of bad input is a ConfigError naming
its field (exit 2 on the command line, one line per problem, no traceback)."""

from __future__ import annotations

from pathlib import Path

import campaign_support as S
import pytest
import yaml

from manipctl import cli
from manipctl.errors import ConfigError
from manipctl.campaigns.spec import load_campaign, parse_campaign_text

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "campaign_puma3.yaml"


def test_example_file_of_the_issue_parses():
    c = load_campaign(EXAMPLE)
    assert c.robot.name == "puma3"
    assert [d.name for d in c.designs] == ["local", "linear"]
    local = c.designs[0].design_options()
    assert (local.controller, local.bounds, local.error_scaling, local.boundary_layer) == \
        ("local", "ratio", 100.0, "sampled")
    # the design's sample period follows the simulation's control period
    assert local.control_period_s == 0.001 and c.designs[1].design_options().control_period_s == 0.001
    assert c.designs[0].samples == 20000  # design_samples default
    assert c.n_scenarios == 10000 and c.n_rows == 20000
    assert [(m.name, m.metric) for m in c.metrics] == [("max_abs_error", "max_e_q"), ("rms_error", "rms_e_q"),
                                                       ("max_abs_voltage", "max_u"), ("status", "status")]
    names = [a.name for a in c.space.axes]
    assert names == ["payload", "scale.link.mass", "scale.motor.resistance"]  # canonical order
    assert c.space.axis("scale.link.mass").dist.independent  # per joint by default
    assert c.base_scenario().duration == 3.0 and c.base_scenario().control_period == 0.001


def test_hash_ignores_comments_and_layout_but_not_values():
    text = EXAMPLE.read_text()
    a = parse_campaign_text(text)
    b = parse_campaign_text("# another comment\n" + text.replace("seed: 7", "seed:    7   # same"))
    c = parse_campaign_text(text.replace("seed: 7", "seed: 8"))
    assert a.sha256 == b.sha256
    assert a.sha256 != c.sha256


def _bad(tmp_path, data_or_text) -> str:
    path = tmp_path / "bad.yaml"
    path.write_text(data_or_text if isinstance(data_or_text, str) else yaml.safe_dump(data_or_text))
    with pytest.raises(ConfigError) as ei:
        load_campaign(path)
    return str(ei.value)


def _with(section: str, **changes) -> dict:
    d = S.campaign_data()
    d[section] = dict(d[section], **changes)
    return d


BAD_CASES = {
    "unknown top-level key": (S.campaign_data(scenario={}), "scenario: unknown field"),
    "missing designs": (S.campaign_data(designs=None), "designs: required field is missing"),
    "unknown robot": (S.campaign_data(robot="puma7"), "robot: unknown robot 'puma7'"),
    "robot file missing": (S.campaign_data(robot="no/such/robot.yaml"), "robot:"),
    "unknown scale parameter": (
        _with("scenarios", scale={"motor.resistnce": {"uniform": [0.9, 1.1]}}),
        "scenarios.scale.motor.resistnce: unknown parameter (allowed: link.mass"),
    "unknown distribution": (_with("scenarios", payload={"gauss": [1.0, 0.1]}),
                             "scenarios.payload: unknown distribution 'gauss'"),
    "two distributions": (_with("scenarios", payload={"uniform": [0, 1], "normal": [0, 1]}),
                          "scenarios.payload: needs exactly one distribution key"),
    "uniform lo >= hi": (_with("scenarios", payload={"uniform": [5.0, 5.0]}),
                         "scenarios.payload.uniform: needs lo < hi"),
    "uniform outside the physical range": (_with("scenarios", payload={"uniform": [-5.0, -1.0]}),
                                           "scenarios.payload.uniform: support [-5.0, -1.0] lies outside"),
    "normal with zero spread": (_with("scenarios", scale={"link.mass": {"normal": [1.0, 0.0]}}),
                                "scenarios.scale.link.mass.normal: the second parameter (spread) must be > 0"),
    "wrong arity": (_with("scenarios", payload={"normal": [1.0]}), "scenarios.payload.normal: expects [mean, std]"),
    "non-numeric parameters": (_with("scenarios", payload={"uniform": ["a", 2]}),
                               "scenarios.payload.uniform: must be a list of finite numbers"),
    "negative constant payload": (_with("scenarios", payload=-1.0),
                                  "scenarios.payload: must be >= 0 (physical range)"),
    "zero scale in a grid": (_with("scenarios", scale={"link.mass": {"grid": [1.0, 0.0]}}),
                             "scenarios.scale.link.mass.grid: must be > 0 (physical range)"),
    "independent on a scalar": (_with("scenarios", payload={"uniform": [0, 1], "independent": True}),
                                "scenarios.payload.independent: applies only to per-joint quantities"),
    "random control period": (_with("scenarios", control_period={"uniform": [0.001, 0.002]}),
                              "scenarios.control_period.uniform: a random continuous draw is not allowed"),
    "control period not a multiple of the step": (
        S.campaign_data(scenarios=dict(S.BASE_CAMPAIGN["scenarios"], control_period={"grid": [0.001, 0.0015]}),
                        simulation={"duration": 0.5, "step": 0.001}),
        "scenarios.control_period: value 0.0015"),
    "samples null": (_with("scenarios", samples=None), "scenarios.samples: must be an integer >= 1 (got None)"),
    "samples missing": ({k: ({kk: vv for kk, vv in v.items() if kk != "samples"} if k == "scenarios" else v)
                         for k, v in S.campaign_data().items()}, "scenarios.samples: required"),
    "samples not an integer": (_with("scenarios", samples=2.5), "scenarios.samples: must be an integer >= 1"),
    "invalid policy": (_with("scenarios", invalid="ignore"), "scenarios.invalid: must be 'resample' or 'reject'"),
    "unknown noise channel": (_with("scenarios", noise={"u": 0.1}), "scenarios.noise.u: unknown field"),
    "unknown metric": (S.campaign_data(metrics=["max_abs_error", "max_torque"]),
                       "metrics[1]: unknown metric 'max_torque'"),
    "metric repeated via alias": (S.campaign_data(metrics=["max_abs_error", "max_e_q"]),
                                  "metrics[1]: 'max_e_q' repeats 'max_abs_error'"),
    "unknown design option": (S.campaign_data(designs=[{"name": "a", "controller": "local", "options": {"bogus": 1}}]),
                              "designs[0].options.bogus: unknown design option"),
    "bad design option value": (S.campaign_data(designs=[{"name": "a", "controller": "local",
                                                          "options": {"bounds": "tight"}}]),
                                "designs[0].options: bounds: must be one of element, ratio"),
    "unknown controller": (S.campaign_data(designs=[{"name": "a", "controller": "pid"}]),
                           "designs[0].controller: must be one of"),
    "duplicate design names": (S.campaign_data(designs=[{"name": "a", "controller": "local"},
                                                        {"name": "a", "controller": "linear"}]),
                               "designs[1].name: duplicate design name 'a'"),
    "design name with a slash": (S.campaign_data(designs=[{"name": "a/b", "controller": "local"}]),
                                 "designs[0].name: required: letters, digits"),
    "unknown simulation field": (_with("simulation", dt=0.001), "simulation.dt: unknown field"),
    "bad simulation value": (_with("simulation", duration=-1.0), "simulation.duration: must be > 0 (got -1.0)"),
    "bad simulation element": (_with("simulation", noise_q=[0.0, -1e-3]),
                               "simulation.noise_q[1]: must be >= 0 (got -0.001)"),
    "simulation and scenario both set a field": (_with("simulation", payload=3.0),
                                                 "simulation.payload: also given as scenarios.payload"),
    "design samples too small": (S.campaign_data(design_samples=10), "design_samples: must be an integer >= 100"),
    "chunk size zero": (S.campaign_data(chunk_size=0), "chunk_size: must be an integer >= 1"),
    "duplicate YAML key": ("robot: puma3\nrobot: puma3\n", "line 2: duplicate key 'robot'"),
    "not YAML": ("robot: [puma3\n", "not valid YAML"),
    "not a mapping": ("- 1\n- 2\n", "campaign: must be a mapping"),
}


@pytest.mark.parametrize("case", list(BAD_CASES))
def test_bad_campaign_file_names_the_field(tmp_path, case):
    data, expected = BAD_CASES[case]
    msg = _bad(tmp_path, data)
    assert expected in msg, msg
    assert all(line.startswith(str(tmp_path / "bad.yaml")) for line in msg.splitlines())


def test_all_problems_reported_at_once(tmp_path):
    d = S.campaign_data(metrics=["nope"], chunk_size=-1)
    d["scenarios"]["payload"] = {"uniform": [3, 1]}
    lines = _bad(tmp_path, d).splitlines()
    assert len(lines) == 3
    assert any("metrics[0]" in x for x in lines) and any("chunk_size" in x for x in lines) \
        and any("scenarios.payload.uniform" in x for x in lines)


def test_missing_file(tmp_path):
    with pytest.raises(ConfigError, match="campaign file not found"):
        load_campaign(tmp_path / "nope.yaml")


def test_relative_robot_path_resolved_against_the_campaign_file(tmp_path):
    from manipctl.description import load_robot, robot_to_dict

    (tmp_path / "robots").mkdir()
    (tmp_path / "robots" / "arm.yaml").write_text(yaml.safe_dump(robot_to_dict(load_robot("planar2"))))
    path = S.write_campaign(tmp_path, robot="robots/arm.yaml",
                            designs=[{"name": "lin", "controller": "linear"}])
    c = load_campaign(path)
    assert c.robot.n == 2 and c.joint_names == tuple(load_robot("planar2").joint_names)


def test_cli_bad_file_exit_2_one_line_no_traceback(tmp_path, capsys):
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(S.campaign_data(metrics=["max_torque"])))
    code = cli.main(["campaign", str(path), "--out", str(tmp_path / "out")])
    _, err = capsys.readouterr()
    assert code == 2
    assert err.strip().splitlines() == [f"error: {path}: metrics[0]: unknown metric 'max_torque' (allowed: "
                                        + err.split("(allowed: ", 1)[1].strip()]
    assert "Traceback" not in err
    assert not (tmp_path / "out").exists()  # nothing written for a bad file


@pytest.mark.parametrize("argv, expected", [
    (["campaign", "{file}", "--out", "{out}", "--workers", "0"], "argument --workers: expected an integer >= 1"),
    (["campaign", "{file}", "--out", "{out}", "--workers", "2", "--scheduler", "tcp://127.0.0.1:1"],
     "--workers: applies to the local cluster only"),
    (["campaign", "{file}"], "the following arguments are required: --out"),
    (["campaign-report", "{out}"], "no campaign manifest here"),
    (["campaign-report", "{out}", "--tolerance", "-1"], "argument --tolerance: expected a positive"),
])
def test_cli_bad_options_exit_2(tmp_path, capsys, argv, expected):
    path = S.write_campaign(tmp_path)
    argv = [a.format(file=path, out=tmp_path / "out") for a in argv]
    code = cli.main(argv)
    _, err = capsys.readouterr()
    assert code == 2, err
    assert expected in err and "Traceback" not in err


def test_cli_unreachable_scheduler_is_bad_input(tmp_path, capsys):
    import socket

    with socket.socket() as s:  # a free port nobody listens on
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    path = S.write_campaign(tmp_path)
    code = cli.main(["campaign", str(path), "--out", str(tmp_path / "out"), "--scheduler",
                              f"tcp://127.0.0.1:{port}", "--no-progress", "--connect-timeout", "2"])
    _, err = capsys.readouterr()
    assert code == 2 and "--scheduler: cannot connect to" in err


def test_manipctl_command_has_the_campaign_subcommands(tmp_path, capsys):
    from manipctl.cli import main

    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(S.campaign_data(scenarios={"samples": 5, "payload": {"gauss": [1, 2]}})))
    assert main(["campaign", str(path), "--out", str(tmp_path / "out")]) == 2
    assert "scenarios.payload: unknown distribution 'gauss'" in capsys.readouterr()[1]
    assert main(["campaign-report", str(tmp_path / "out")]) == 2
    assert "no campaign manifest here" in capsys.readouterr()[1]


def test_module_entry_point_exit_2(tmp_path):
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(S.campaign_data(robot="puma7")))
    code, _, err = S.run_cli("campaign", path, "--out", tmp_path / "out")
    assert code == 2
    assert "robot: unknown robot 'puma7'" in err and "Traceback" not in err
