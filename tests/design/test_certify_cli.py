"""``manipctl certify`` / ``check-certificate``: keys, exit codes, the output folder, tampering.

The fast cases use the thesis certificate with sampled bounds (no SDP, no interval arithmetic); the LMI and
interval paths have their own tests (tests/design/test_lmi.py, tests/decomposition/test_interval.py) and
one end-to-end case here.
"""

from __future__ import annotations

import json

import pytest

from manipctl.cli import main

THESIS = ["certify", "puma3-hd", "--controller", "local", "--bounds", "ratio", "--error-scaling", "100",
          "--boundary-layer", "sampled", "--certificate", "thesis", "--bounds-method", "sampled",
          "--samples", "1000", "--payload-range", "0,2.5"]
KEYS = {"controller", "certificate", "bounds_method", "bounds_rigorous", "holds", "decay_rate", "eta",
        "eta_velocity", "eta_acceleration", "u_bound", "region_contains_ball", "control_period", "solver", "time_s"}



@pytest.fixture(scope="module")
def thesis_folder(tmp_path_factory):
    out = tmp_path_factory.mktemp("cert") / "hd_local"
    code = main(THESIS + ["--out", str(out), "--json"])
    return code, out


def test_json_keys_and_the_ball_check(thesis_folder, capsys):
    code, out = thesis_folder
    saved = json.loads((out / "certificate.json").read_text())
    assert KEYS <= set(saved)
    assert saved["bounds_rigorous"] is False and saved["bounds_label"] == "estimate"
    assert saved["certificate"] == "thesis" and saved["decay_rate"] is None
    # the thesis radius in velocity (omega_c * eta) leaves the region: the certificate does not hold
    assert saved["region_contains_ball"] is False and saved["holds"] is False
    assert "leaves the region" in saved["failure"]
    assert code == 1
    assert (out / "design.json").is_file()


def test_out_folder_is_refused_when_not_empty_before_any_computation(tmp_path, cli):
    folder = tmp_path / "taken"
    folder.mkdir()
    (folder / "keep.txt").write_text("mine")
    code, _, err = cli(*THESIS, "--out", str(folder))
    assert code == 2
    assert "exists and is not empty" in err and err.count("\n") == 1
    assert sorted(p.name for p in folder.iterdir()) == ["keep.txt"]
    code, _, err = cli(*THESIS, "--out", str(folder), "--overwrite")
    assert code == 2 and "not a certificate folder" in err
    assert (folder / "keep.txt").read_text() == "mine"
    code, _, err = cli(*THESIS, "--out", "")
    assert code == 2 and "non-empty path" in err


def test_check_certificate_accepts_the_saved_file_as_saved(thesis_folder, cli):
    _, out = thesis_folder
    code, text, _ = cli("check-certificate", str(out), "--json")
    res = json.loads(text)
    # a certificate that does not hold is reported as such (exit 1), with no other problem
    assert code == 1 and res["ok"] is False
    assert res["problems"] == ["the certificate does not hold (as the file says)"]


def test_check_certificate_rejects_a_forged_verdict(thesis_folder, tmp_path, cli):
    _, out = thesis_folder
    saved = json.loads((out / "certificate.json").read_text())
    saved["holds"] = True
    W = saved["detail"]["test_matrix"]
    W[0][0] = -abs(W[0][0]) - 1.0  # no longer positive definite
    forged = tmp_path / "certificate.json"
    forged.write_text(json.dumps(saved))
    code, text, _ = cli("check-certificate", str(forged), "--json")
    res = json.loads(text)
    assert code == 1
    assert any("lambda_min" in p for p in res["problems"])


def test_check_certificate_verifies_the_folder_digests(thesis_folder, tmp_path, cli):
    """A file of the folder changed after it was written (here design.json, still valid JSON and the same
    design) is caught by the manifest's SHA-256 digests: exit 1, naming the file. (This certificate does
    not hold, so the untouched folder exits 1 too, with that one problem and its digests verified.)"""
    import shutil

    _, out = thesis_folder
    code, text, _ = cli("check-certificate", str(out), "--json")
    res = json.loads(text)
    assert code == 1 and res["digests"] == "verified" and len(res["problems"]) == 1
    copy = tmp_path / "copy"
    shutil.copytree(out, copy)
    with open(copy / "design.json", "a", encoding="utf-8") as fh:
        fh.write("\n")
    code, text, _ = cli("check-certificate", str(copy), "--json")
    res = json.loads(text)
    assert code == 1 and res["ok"] is False and res["digests"] == "mismatch"
    assert "design.json" in res["problems"][0] and "SHA-256 differs" in res["problems"][0]


def test_check_certificate_bad_input(tmp_path, cli):
    code, _, err = cli("check-certificate", str(tmp_path))
    assert code == 2 and "no certificate.json" in err
    bad = tmp_path / "certificate.json"
    bad.write_text("{not json")
    code, _, err = cli("check-certificate", str(bad))
    assert code == 2 and "not a readable certificate" in err


def test_uncertifiable_law_and_bad_period_are_bad_input(cli):
    code, _, err = cli("certify", "puma3", "--controller", "centralized", "--bounds-method", "sampled")
    assert code == 2 and "certify supports" in err
    code, _, err = cli(*THESIS[:3], "local", "--control-period", "-1", "--bounds-method", "sampled",
                       "--certificate", "thesis")
    assert code == 2 and "control_period" in err and "-1" in err
    code, _, err = cli("certify", "puma3", "--controller", "linear", "--bounds-method", "sampled", "--workers", "0")
    assert code == 2 and "--workers: must be an integer >= 1 (got 0)" in err
    code, _, err = cli("certify", "puma3", "--controller", "linear", "--objective", "smallest")
    assert code == 2 and "--objective" in err and "smallest" in err


def test_interval_bounds_on_a_urdf_arm_are_refused_before_any_work(cli):
    """The interval closed forms come from a D-H table: a URDF arm (joint placements) with the default
    interval bounds is bad input, named at once (not an internal error after the decomposition)."""
    code, _, err = cli("certify", "ur5", "--controller", "linear")
    assert code == 2 and "--bounds-method interval" in err and "'ur5'" in err and "sampled" in err
    from manipctl.decomposition.interval import interval_kernel
    from manipctl.description import load_robot
    from manipctl.dynamics.integrated import build_model
    from manipctl.errors import ConfigError

    with pytest.raises(ConfigError, match="joint placements"):
        interval_kernel(build_model(load_robot("ur5")))


def test_structures_reach_the_certificate(cli, monkeypatch):
    """``--structures``: the LMI structures solved (the block P decides the verdict; the full P is the
    separate weaker result), passed to ``certify`` as given; another value is bad input."""
    import manipctl.design.certify as certify_mod
    from manipctl.errors import ConfigError

    seen = []

    def stop(robot, options, **kw):  # the structures are all this test needs; stop before any solving
        seen.append(kw["structures"])
        raise ConfigError("stopped by the test")

    monkeypatch.setattr(certify_mod, "certify", stop)
    for flag, want in ((["--structures", "block"], ("block",)), (["--structures", "block,full"], ("block", "full")),
                       ([], ("auto",))):
        code, _, err = cli("certify", "puma3", "--controller", "linear", "--bounds-method", "sampled", *flag)
        assert code == 2 and "stopped by the test" in err
        assert seen[-1] == want
    code, _, err = cli("certify", "puma3", "--controller", "linear", "--structures", "full,block")
    assert code == 2 and "--structures" in err and len(seen) == 3
