"""Faults and nonsense on the command line: exit codes, one-line messages, and the folder's contents after
the fault (nothing lost, nothing mixed). One test per finding of the attack on the CLI (docs/cli.md)."""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import textwrap
import threading
import time
from pathlib import Path

import numpy as np
import pytest
import yaml

import manipctl.cli.design as cli_design
import manipctl.cli.model as cli_model
import manipctl.cli.simulate as cli_simulate
from manipctl.description import load_robot, robot_to_dict
from manipctl.results import read_run
from manipctl.results.folders import lock_path

SIM = ["simulate", "planar2", "--controller", "linear", "--duration", "0.2", "--samples", "200"]



def one_error_line(err: str) -> str:
    lines = [ln for ln in err.splitlines() if not ln.startswith("warning:")]
    assert len(lines) == 1, err
    assert lines[0].startswith("error: "), err
    assert "Traceback" not in err
    return lines[0]


@pytest.fixture
def no_computation(monkeypatch):
    """Fail the test if a design is built (the checks must come before any computation)."""
    def boom(*a, **k):
        raise AssertionError("computed before the output folder was checked")

    for module in (cli_simulate, cli_design):  # the commands that design: simulate, design, eta-table
        monkeypatch.setattr(module, "build_design", boom)


def _tree(folder: Path) -> dict:
    return {p.relative_to(folder).as_posix(): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


def _campaign_folder(tmp_path: Path) -> Path:
    camp = tmp_path / "camp"
    (camp / "chunks").mkdir(parents=True)
    (camp / "manifest.json").write_text(json.dumps({"format": "manipctl.campaign/1", "kind": "campaign",
                                                    "chunks": []}))
    (camp / "chunks" / "chunk-00000.parquet").write_bytes(b"PAR1 results")
    return camp


# ------------------------------------------------------------------------------------------------
# finding 1: output folders are owned, checked before computing
# ------------------------------------------------------------------------------------------------
def test_simulate_never_writes_into_a_campaign_folder_even_with_overwrite(tmp_path, cli, no_computation):
    camp = _campaign_folder(tmp_path)
    before = _tree(camp)
    for extra in ([], ["--overwrite"]):
        code, _, err = cli(*SIM, "--out", camp, *extra)
        assert code == 2
        assert "is a campaign folder, not a run folder" in one_error_line(err)
    assert _tree(camp) == before


def test_simulate_refuses_a_foreign_non_empty_folder_and_an_empty_path(tmp_path, cli, no_computation):
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "notes.txt").write_text("keep")
    for extra in ([], ["--overwrite"]):
        code, _, err = cli(*SIM, "--out", mine, *extra)
        assert code == 2 and "exists and is not empty, and it is not a run folder" in one_error_line(err)
    assert _tree(mine) == {"notes.txt": b"keep"}
    code, _, err = cli(*SIM, "--out", "")
    assert code == 2 and "--out: must be a non-empty path" in one_error_line(err)
    here = os.getcwd()
    os.chdir(mine)
    try:
        for text in (".", "..", str(mine)):
            code, _, err = cli(*SIM, "--out", text, "--overwrite")
            assert code == 2 and "is the current folder or contains it" in one_error_line(err)
    finally:
        os.chdir(here)
    assert _tree(mine) == {"notes.txt": b"keep"}


def test_out_at_a_file_under_a_file_or_read_only_is_refused_before_the_simulation(tmp_path, cli, no_computation,
                                                                                  read_only_folder):
    f = tmp_path / "file.txt"
    f.write_text("x")
    code, _, err = cli(*SIM, "--out", f)
    assert code == 2 and "exists and is not a folder" in one_error_line(err)
    code, _, err = cli(*SIM, "--out", f / "run")
    assert code == 2 and "which is a file, not a folder" in one_error_line(err)
    assert f.read_text() == "x"
    ro = read_only_folder
    code, _, err = cli(*SIM, "--out", ro / "run")
    assert code == 2 and f"--out: cannot write in {ro}" in one_error_line(err)
    assert list(ro.iterdir()) == []


def test_simulate_replaces_its_own_run_folder_only_with_overwrite(tmp_path, cli):
    out = tmp_path / "run"
    code, _, _ = cli(*SIM, "--out", out, "--payload", "0.5")
    assert code == 0 and read_run(out).scenario["payload"] == 0.5
    code, _, err = cli(*SIM, "--out", out, "--payload", "1.5")
    assert code == 2 and "use --overwrite" in one_error_line(err)
    assert read_run(out).scenario["payload"] == 0.5
    code, _, _ = cli(*SIM, "--out", out, "--payload", "1.5", "--overwrite")
    assert code == 0 and read_run(out).scenario["payload"] == 1.5
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run"]


# ------------------------------------------------------------------------------------------------
# finding 2: a run folder is one unit: kill -9 of `simulate --out` at many points
# ------------------------------------------------------------------------------------------------
_SIM_SETUP = textwrap.dedent("""
    import contextlib, io
    from manipctl.cli import main
    OUT = {out!r}

    def run(payload):
        argv = ["simulate", "planar2", "--controller", "linear", "--duration", "0.2", "--samples", "200",
                "--payload", payload, "--out", OUT, "--overwrite"]
        with contextlib.redirect_stdout(io.StringIO()):
            code = main(argv)
        if code != 0:
            raise SystemExit(code)

    run("0.5")  # the first folder, and the warm-up (kernels loaded, as in any process that ran once)
""")


def test_kill_9_of_simulate_out_at_random_points_leaves_old_or_new_never_a_mix(tmp_path, fork_server):
    out = tmp_path / "run"
    server = fork_server(_SIM_SETUP.format(out=str(out)))
    assert read_run(out).scenario["payload"] == 0.5
    # one whole `simulate --out` in a forked child (imports done): the kills are spread over it
    t0 = time.perf_counter()
    pid = server.start("1.5")
    assert server.wait(pid) == 0
    span = time.perf_counter() - t0
    assert read_run(out).scenario["payload"] == 1.5
    rng = np.random.default_rng(20261219)
    found = []
    for trial in range(10):
        payload = ("1.5", "0.5")[trial % 2]
        pid = server.start(payload)
        time.sleep(float(rng.uniform(0.0, 1.5 * span)))  # some land after the command's end
        server.kill(pid)
        back = read_run(out)  # every digest verified: a mix raises
        manifest = json.loads((out / "manifest.json").read_text())
        assert manifest["scenario"]["payload"] == back.scenario["payload"] in (0.5, 1.5), trial
        assert json.loads((out / "metrics.json").read_text()) == back.metrics()
        found.append(back.scenario["payload"])
    print(f"kill -9 of simulate --out over {span:.2f} s: folder found complete with payloads {found}")
    assert sorted(p.name for p in tmp_path.iterdir() if not p.name.startswith(".run.")) == ["run"]


_STUDY_SETUP = textwrap.dedent("""
    import contextlib, io
    from manipctl.cli import main
    OUT, FILES = {out!r}, {files!r}

    def run(which):
        with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):
            code = main(["study", FILES[which], "--out", OUT, "--no-progress", "--overwrite"])
        if code != 0:
            raise SystemExit(code)

    run("a")  # the first folder, and the warm-up (imports, kernels, matplotlib)
""")


def _study_variant(out: Path) -> str:
    """'a' or 'b': which study the complete folder ``out`` holds (every file verified by its digest)."""
    from manipctl.results.folders import verify_files

    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["kind"] == "study"
    verify_files(out, manifest)  # a file of another write, or a missing one, raises
    html = (out / "report.html").read_text(encoding="utf-8")
    found = [v for v in ("a", "b") if f"variant {v} of the kill test" in html]
    assert len(found) == 1, found
    return found[0]


def test_kill_9_of_study_out_at_random_points_leaves_old_or_new_never_a_mix(tmp_path, fork_server):
    """The same for a study (the reproduction's writer): kill -9 at random points of `study --out
    --overwrite` between two studies leaves one of them complete, every file matching its manifest."""
    files = {}
    for v in ("a", "b"):
        files[v] = str(_study(tmp_path, title=f"variant {v} of the kill test"))
        Path(files[v]).rename(tmp_path / f"study_{v}.yaml")
        files[v] = str(tmp_path / f"study_{v}.yaml")
    out = tmp_path / "out"
    server = fork_server(_STUDY_SETUP.format(out=str(out), files=files))
    assert _study_variant(out) == "a"
    t0 = time.perf_counter()
    pid = server.start("b")
    assert server.wait(pid) == 0
    span = time.perf_counter() - t0
    assert _study_variant(out) == "b"
    rng = np.random.default_rng(20261223)
    found = []
    for trial in range(8):
        pid = server.start(("a", "b")[trial % 2])
        time.sleep(float(rng.uniform(0.0, 1.5 * span)))
        server.kill(pid)
        found.append(_study_variant(out))
    print(f"kill -9 of study --out over {span:.2f} s: folder found complete with {found}")
    # the next complete write removes what the killed ones left beside the folder (temporary siblings, lock)
    pid = server.start("a")
    assert server.wait(pid) == 0 and _study_variant(out) == "a"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out", "study_a.yaml", "study_b.yaml"]


# ------------------------------------------------------------------------------------------------
# finding 3: a full disk is an error, not a crash
# ------------------------------------------------------------------------------------------------
@pytest.fixture
def small_fs(tmp_path):
    mnt = tmp_path / "small"
    mnt.mkdir()
    if os.geteuid() != 0 or subprocess.run(["mount", "-t", "tmpfs", "-o", "size=640k", "tmpfs", str(mnt)],
                                           capture_output=True).returncode != 0:
        pytest.skip("needs root to mount a small tmpfs (a monkeypatched ENOSPC is tested in tests/results)")
    yield mnt
    subprocess.run(["umount", str(mnt)], check=False)


def test_full_disk_exits_2_with_one_line_and_keeps_the_old_folder(tmp_path, small_fs, cli):
    code, _, _ = cli(*SIM, "--out", tmp_path / "old")
    assert code == 0
    old = small_fs / "run"
    shutil.copytree(tmp_path / "old", old)  # the previous run, on the small file system
    before = _tree(old)
    for args in ([*SIM, "--out", old, "--overwrite"], [*SIM, "--duration", "2", "--out", small_fs / "new"]):
        p = subprocess.run([sys.executable, "-m", "manipctl.cli", *map(str, args)], capture_output=True, text=True,
                           timeout=300)
        assert p.returncode == 2, (p.returncode, p.stderr)  # not 139 (the HDF5 segmentation fault)
        line = one_error_line(p.stderr)
        assert "No space left on device" in line and "[errno 28]" in line
    assert _tree(old) == before and read_run(old).scenario == read_run(tmp_path / "old").scenario
    assert sorted(p.name for p in small_fs.iterdir()) == ["run"]  # no temporary folder, no lock, no "new"


# ------------------------------------------------------------------------------------------------
# finding 4: --debug shows the real traceback
# ------------------------------------------------------------------------------------------------
def test_debug_prints_the_traceback_of_the_error(cli, monkeypatch):
    code, _, err = cli("--debug", *SIM, "--seed=-5")
    assert code == 2 and "Traceback (most recent call last)" in err and "ConfigError" in err
    assert "NoneType: None" not in err

    def broken(args):
        raise RuntimeError("a bug")

    monkeypatch.setattr(cli_model, "cmd_robots", broken)
    code, _, err = cli("robots")
    assert code == 3 and err == "internal error: RuntimeError: a bug (run with --debug for the traceback)\n"
    code, _, err = cli("robots", "--debug")
    assert code == 3 and "Traceback (most recent call last)" in err and ", in broken\n" in err
    assert err.rstrip().endswith("RuntimeError: a bug") and "NoneType: None" not in err


# ------------------------------------------------------------------------------------------------
# finding 5: bad input exits 2 naming the field, before anything runs
# ------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("extra, message", [
    (["--seed=-5"], "--seed: must be an integer in [0, 9223372036854775807] (got -5)"),
    (["--poles=-1e300,-150,-250"], "--poles: must be in [-100000, -0.001] (got -1e+300)"),
    (["--duration", "1e300"], "--duration: must be in (0, 3600] (got 1e+300)"),
    (["--samples", "1000000000000"], "--samples: must be an integer in [100, 1000000] (got 1000000000000)"),
    (["--coordinator-period", "100", "--duration", "1"], "--coordinator-period (coordinator_period): must be in"),
    (["--coordinator-period", "0.5", "--duration", "0.2"], "must not exceed the run's duration"),
    (["--payload", "1e300"], "--payload: must be in [0, 10000] (got 1e+300)"),
])
def test_out_of_range_options_exit_2_before_computing(cli, no_computation, extra, message):
    code, _, err = cli(*SIM, *extra)
    assert code == 2 and message in one_error_line(err)


def test_empty_list_items_are_errors(cli):
    code, _, err = cli("dynamics", "puma3", "--q", "0,,0,0")
    assert code == 2 and "--q: empty value in the comma-separated list (got '0,,0,0')" in one_error_line(err)


def _study(tmp_path: Path, **changes) -> Path:
    data = {"id": 44, "name": "faults", "title": "t", "robot": "planar2", "horizon": 0.2,
            "cases": {"linear": {"controller": "linear", "loads": [1.0]}}}
    data.update(changes)
    p = tmp_path / "study.yaml"
    p.write_text(yaml.safe_dump(data), encoding="utf-8")
    return p


def test_study_file_horizon_1e308_and_deep_nesting_exit_2(tmp_path, cli):
    code, _, err = cli("study", _study(tmp_path, horizon=1e308), "--out", tmp_path / "o", "--no-progress")
    assert code == 2 and "horizon: must be <= 3600 (got 1e+308)" in err and "Traceback" not in err
    deep = tmp_path / "deep.yaml"
    deep.write_text("a: " + "[" * 100000 + "]" * 100000 + "\n")
    code, _, err = cli("study", deep, "--out", tmp_path / "o2", "--no-progress")
    assert code == 2 and "nesting deeper than 64 levels" in one_error_line(err) and str(deep) in err
    assert not (tmp_path / "o").exists() and not (tmp_path / "o2").exists()


def _campaign(tmp_path: Path, scenarios: dict) -> Path:
    data = {"name": "faults", "robot": "planar2", "design_samples": 200, "chunk_size": 5,
            "designs": [{"name": "linear", "controller": "linear"}], "scenarios": scenarios,
            "simulation": {"duration": 0.2, "control_period": 0.001, "step": 0.001},
            "metrics": ["max_abs_error"]}
    p = tmp_path / "campaign.yaml"
    p.write_text(yaml.safe_dump(data), encoding="utf-8")
    return p


@pytest.mark.parametrize("scenarios, message", [
    ({"payload": {"linspace": [0.0, 2.0, 1000000000]}}, "scenarios.payload.linspace: n must be <= 100000"),
    ({"samples": 1000000000000, "payload": {"uniform": [0.0, 2.0]}}, "scenarios.samples: must be an integer <= "),
])
def test_campaign_sizes_are_capped(tmp_path, cli, scenarios, message):
    code, _, err = cli("campaign", _campaign(tmp_path, scenarios), "--out", tmp_path / "c", "--no-progress")
    assert code == 2 and message in err and "Traceback" not in err and "MemoryError" not in err
    assert not (tmp_path / "c").exists()


def _robot_file(tmp_path: Path, change) -> Path:
    d = robot_to_dict(load_robot("planar2"))
    change(d)
    p = tmp_path / "robot.yaml"
    p.write_text(yaml.safe_dump(d), encoding="utf-8")
    return p


def test_robot_file_gear_ratio_1e300_is_refused_by_the_schema(tmp_path, cli):
    def big(d):
        d["joints"][0]["motor"]["gear_ratio"] = 1e300

    f = _robot_file(tmp_path, big)
    for argv in (["describe", f], ["design", f, "--controller", "linear", "--samples", "200"]):
        code, _, err = cli(*argv)
        assert code == 2
        assert f"{f}: joints[0].motor.gear_ratio: must be <= 10000" in one_error_line(err)


# ------------------------------------------------------------------------------------------------
# finding 6: resource exhaustion
# ------------------------------------------------------------------------------------------------
def test_describe_reads_at_most_the_cap_of_an_endless_input(tmp_path, cli):
    code, _, err = cli("describe", "/dev/zero")
    assert code == 2 and "/dev/zero: larger than 1048576 bytes" in one_error_line(err)
    fifo = tmp_path / "endless.yaml"
    os.mkfifo(fifo)
    stop = threading.Event()

    def feed():
        try:
            with open(fifo, "wb") as fh:
                while not stop.is_set():
                    fh.write(b"# comment line\n" * 4096)
        except (BrokenPipeError, OSError):
            pass

    t = threading.Thread(target=feed, daemon=True)
    t.start()
    try:
        t0 = time.perf_counter()
        code, _, err = cli("describe", fifo)
        assert time.perf_counter() - t0 < 30
    finally:
        stop.set()
    assert code == 2 and f"{fifo}: larger than 1048576 bytes" in one_error_line(err)


def test_fifty_joints_are_refused_and_corners_are_no_longer_exponential(tmp_path, cli):
    def fifty(d):
        j = d["joints"][1]
        d["joints"] = [dict(j, name=f"j{i}") for i in range(50)]

    code, _, err = cli("design", _robot_file(tmp_path, fifty), "--controller", "linear")
    assert code == 2 and "joints: at most 12 joints are supported (got 50)" in one_error_line(err)
    from manipctl.decomposition.region import SAMPLED_CORNERS, OperatingRegion

    n = 20
    box = np.tile([-1.0, 1.0], (n, 1))
    reg = OperatingRegion(q=box, qd=box, qdd=box, payload=(0.0, 1.0))
    t0 = time.perf_counter()
    corners = reg.corners(np.random.default_rng(0))
    assert corners.shape == (2 * SAMPLED_CORNERS, 3 * n + 1) and time.perf_counter() - t0 < 5
    assert np.all(np.abs(corners[:, :n]) == 1.0)  # every row is a corner of the angle box
    small = OperatingRegion(q=box[:3], qd=box[:3], qdd=box[:3], payload=(0.0, 1.0))
    assert small.corners(np.random.default_rng(0)).shape == (2 * 2**3, 10)  # all of them, as before


# ------------------------------------------------------------------------------------------------
# finding 7: physical nonsense is flagged
# ------------------------------------------------------------------------------------------------
def test_payload_outside_the_design_range_runs_but_says_so(cli, tmp_path):
    code, out, err = cli("simulate", "puma3-hd", "--controller", "local", "--payload", "25",
                         "--duration", "0.2", "--samples", "200", "--json", "--out", tmp_path / "run")
    d = json.loads(out)
    saved = json.loads((tmp_path / "run" / "manifest.json").read_text())["flags"]
    assert saved["payload_outside_design_range"] is True and saved["certificate_applies"] is False
    assert code in (0, 1)
    assert d["payload_outside_design_range"] is True and d["design_payload_range"] == [0.0, 2.5]
    assert d["certificate_applies"] is False and d["certificate_holds"] is None
    assert "warning: payload 25 kg is outside the design's payload range [0, 2.5] kg" in err


def test_voltage_beyond_the_drive_rating_is_flagged(cli):
    code, out, err = cli("simulate", "puma3", "--controller", "linear", "--payload", "1000",
                         "--duration", "0.2", "--samples", "200", "--json")
    d = json.loads(out)
    over = d["beyond_drive_rating"]["voltage"]
    assert over and all(max(d["max_abs_voltage"][d["joints"].index(j)], 0) > 40.0 for j in over)
    assert "beyond the drive's voltage rating" in err and d["payload_outside_design_range"] is True


def test_eta_table_of_a_controller_without_certificate_is_bad_input(cli, no_computation):
    code, _, err = cli("eta-table", "puma3", "--controller", "linear")
    assert code == 2 and "--controller linear: has no robust certificate" in one_error_line(err)


def test_dynamics_json_is_strict_with_a_status_for_non_finite_values(cli):
    code, out, err = cli("dynamics", "planar2", "--q", "0,0", "--qd", "1e200,1e200", "--json")

    def no_constants(name):
        raise AssertionError(f"non-JSON token {name}")

    d = json.loads(out, parse_constant=no_constants)
    assert code == 1 and d["status"] == "non-finite" and d["non_finite"]
    assert "warning: dynamics:" in err
    code, out, _ = cli("dynamics", "planar2", "--q", "0,0", "--json")
    assert code == 0 and json.loads(out, parse_constant=no_constants)["status"] == "ok"


# ------------------------------------------------------------------------------------------------
# finding 8: processes, concurrent writers, chunks, schedulers
# ------------------------------------------------------------------------------------------------
def _children(pid: int) -> set[int]:
    out = set()
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            try:
                stat = (d / "stat").read_text()
            except OSError:
                continue
            if int(stat.rsplit(")", 1)[1].split()[1]) == pid:
                out.add(int(d.name))
    return out


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state not in ("Z", "X")


_POOL_PARENT = textwrap.dedent("""
    import time
    from manipctl.report.reproduce import _FigurePool
    with _FigurePool(2) as pool:
        print("up", flush=True)
        time.sleep(120)
""")

_CLUSTER_PARENT = textwrap.dedent("""
    import time
    from manipctl.campaigns.engine import _connect
    client, cluster, _ = _connect(None, 1, 30.0)
    print("up", flush=True)
    time.sleep(120)
""")


@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="needs /proc")
@pytest.mark.parametrize("script", [_POOL_PARENT, _CLUSTER_PARENT], ids=["figure-workers", "dask-cluster"])
def test_kill_9_of_the_parent_leaves_no_worker_process(script):
    p = subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE, stderr=subprocess.DEVNULL,
                         text=True)
    try:
        assert p.stdout.readline().strip() == "up"
        kids = _children(p.pid)
        kids |= {g for k in kids for g in _children(k)}
        assert kids, "no worker processes were started"
    finally:
        os.kill(p.pid, signal.SIGKILL)
        p.wait(10)
    deadline = time.time() + 20
    while time.time() < deadline and any(_alive(k) for k in kids):
        time.sleep(0.2)
    survivors = [k for k in kids if _alive(k)]
    for k in survivors:
        os.kill(k, signal.SIGKILL)
    assert not survivors


def test_campaign_into_a_folder_whose_manifest_was_removed_is_refused(tmp_path, cli):
    camp = _campaign_folder(tmp_path)
    (camp / "manifest.json").unlink()
    before = _tree(camp)
    f = _campaign(tmp_path, {"samples": 5, "payload": {"uniform": [0.0, 2.0]}})
    for extra in ([], ["--overwrite"]):
        code, _, err = cli("campaign", f, "--out", camp, "--no-progress", *extra)
        assert code == 2 and "exists and is not empty, and it is not a campaign folder" in one_error_line(err)
    assert _tree(camp) == before


def test_chunk_files_not_listed_as_done_are_removed_never_read(tmp_path):
    from manipctl.campaigns.engine import _remove_unlisted_chunks

    camp = _campaign_folder(tmp_path)
    (camp / "chunks" / "chunk-00001.parquet").write_bytes(b"listed")
    manifest = {"chunks": [{"id": 0, "file": "chunks/chunk-00000.parquet", "state": "pending"},
                           {"id": 1, "file": "chunks/chunk-00001.parquet", "state": "done"}]}
    assert _remove_unlisted_chunks(camp, manifest) == ["chunk-00000.parquet"]
    assert sorted(p.name for p in (camp / "chunks").iterdir()) == ["chunk-00001.parquet"]


_HOLD = textwrap.dedent("""
    import sys, time
    from manipctl.results.folders import hold
    with hold(sys.argv[1]):
        print("held", flush=True)
        time.sleep(60)
""")


def test_a_second_writer_on_one_folder_is_refused_with_one_line(tmp_path, cli, no_computation):
    out = tmp_path / "c"
    holder = subprocess.Popen([sys.executable, "-c", _HOLD, str(out)], stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "held"
        f = _campaign(tmp_path, {"samples": 5, "payload": {"uniform": [0.0, 2.0]}})
        code, _, err = cli("campaign", f, "--out", out, "--no-progress")
        assert code == 2
        assert f"--out: {out} is being written by process {holder.pid} (lock {lock_path(out)})" in one_error_line(err)
        code, _, err = cli(*SIM, "--out", out)
        assert code == 2 and f"being written by process {holder.pid}" in one_error_line(err)
    finally:
        os.kill(holder.pid, signal.SIGKILL)
        holder.wait(10)
    assert not out.exists()


def test_campaign_report_is_refused_while_the_campaign_is_being_written(tmp_path, cli):
    out = tmp_path / "c"
    out.mkdir()
    holder = subprocess.Popen([sys.executable, "-c", _HOLD, str(out)], stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "held"
        code, _, err = cli("campaign-report", out)
        assert code == 2
        assert f"is being written by process {holder.pid}" in one_error_line(err)
    finally:
        os.kill(holder.pid, signal.SIGKILL)
        holder.wait(10)
    assert sorted(p.name for p in out.iterdir()) == []


def test_scheduler_that_is_not_an_address_is_one_line(tmp_path, cli):
    f = _campaign(tmp_path, {"samples": 5, "payload": {"uniform": [0.0, 2.0]}})
    code, _, err = cli("campaign", f, "--out", tmp_path / "c", "--scheduler", "not a url", "--no-progress")
    assert code == 2
    assert one_error_line(err) == ("error: --scheduler: not a scheduler address (expected tcp://HOST:PORT, got "
                                   "'not a url')")
    assert not (tmp_path / "c").exists()


def test_study_into_an_older_study_folder_keeps_nothing_of_the_old_one(tmp_path, cli):
    out = tmp_path / "study"
    (out / "runs" / "old-run").mkdir(parents=True)
    (out / "runs" / "old-run" / "metrics.json").write_text("{}")
    (out / "verdicts.json").write_text("{}")
    (out / "manifest.json").write_text(json.dumps({"kind": "study"}))
    f = _study(tmp_path)
    code, _, err = cli("study", f, "--out", out, "--no-progress")
    assert code == 2 and "use --overwrite" in one_error_line(err)
    code, _, err = cli("study", f, "--out", out, "--no-progress", "--overwrite")
    assert code == 0, err
    assert not (out / "runs" / "old-run").exists()
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["kind"] == "study" and "report.html" in manifest["sha256"]
    from manipctl.results.folders import verify_files

    verify_files(out, manifest)
    runs = [p for p in (out / "runs").iterdir()]
    assert runs and all(json.loads((r / "manifest.json").read_text())["kind"] == "run" for r in runs)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["study", "study.yaml"]


def test_torque_and_payload_beyond_the_arms_rating_are_flagged(cli, tmp_path):
    # puma3 at the thesis's 20 kg: the shoulder motor holds about 1.1 N m against its 0.9 N m rating, and
    # 20 kg is beyond the PUMA's rated 2.5 kg; the drive is not limited (the rating is reported, not enforced)
    code, out, err = cli("simulate", "puma3", "--controller", "linear", "--payload", "20",
                         "--duration", "0.2", "--samples", "200", "--json", "--out", tmp_path / "run")
    d = json.loads(out)
    rating = d["drive_rating"]
    assert rating["torque_rating"] == [0.9, 0.9, 0.9]
    shoulder = d["joints"].index("shoulder")
    assert rating["max_abs_torque"][shoulder] == pytest.approx(0.228 * rating["max_abs_current"][shoulder])
    assert rating["max_abs_torque"][shoulder] > 0.9 and d["beyond_drive_rating"]["torque"] == ["shoulder"]
    assert d["payload_beyond_rating"] is True and d["rated_payload"] == 2.5
    assert d["current_limit_exceeded"] is False  # flagged, not enforced
    assert "beyond the motor's rating on shoulder" in err and "beyond the arm's rated payload 2.5 kg" in err
    saved = json.loads((tmp_path / "run" / "manifest.json").read_text())["flags"]
    assert saved["payload_beyond_rating"] is True and saved["beyond_drive_rating"]["torque"] == ["shoulder"]
    code, out, err = cli("simulate", "puma3", "--controller", "linear", "--payload", "2.5",
                         "--duration", "0.2", "--samples", "200", "--json")
    d = json.loads(out)  # at the rated payload: within both ratings
    assert d["payload_beyond_rating"] is False and d["beyond_drive_rating"]["torque"] == []
    assert "rated payload" not in err and "motor's rating" not in err
