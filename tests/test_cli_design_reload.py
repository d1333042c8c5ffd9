"""``manipctl simulate --design RUN_DIR|design.json``: a saved design reruns to the same bits; bad use exits 2."""

from __future__ import annotations

import json
import pickle

import numpy as np
import pytest
import xarray as xr
import yaml

from manipctl.cli import main
from manipctl.description import load_robot, robot_to_dict
from manipctl.design.types import ControllerDesign
from manipctl.errors import ConfigError
from manipctl.results import load_decomposition, load_design, read_run

DESIGN_OPTS = ["--controller", "hier2", "--bounds", "ratio", "--error-scaling", "100", "--boundary-layer", "sampled",
               "--samples", "1000"]
SCENARIO = ["--payload", "12.5", "--duration", "0.6", "--step", "5e-4", "--noise", "1e-5", "--seed", "3",
            "--voltage-limit", "60"]



@pytest.fixture(scope="module")
def saved(tmp_path_factory):
    """One simulate run with --out (hier2: design, coordinator and noise all in play)."""
    folder = tmp_path_factory.mktemp("saved") / "run"
    code = main(["simulate", "puma3", *DESIGN_OPTS, *SCENARIO, "--out", str(folder), "--json"])
    assert code == 0
    return folder


def _series(folder):
    with xr.open_dataset(folder / "timeseries.nc", engine="h5netcdf") as ds:
        return {v: ds[v].values.copy() for v in ds.data_vars}, {c: ds[c].values.copy() for c in ds.coords}


def _same_bits(a_folder, b_folder):
    (va, ca), (vb, cb) = _series(a_folder), _series(b_folder)
    assert va.keys() == vb.keys() and ca.keys() == cb.keys()
    for k in va:
        assert va[k].dtype == vb[k].dtype and va[k].shape == vb[k].shape, k
        assert np.array_equal(va[k], vb[k]), k
    for k in ca:
        assert np.array_equal(ca[k], cb[k]), k


def test_run_folder_holds_the_lossless_design_and_decomposition(saved):
    manifest = json.loads((saved / "manifest.json").read_text())
    assert {"design.json", "decomposition.json"} <= set(manifest["files"])
    d = load_design(saved)
    assert isinstance(d, ControllerDesign) and d.controller == "hier2"
    assert load_design(saved / "design.json").content_hash() == d.content_hash()
    data = json.loads((saved / "design.json").read_text())
    assert data["robot"]["name"] == "puma3" and data["robot"]["content_hash"] == load_robot("puma3").content_hash()
    assert data["build"] == {"samples": 1000, "seed": 3, "region": "trajectory", "payload_range": None}
    dec = load_decomposition(saved)
    assert dec.samples_B is not None and dec.robot_name == "puma3"
    # the manifest's description is the design's to_dict
    assert manifest["design"]["controller"] == "hier2" and "subsystems" in manifest["design"]


@pytest.mark.parametrize("target", ["folder", "file"])
def test_rerun_from_the_saved_design_is_bit_identical(cli, saved, tmp_path, target):
    src = saved if target == "folder" else saved / "design.json"
    again = tmp_path / "again"
    code, out, err = cli("simulate", "puma3", "--design", str(src), *SCENARIO, "--out", str(again), "--json")
    assert code == 0, err
    _same_bits(saved, again)
    a, b = read_run(saved), read_run(again)
    assert a.design == b.design and a.scenario == b.scenario
    assert json.loads(out)["design_hash"] == load_design(saved).content_hash()
    # the rerun's folder holds the same design again (and the decomposition, when the source had one)
    assert load_design(again).content_hash() == load_design(saved).content_hash()
    if target == "folder":
        assert (again / "decomposition.json").is_file()


def test_rerun_with_equal_design_options_is_allowed(cli, saved, tmp_path):
    again = tmp_path / "eq"
    code, _, err = cli("simulate", "puma3", "--design", str(saved), *DESIGN_OPTS, *SCENARIO,
                       "--out", str(again))
    assert code == 0, err
    _same_bits(saved, again)


def test_rerun_in_python_gives_the_same_bits(saved):
    """The library path: load_design and manipctl.simulate with the saved scenario."""
    from manipctl.simulation import Scenario, simulate

    d = pickle.loads(pickle.dumps(load_design(saved)))
    ref = read_run(saved)
    res = simulate("puma3", d, Scenario.from_dict(ref.scenario), d.trajectory)
    for v in ("q", "qd", "i_a", "u", "e_q"):
        assert np.array_equal(np.asarray(res[v]), np.asarray(ref[v])), v


@pytest.mark.parametrize("extra, needle", [
    (["--error-scaling", "20"], "--error-scaling"),
    (["--controller", "local"], "--controller"),
    (["--samples", "2000"], "--samples"),
    (["--eps", "0.1,0.1,0.1"], "--eps"),
    (["--control-period", "2e-3"], "--control-period"),
])
def test_differing_design_options_exit_2(cli, saved, extra, needle):
    code, _, err = cli("simulate", "puma3", "--design", str(saved), *extra, "--duration", "0.1")
    assert code == 2
    lines = [ln for ln in err.splitlines() if ln.startswith("error:")]
    assert len(lines) == 1 and needle in lines[0] and "saved design" in lines[0], err


def test_design_for_another_robot_exits_2_naming_both(cli, saved, tmp_path):
    code, _, err = cli("simulate", "puma3-hd", "--design", str(saved), "--duration", "0.1")
    assert code == 2 and "'puma3'" in err and "'puma3-hd'" in err
    # same name, other content: a copy of puma3 with one motor changed
    data = robot_to_dict(load_robot("puma3"))
    data["joints"][1]["motor"]["resistance"] *= 1.01
    path = tmp_path / "puma3_edit.yaml"
    path.write_text(yaml.safe_dump(data))
    code, _, err = cli("simulate", str(path), "--design", str(saved), "--duration", "0.1")
    assert code == 2 and "other parameters" in err and str(path) in err
    assert len([ln for ln in err.splitlines() if ln.startswith("error:")]) == 1


@pytest.mark.parametrize("make, needle", [
    (lambda p: p / "missing_dir", "not found"),
    (lambda p: p, "no design.json"),
    (lambda p: (p / "bad.json").write_text("{not json") and p / "bad.json", "invalid JSON"),
    (lambda p: (p / "other.json").write_text('{"format": "x"}') and p / "other.json", "not a manipctl design file"),
])
def test_missing_or_invalid_design_file_exits_2(cli, tmp_path, make, needle):
    target = make(tmp_path)
    code, _, err = cli("simulate", "puma3", "--design", str(target), "--duration", "0.1")
    assert code == 2 and needle in err
    lines = [ln for ln in err.splitlines() if ln.startswith("error:")]
    assert len(lines) == 1, err
    with pytest.raises(ConfigError):
        load_design(target)


def test_edited_design_file_is_refused(cli, saved, tmp_path):
    data = json.loads((saved / "design.json").read_text())
    data["design"]["certificate"]["holds"] = not data["design"]["certificate"]["holds"]
    path = tmp_path / "design.json"
    path.write_text(json.dumps(data))
    code, _, err = cli("simulate", "puma3", "--design", str(path), "--duration", "0.1")
    assert code == 2 and "content hash" in err


def test_simulate_without_controller_or_design_exits_2(cli):
    code, _, err = cli("simulate", "puma3", "--duration", "0.1")
    assert code == 2 and "--controller" in err and "--design" in err
