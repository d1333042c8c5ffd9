"""``manipctl export RUN_DIR|design.json --target c --out DIR``: the grid of the run, a replay of the run's
samples through the exported C code, ``--check``, and bad input (exit 2, nothing written or lost)."""

from __future__ import annotations

import json
import shutil

import numpy as np
import pytest

from manipctl.cli import main
from manipctl.export.build import load_export
from manipctl.export.c_source import cdef
from manipctl.export.laws import exported_laws
from manipctl.export.source import export_source
from manipctl.results import read_run

needs_cc = pytest.mark.skipif(not any(shutil.which(c) for c in ("cc", "gcc", "clang")),
                              reason="needs a C compiler (cc, gcc or clang); none is on PATH")

DESIGN_OPTS = ["--controller", "hier2", "--bounds", "ratio", "--error-scaling", "100", "--boundary-layer", "sampled",
               "--samples", "1000"]
#: a run at 2 ms with a 10 ms coordinator, the one-sample delay, measurement noise and a 60 V supply
SCENARIO = ["--payload", "5", "--duration", "0.3", "--step", "5e-4", "--control-period", "0.002",
            "--coordinator-period", "0.01", "--delay", "--noise", "1e-5", "--seed", "3", "--voltage-limit", "60"]



@pytest.fixture(scope="module")
def saved(tmp_path_factory):
    folder = tmp_path_factory.mktemp("saved") / "run"
    assert main(["simulate", "puma3", *DESIGN_OPTS, *SCENARIO, "--out", str(folder), "--json"]) == 0
    return folder


@needs_cc
def test_export_of_a_run_folder_uses_the_runs_grid_and_replays_its_samples_bit_for_bit(cli, saved, tmp_path):
    out = tmp_path / "exp"
    code, stdout, err = cli("export", str(saved), "--target", "c", "--out", str(out), "--check", "--json")
    assert code == 0, err
    info = json.loads(stdout)
    assert info["grid_from"] == "run" and info["control_period_s"] == 0.002 and info["coordinator_period_s"] == 0.01
    assert info["n_samples"] == 151 and info["checked"]["ok"]
    assert set(info["files"]) >= {"joint_waist.c", "joint_waist.h", "coordinator.c", "coordinator.h", "mc_message.h",
                                  "mc_real.h", "Makefile", "README.md", "manifest.json"}
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["kind"] == "export" and set(manifest["sha256"]) >= {"joint_waist.c", "coordinator.c"}
    readme = (out / "README.md").read_text()
    assert "one-sample computation delay" in readme and "±60 V" in readme
    assert info["design_hash"] in (out / "joint_elbow.c").read_text()

    # replay: the run's logged measurements through the C code give the run's logged voltages, bit for bit
    res = read_run(saved)
    src = export_source(saved)
    laws = exported_laws(src.model, src.design, src.scenario, src.design.trajectory)
    ex = load_export(out, cdef(laws, "double"), tmp_path / "lib.so")
    ffi, lib = ex.ffi, ex.lib
    n = laws.n
    qm, qdm, qddm = (np.asarray(res[v]) for v in ("q_meas", "qd_meas", "qdd_meas"))
    u_log, ucmd_log, coord_log = np.asarray(res["u"]), np.asarray(res["u_cmd"]), np.asarray(res.dataset["coord"])
    states = [ffi.new(f"mc_{c}_state *") for c in laws.c_names]
    cst, msg = ffi.new("mc_coordinator_state *"), ffi.new("mc_message *")
    for j, c in enumerate(laws.c_names):
        getattr(lib, f"mc_{c}_init")(states[j], float(res["qd"][0, j]), float(res["i_a"][0, j]))
    lib.mc_coordinator_init(cst)
    xb, ub = ffi.new(f"double[{3 * n}]"), ffi.new(f"double[{n}]")
    kc = 0
    for k in range(laws.n_samples):
        if k % laws.cratio == 0:
            for j in range(n):
                xb[3 * j], xb[3 * j + 1], xb[3 * j + 2] = qm[k, j], qdm[k, j], qddm[k, j]
                ub[j] = states[j].u_applied
            lib.mc_coordinator_update(cst, xb, ub, msg)
            assert [msg.value[j] for j in range(n)] == list(coord_log[kc]), kc
            kc += 1
        for j, c in enumerate(laws.c_names):
            inp = ffi.new(f"mc_{c}_input *", {"q": qm[k, j], "qd": qdm[k, j], "qdd": qddm[k, j]})
            v = getattr(lib, f"mc_{c}_step")(states[j], inp, msg)
            assert states[j].u_cmd == ucmd_log[k, j] and v == u_log[k, j], (k, j)
    assert kc == len(coord_log) > 10


def test_export_of_a_design_file_uses_the_designs_grid(cli, saved, tmp_path):
    design_file = tmp_path / "design.json"
    design_file.write_bytes((saved / "design.json").read_bytes())
    out = tmp_path / "exp"
    code, stdout, err = cli("export", str(design_file), "--target", "c", "--out", str(out),
                            "--precision", "float", "--json")
    assert code == 0, err
    info = json.loads(stdout)
    assert info["grid_from"] == "design" and info["precision"] == "float"
    assert info["control_period_s"] == 0.002 and info["n_samples"] == 1001  # the 2 s move at the design's 2 ms
    assert "typedef float mc_real;" in (out / "mc_real.h").read_text()


def test_check_without_a_compiler_exits_2_and_keeps_the_files(cli, saved, tmp_path, monkeypatch):
    monkeypatch.setenv("CC", str(tmp_path / "no-such-compiler"))
    out = tmp_path / "exp"
    code, _stdout, err = cli("export", str(saved), "--target", "c", "--out", str(out), "--check")
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "--check" in lines[0] and "no-such-compiler" in lines[0] and "written" in lines[0]
    assert (out / "joint_waist.c").is_file() and (out / "manifest.json").is_file()


def test_bad_input_is_one_line_and_exit_2_with_nothing_lost(cli, saved, tmp_path):
    run_before = {p.name: p.read_bytes() for p in saved.iterdir()}
    cases = {
        "missing": (["export", str(tmp_path / "nothing"), "--target", "c", "--out", str(tmp_path / "a")],
                    "no such run folder or design file"),
        "no design": (["export", str(tmp_path), "--target", "c", "--out", str(tmp_path / "b")], "no design.json"),
        "into the run folder": (["export", str(saved), "--target", "c", "--out", str(saved)],
                                "is a run folder, not an export folder"),
        "wrong robot": (["export", str(saved), "--target", "c", "--out", str(tmp_path / "c"), "--robot", "puma3-hd"],
                        "--robot"),
        "bad duration": (["export", str(saved), "--target", "c", "--out", str(tmp_path / "d"), "--duration", "-1"],
                         "--duration"),
        "no target": (["export", str(saved), "--out", str(tmp_path / "e")], "--target"),
    }
    for label, (argv, needle) in cases.items():
        code, _out, err = cli(*argv)
        assert code == 2, (label, err)
        assert len(err.strip().splitlines()) == 1 and needle in err and "Traceback" not in err, (label, err)
    changed = tmp_path / "changed.json"
    data = json.loads((saved / "design.json").read_text())
    data["design"]["options"]["control_period_s"] = 0.005
    changed.write_text(json.dumps(data))
    code, _out, err = cli("export", str(changed), "--target", "c", "--out", str(tmp_path / "f"))
    assert code == 2 and "content hash" in err
    assert {p.name: p.read_bytes() for p in saved.iterdir()} == run_before
    assert not any((tmp_path / x).exists() for x in "abcdef")
