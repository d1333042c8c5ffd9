"""The command line: outputs, JSON keys, exit codes, one-line errors without tracebacks."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest




def test_robots_lists_catalog(cli):
    code, out, _ = cli("robots", "--json")
    assert code == 0
    names = {e["name"] for e in json.loads(out)}
    assert {"puma3", "puma560", "planar2"} <= names


def test_describe_json_has_parameters_and_layout(cli):
    code, out, _ = cli("describe", "puma3", "--json")
    assert code == 0
    d = json.loads(out)
    assert d["n_joints"] == 3
    np.testing.assert_allclose(d["derived"]["reflected_inertia"], [0.784, 2.325, 0.577], rtol=2e-3)
    assert d["state_layout"]["A"][:3] == ["q[waist]", "qd[waist]", "i_a[waist]"]


def test_describe_text(cli):
    code, out, _ = cli("describe", "puma3")
    assert code == 0
    assert "reflected" in out or "J_r" in out
    assert "state layout" in out


def test_dynamics_json_keys_and_consistency(cli):
    code, out, _ = cli("dynamics", "puma3", "--q", "0,0.5,-0.5", "--qd", "0.3,-0.2,0.1",
                       "--qdd", "0.5,0.5,-0.5", "--payload", "10", "--json")
    assert code == 0
    d = json.loads(out)
    for key in ("mass_matrix", "coriolis", "gravity", "tau", "q", "qd", "qdd", "payload"):
        assert key in d
    M = np.array(d["mass_matrix"])
    assert M.shape == (3, 3)
    tau = M @ np.array(d["qdd"]) + np.array(d["coriolis"]) + np.array(d["gravity"])
    np.testing.assert_allclose(d["tau"], tau, rtol=1e-10)


def test_dynamics_spec_values_at_zero_pose(cli):
    """methods §10.1 [N]: M(0) and G(0) of PUMA-3 with 0 and 20 kg."""
    code, out, _ = cli("dynamics", "puma3", "--q", "0,0,0", "--payload", "0", "--json")
    d = json.loads(out)
    np.testing.assert_allclose(np.array(d["mass_matrix"])[1:, 1:], [[1.625, 0.110], [0.110, 0.110]], atol=2e-3)
    np.testing.assert_allclose(d["gravity"], [0.0, 31.94, 0.0], atol=0.01)
    code, out, _ = cli("dynamics", "puma3", "--q", "0,0,0", "--payload", "20", "--json")
    d = json.loads(out)
    np.testing.assert_allclose(d["mass_matrix"][1][1], 9.44, atol=0.01)
    np.testing.assert_allclose(d["mass_matrix"][1][2], 4.02, atol=0.01)
    np.testing.assert_allclose(d["gravity"][1], 120.6, atol=0.1)


@pytest.mark.parametrize("argv, needle", [
    (["dynamics", "puma3", "--q", "0,0", "--json"], "--q: expected 3 values"),
    (["dynamics", "puma3", "--q", "a,b,c"], "--q: expected comma-separated numbers"),
    (["dynamics", "puma3", "--q", "0,0,nan"], "finite"),
    (["dynamics", "puma3", "--q", "0,0,0", "--payload", "-1"], "--payload"),
    (["dynamics", "no-such-robot", "--q", "0,0,0"], "no-such-robot"),
    (["describe"], "robot"),
    (["frobnicate"], "invalid choice"),
])
def test_bad_input_exits_2_with_one_line(cli, argv, needle):
    code, out, err = cli(*argv)
    assert code == 2
    assert needle in err
    assert "Traceback" not in err
    assert all(line.startswith("error: ") for line in err.strip().splitlines())


def test_bad_robot_file_exits_2_without_traceback(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("name: x\njoints: []\n")
    proc = subprocess.run([sys.executable, "-m", "manipctl.cli", "describe", str(bad)],
                          capture_output=True, text=True)
    assert proc.returncode == 2
    assert "bad.yaml" in proc.stderr
    assert "Traceback" not in proc.stderr
    assert proc.stdout == ""


# ---- design and eta-table (issue: design CLI) ------------------------------------------------
FAST = ["--samples", "1000"]


def test_design_puma3hd_local_and_hier2_hold(cli):
    for ctrl in ("local", "hier2"):
        code, out, _ = cli("design", "puma3-hd", "--controller", ctrl, "--json", *FAST)
        d = json.loads(out)
        assert code == 0
        assert d["certificate_holds"] is True
        assert d["test_matrix_min_eig"] > 0
        assert d["controller"] == ctrl and d["bounds_mode"] == "element"
        for key in ("A_nominal", "b_nominal", "b_min", "b_max", "K", "P", "eps"):
            assert key in d["subsystems"][0]
        assert np.isfinite(d["eta"])
        code, out, _ = cli("design", "puma3-hd", "--controller", ctrl, "--bounds", "ratio", "--json", *FAST)
        assert code == 0 and json.loads(out)["certificate_holds"] is True


def test_design_puma3_reports_negative_margin_and_exits_1(cli):
    code, out, _ = cli("design", "puma3", "--controller", "local", "--json", *FAST)
    d = json.loads(out)
    assert code == 1
    assert d["certificate_holds"] is False
    assert d["test_matrix_min_eig"] < 0
    code, out, _ = cli("design", "puma3", "--controller", "local", *FAST)
    assert code == 1
    assert "DOES NOT HOLD" in out and "lambda_min(W_L)" in out


@pytest.mark.parametrize("region", ["trajectory", "limits"])
def test_design_b_bounds_contain_independent_values(cli, region):
    """b_i = (H^-1 K_u)_ii computed here from M and the motor data alone lies within [b_min, b_max] at random
    points of the reported region (the trajectory envelope, or the whole joint-limit box)."""
    from manipctl.description import load_robot
    from manipctl.dynamics.integrated import build_model

    code, out, _ = cli("design", "puma3", "--controller", "linear", "--region", region, "--json", *FAST)
    assert code == 0
    d = json.loads(out)
    model = build_model(load_robot("puma3"))
    m = model.motors
    rng = np.random.default_rng(8)
    region = d["decomposition"]["region"]
    qbox = np.array(region["q"])
    for _ in range(200):
        q = rng.uniform(qbox[:, 0], qbox[:, 1])
        payload = rng.uniform(0, 20)
        H = model.mass_matrix(q, payload) + np.diag(m.rotor_inertia * m.gear_ratio**2)
        b = np.diag(np.linalg.inv(H)) * m.torque_constant * m.gear_ratio / m.inductance
        for i, s in enumerate(d["subsystems"]):
            assert s["b_min"] <= b[i] <= s["b_max"]


def test_design_bad_inputs_exit_2(cli):
    code, _, err = cli("design", "puma3", "--controller", "local", "--eps", "0.1,0,0.2", *FAST)
    assert code == 2 and "eps" in err
    code, _, err = cli("design", "puma3", "--controller", "local", "--poles", "-1,2,-3", *FAST)
    assert code == 2 and "poles" in err
    code, _, err = cli("design", "puma3", "--controller", "local", "--payload-range", "5,1", *FAST)
    assert code == 2 and "payload-range" in err
    code, _, err = cli("design", "puma3", "--controller", "nope")
    assert code == 2


def test_eta_table(cli):
    code, out, _ = cli("eta-table", "puma3-hd", "--controller", "global", "--json", *FAST)
    assert code == 0
    d = json.loads(out)
    etas = {tuple(r["eps"]): r["eta"] for r in d["table_5_1"]}
    assert etas[(0.2, 0.15, 0.5)] < etas[(0.6, 0.3, 0.7)]
    qs = [r["eta"] for r in d["table_5_2"]]
    assert all(a > b for a, b in zip(qs, qs[1:]))  # eta falls as Q grows
    code, out, _ = cli("eta-table", "puma3-hd", "--controller", "global", *FAST)
    assert "Table 5-1" in out and "Table 5-2" in out


def test_design_search_finds_weights(cli):
    code, out, _ = cli("design", "puma3-hd", "--controller", "local", "--error-scaling", "1", "--search",
                       "--json", *FAST)
    d = json.loads(out)
    assert d["search"]["n_tried"] >= 30
    assert d["certificate_holds"] is True and code == 0  # the unscaled literal design fails; the search fixes it


# ---- simulate ------------------------------------------------------------------------------------
def test_simulate_json_and_run_folder(cli, tmp_path):
    out_dir = tmp_path / "run"
    code, out, _ = cli("simulate", "puma3", "--controller", "linear", "--payload", "20", "--duration", "1",
                       "--step", "5e-4", "--out", str(out_dir), "--json", *FAST)
    assert code == 0
    d = json.loads(out)
    assert d["status"] == "ok"
    for key in ("max_abs_error", "rms_error", "max_abs_voltage"):
        assert len(d[key]) == 3 and all(v >= 0 for v in d[key])
    for f in ("timeseries.nc", "manifest.json", "metrics.json"):
        assert (out_dir / f).is_file()
    manifest = json.loads((out_dir / "manifest.json").read_text())
    assert manifest["status"] == "ok"


def test_simulate_divergence_exits_1_and_keeps_folder(cli, tmp_path):
    """The literal local design (element bounds, unscaled, constant eps) diverges at 0 kg (methods §13.2)."""
    out_dir = tmp_path / "div"
    code, out, _ = cli("simulate", "puma3", "--controller", "local", "--error-scaling", "1",
                       "--payload", "0", "--duration", "2", "--out", str(out_dir), "--json", *FAST)
    d = json.loads(out)
    assert code == 1
    assert d["status"] == "diverged" and "diverged at t =" in d["message"]
    assert (out_dir / "timeseries.nc").is_file()


def test_simulate_bad_options_exit_2(cli):
    code, _, err = cli("simulate", "puma3", "--controller", "linear", "--step", "3e-4",
                       "--control-period", "1e-3", *FAST)
    assert code == 2 and "multiple" in err
    code, _, err = cli("simulate", "puma3", "--controller", "linear", "--perturbation", "S9", *FAST)
    assert code == 2 and "perturbation" in err


def test_the_parser_and_help_import_no_numerics():
    """Start-up: building the whole parser (``manipctl --help``, and every command before its work) imports
    neither numba nor scipy; the commands import what they need when they run."""
    code = """
import sys
from manipctl.cli.main import build_parser
build_parser().format_help()
print(sorted(m for m in ("numba", "scipy", "cvxpy", "xarray", "matplotlib") if m in sys.modules))
"""
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]", out
