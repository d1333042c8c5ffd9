"""The six- and seven-joint catalog arms end to end from the command line: ``describe``, ``dynamics``,
``design``, ``simulate`` (a design saved with ``--out`` and rerun with ``--design``), ``campaign`` and
``certify`` on the catalog's ``puma560`` (D-H), ``ur5`` and ``panda`` (URDF), with short runs and small
decompositions; and every law designed and simulated from a saved decomposition.

Every command runs on at least one six- or seven-joint arm, the URDF arms first; the costly ones (a
decomposition, a Dask worker, a certificate: 10-90 s each on a 2-core machine) on one arm each, so the file
stays within the suite's time budget (all arms everywhere took 9 min): ``describe`` and ``dynamics`` on the
three, ``simulate`` with a saved design, every law, ``design``, ``campaign`` and ``certify`` on ur5 (a fresh
clone compiles ur5's kernels here: the saved-design set-up took 127 s on an idle 2-core machine while a URDF
arm compiled its own closed loop, 33 s since the loop takes every arm's geometry in one form; panda's seven
joints run in docs/reproduce.md's study 21)."""

from __future__ import annotations

import json
import warnings

import numpy as np
import pytest

from manipctl.cli import main

ARMS = {"puma560": (6, 20.0), "ur5": (6, 5.0), "panda": (7, 3.0)}
#: A small decomposition (still polished): the end-to-end paths, not the bounds' quality.
FAST = ["--samples", "300"]
DOC = ["--bounds", "ratio", "--error-scaling", "100", "--boundary-layer", "sampled"]
LAWS = ("linear", "pd", "local", "global", "centralized", "hier1", "hier2", "matched-linear")
#: the arm simulated from a saved design (a URDF arm; the D-H puma560 runs in tests/simulation and the
#: study 21 test)
SAVED = ("ur5",)


@pytest.fixture(scope="module")
def saved(tmp_path_factory):
    """Per arm: ``simulate ARM --controller local (documented, + ff) --out DIR`` at the rated payload, 0.3 s."""
    out = {}
    for arm in SAVED:
        rated = ARMS[arm][1]
        d = tmp_path_factory.mktemp(f"run_{arm}")
        code = main(["simulate", arm, "--controller", "local", *DOC, "--feedforward", *FAST, "--payload", str(rated),
                     "--duration", "0.3", "--step", "2e-4", "--robot-voltage-limit", "--out", str(d / "run"),
                     "--json"])
        out[arm] = (code, d / "run")
    return out


@pytest.mark.parametrize("arm", list(ARMS))
def test_describe_json(cli, arm):
    code, out, err = cli("describe", arm, "--json")
    assert code == 0, err
    d = json.loads(out)
    assert d["name"] == arm and len(d["joints"]) == ARMS[arm][0]


@pytest.mark.parametrize("arm", list(ARMS))
def test_dynamics_at_rest_is_gravity(cli, arm):
    n, rated = ARMS[arm]
    q = ",".join(["0.3"] * n)
    code, out, err = cli("dynamics", arm, "--q", q, "--payload", rated, "--json")
    assert code == 0, err
    d = json.loads(out)
    M = np.array(d["mass_matrix"])
    assert M.shape == (n, n)
    np.testing.assert_allclose(M, M.T, rtol=0, atol=1e-12)
    assert np.linalg.eigvalsh(M).min() > 0
    np.testing.assert_allclose(d["tau"], d["gravity"], rtol=0, atol=1e-12)  # qd = qdd = 0
    np.testing.assert_allclose(d["coriolis"], 0.0, atol=1e-12)


@pytest.mark.parametrize("arm", SAVED)
def test_simulate_saved_design_and_rerun_same_bits(saved, cli, arm):
    code, run = saved[arm]
    assert code == 0
    assert (run / "design.json").is_file() and (run / "decomposition.json").is_file()
    first = json.loads((run / "metrics.json").read_text())
    rated = ARMS[arm][1]
    code2, out, err = cli("simulate", arm, "--design", run, "--payload", rated, "--duration", "0.3", "--step", "2e-4",
                          "--robot-voltage-limit", "--json")
    assert code2 == 0, err
    again = json.loads(out)
    assert again["status"] == "ok" and len(again["max_abs_error"]) == ARMS[arm][0]
    assert again["max_abs_error"] == first["max_e_q"]
    # the documented local law + ff over the first 0.3 s of the move (ur5 at 5 kg: 12 mrad on the elbow, where
    # the law leaves its boundary layer; docs/reproduce.md, study 21)
    assert max(again["max_abs_error"]) < 0.02


@pytest.mark.parametrize("arm", SAVED)
def test_every_law_designs_and_runs_on_the_saved_decomposition(saved, arm):
    from manipctl import Scenario, build_model, load_robot, simulate
    from manipctl.design import design
    from manipctl.trajectory import robot_default_trajectory
    from manipctl.results.store import load_decomposition

    n, rated = ARMS[arm]
    dec = load_decomposition(saved[arm][1])
    robot = load_robot(arm)
    model = build_model(robot)
    traj = robot_default_trajectory(robot)
    doc = dict(bounds="ratio", error_scaling=100.0, boundary_layer="sampled")
    for law in LAWS:
        opts = {} if law in ("linear", "pd") else dict(doc, feedforward=law != "centralized")
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # the cycloidal move's jerk steps
            d = design(dec, law, traj, model=model, **opts)
        assert d.controller == law and len(d.subsystems) == n
        # a certificate is an answer: robust laws report theirs (none holds on these arms), linear laws none
        assert d.certificate.holds in (None, False)
        r = simulate(model, d, Scenario(payload=rated, duration=0.2, step=2e-4, voltage_limit=48.0), traj)
        assert r.status == "ok", (law, r.message)
        assert np.all(np.isfinite(r.metrics()["max_e_q"]))


@pytest.mark.parametrize("arm", ["ur5"])
def test_design_cli_reports_a_failed_certificate_with_exit_1(cli, arm):
    code, out, err = cli("design", arm, "--controller", "hier2", *DOC, "--feedforward", *FAST, "--json")
    assert code == 1, err  # W_H2 does not hold: an answer, not an error
    d = json.loads(out)
    assert d["controller"] == "hier2" and d["certificate_holds"] is False
    assert d["test_matrix_min_eig"] < 0 and len(d["subsystems"]) == ARMS[arm][0]


def test_literal_local_law_diverges_on_ur5_and_says_so(cli):
    """The literal method (element bounds, omega_c = 20, the thesis's constant eps) on ur5 at 5 kg: its
    certificate fails and the run diverges, a clear message and exit 1, as on puma3."""
    code, out, err = cli("simulate", "ur5", "--controller", "local", *FAST, "--payload", "5", "--duration", "2.0",
                         "--step", "2e-4", "--json")
    d = json.loads(out)
    assert code == 1
    assert d["status"] == "diverged" and d["diverged_at"] is not None
    assert "diverged at t =" in d["message"] and "divergence_error" in d["message"]


CAMPAIGN = """\
robot: {arm}
design_samples: 300
designs:
  - name: local
    controller: local
    options: {{bounds: ratio, error_scaling: 100, boundary_layer: sampled, feedforward: true}}
scenarios:
  samples: 2
  seed: 3
  payload: {{uniform: [0.0, {rated}]}}
simulation: {{duration: 0.2, control_period: 0.001}}
metrics: [max_abs_error, status]
"""


@pytest.mark.parametrize("arm", ["ur5"])
def test_campaign(cli, tmp_path, arm):
    f = tmp_path / "c.yaml"
    f.write_text(CAMPAIGN.format(arm=arm, rated=ARMS[arm][1]), encoding="utf-8")
    code, out, err = cli("campaign", f, "--out", tmp_path / "out", "--workers", "1", "--no-progress", "--json")
    assert code == 0, err
    summary = json.loads(out)
    assert summary["complete"] and summary["done"] == 2


@pytest.mark.parametrize("arm", ["ur5"])
def test_certify_thesis_with_sampled_bounds_says_why_it_fails(cli, arm):
    """``certify --certificate thesis --bounds-method sampled`` on the six- and seven-joint arms: the thesis's
    local test does not hold, and the report names the failing test and its numbers (exit 1, not an error)."""
    code, out, err = cli("certify", arm, "--controller", "local", "--certificate", "thesis", "--bounds-method", "sampled",
                         *DOC, "--feedforward", *FAST, "--json")
    assert code == 1, err
    d = json.loads(out)
    assert d["holds"] is False and d["certificate"] == "thesis" and d["bounds_rigorous"] is False
    assert "W_L: lambda_min = -" in d["failure"] and "rho M-matrix test fails" in d["failure"]
