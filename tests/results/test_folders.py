"""Owned output folders: the check before computing, the writer's lock, the folder written as one unit,
digests that tie a run folder's files together, and kill -9 at many points of a run folder's write."""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import textwrap
import time
import warnings
from pathlib import Path

import numpy as np
import pytest

from manipctl.errors import ConfigError
from manipctl.results import read_run, write_run
from manipctl.results.folders import (
    FolderError,
    check_out,
    folder_kind,
    hold,
    lock_path,
    verify_files,
    write_folder,
)
from manipctl.results.store import MANIFEST, METRICS, TIMESERIES
from manipctl.simulation import Scenario, simulate


@pytest.fixture(scope="module")
def two_runs(puma3_model, quick_design):
    a = simulate(puma3_model, quick_design, Scenario(payload=2.0, duration=0.2, seed=1))
    b = simulate(puma3_model, quick_design, Scenario(payload=15.0, duration=0.2, seed=2))
    return a, b


def _siblings(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.parent.iterdir())


# ------------------------------------------------------------------------------------------------
# the check before any computation
# ------------------------------------------------------------------------------------------------
def test_check_out_refuses_every_bad_path_with_one_line(tmp_path):
    (tmp_path / "file.txt").write_text("x")
    (tmp_path / "mine").mkdir()
    (tmp_path / "mine" / "keep.txt").write_text("mine")
    (tmp_path / "camp").mkdir()
    (tmp_path / "camp" / MANIFEST).write_text(json.dumps({"format": "manipctl.campaign/1", "kind": "campaign"}))
    cases = {
        "": "must be a non-empty path",
        "   ": "must be a non-empty path",
        str(tmp_path / "file.txt"): "exists and is not a folder",
        str(tmp_path / "file.txt" / "sub"): "which is a file, not a folder",
        str(tmp_path / "mine"): "exists and is not empty, and it is not a run folder",
        str(tmp_path / "camp"): "is a campaign folder, not a run folder",
    }
    for text, message in cases.items():
        for overwrite in (False, True):
            with pytest.raises(FolderError, match=message) as info:
                check_out(text, "run", overwrite=overwrite)
            assert "\n" not in str(info.value) and str(info.value).startswith("--out: ")
    assert (tmp_path / "mine" / "keep.txt").read_text() == "mine"
    empty = tmp_path / "empty"
    empty.mkdir()
    assert check_out(str(empty), "run") == empty
    assert check_out(str(tmp_path / "new" / "deeper"), "run") == tmp_path / "new" / "deeper"
    assert check_out(None, "run") is None


def test_same_kind_needs_overwrite_and_a_campaign_may_resume(tmp_path, two_runs):
    run = write_run(two_runs[0], tmp_path / "run")
    assert folder_kind(run) == "run"
    with pytest.raises(FolderError, match="exists and is not empty .*use --overwrite"):
        check_out(run, "run")
    assert check_out(run, "run", overwrite=True) == run
    with pytest.raises(FolderError, match="is a run folder, not a campaign folder"):
        check_out(run, "campaign", overwrite=True, resume=True)
    with pytest.raises(FolderError, match="exists and is not empty"):
        write_run(two_runs[1], run, overwrite=False)
    assert read_run(run).scenario["payload"] == 2.0


def test_legacy_folders_are_recognised_by_their_files(tmp_path):
    for kind, name, content in (("certificate", "certificate.json", "{}"), ("study", "verdicts.json", "{}"),
                                ("run", MANIFEST, json.dumps({"package": "manipctl", "scenario": {}})),
                                ("campaign", MANIFEST, json.dumps({"format": "manipctl.campaign/1"}))):
        d = tmp_path / kind
        d.mkdir()
        (d / name).write_text(content)
        assert folder_kind(d) == kind


# ------------------------------------------------------------------------------------------------
# one unit, with digests
# ------------------------------------------------------------------------------------------------
def test_run_folder_records_the_digest_of_every_file_and_read_run_refuses_a_mix(tmp_path, two_runs):
    a = write_run(two_runs[0], tmp_path / "a")
    b = write_run(two_runs[1], tmp_path / "b")
    manifest = json.loads((a / MANIFEST).read_text())
    assert manifest["kind"] == "run"
    assert sorted(manifest["sha256"]) == sorted([TIMESERIES, METRICS])
    assert _siblings(a) == ["a", "b"]  # no temporary folder, no lock left behind
    read_run(a)
    shutil.copy(b / TIMESERIES, a / TIMESERIES)  # the time series of another run
    with pytest.raises(ConfigError, match=r"timeseries\.nc: does not belong to this folder"):
        read_run(a)
    (a / TIMESERIES).unlink()
    with pytest.raises(ConfigError, match=r"timeseries\.nc: missing"):
        read_run(a)
    shutil.copy(b / METRICS, a / METRICS)
    with pytest.raises(ConfigError, match=r"metrics\.json"):
        verify_files(a, manifest)


def test_rewrite_replaces_the_whole_folder_and_a_failure_keeps_the_old_one(tmp_path, two_runs):
    run = write_run(two_runs[0], tmp_path / "run")
    (run / "stray.txt").write_text("from an older writer")
    write_run(two_runs[1], run)
    assert not (run / "stray.txt").exists()  # the folder is replaced as a unit, nothing old stays
    assert read_run(run).scenario["payload"] == 15.0
    before = {p.name: p.read_bytes() for p in run.iterdir()}

    def failing(tmp: Path) -> dict:
        (tmp / TIMESERIES).write_bytes(b"half")
        raise OSError(28, "No space left on device")

    with pytest.raises(OSError, match="No space left"):
        write_folder(run, "run", failing)
    assert {p.name: p.read_bytes() for p in run.iterdir()} == before
    assert _siblings(run) == ["run"]


# ------------------------------------------------------------------------------------------------
# the writer's lock
# ------------------------------------------------------------------------------------------------
_HOLDER = textwrap.dedent("""
    import sys, time
    from manipctl.results.folders import hold
    with hold(sys.argv[1]):
        print("held", flush=True)
        time.sleep(60)
""")


def _start_holder(out: Path) -> subprocess.Popen:
    p = subprocess.Popen([sys.executable, "-c", _HOLDER, str(out)], stdout=subprocess.PIPE, text=True)
    assert p.stdout.readline().strip() == "held"
    return p


def test_second_writer_is_refused_and_a_dead_writers_lock_is_taken_over(tmp_path, two_runs):
    out = tmp_path / "run"
    holder = _start_holder(out)
    try:
        with pytest.raises(FolderError, match=rf"is being written by process {holder.pid} \(lock "):
            write_run(two_runs[0], out)
        assert not out.exists()
    finally:
        os.kill(holder.pid, signal.SIGKILL)
        holder.wait(10)
    assert lock_path(out).exists()  # kill -9: the lock file stays, its flock is gone
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        write_run(two_runs[0], out)
    texts = [str(w.message) for w in caught]
    assert any(f"took over the stale lock of process {holder.pid}" in t for t in texts), texts
    assert not lock_path(out).exists() and read_run(out).scenario["payload"] == 2.0


_HOLDER_WITH_WORKER = textwrap.dedent("""
    import os, sys, time
    from manipctl.results.folders import hold
    with hold(sys.argv[1]):
        pid = os.fork()  # a worker forked while the folder is being written (a figure or design pool)
        if pid == 0:
            os.write(1, b"child running\\n")  # its fork handlers have run (one write: lines do not interleave)
            time.sleep(60)
            os._exit(0)
        os.write(1, f"{pid}\\n".encode())
        time.sleep(60)
""")


def test_a_worker_forked_by_a_killed_writer_does_not_keep_its_lock(tmp_path):
    """kill -9 of a writer whose forked worker is still alive: the next writer takes the lock over at once
    (the worker closed its copy of the lock file after the fork; a flock lives as long as any copy)."""
    out = tmp_path / "study"
    holder = subprocess.Popen([sys.executable, "-c", _HOLDER_WITH_WORKER, str(out)], stdout=subprocess.PIPE,
                              text=True)
    # both lines, in either order: the worker's pid from the writer, and the worker saying it runs (a kill
    # before the worker's fork handlers have run would find the lock still held by its copy, for that moment)
    lines = {holder.stdout.readline().strip() for _ in range(2)}
    assert "child running" in lines, lines
    worker = int((lines - {"child running"}).pop())
    try:
        os.kill(holder.pid, signal.SIGKILL)
        holder.wait(10)
        os.kill(worker, 0)  # the orphaned worker is still alive
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            with hold(out):
                pass
        assert any(f"took over the stale lock of process {holder.pid}" in str(w.message) for w in caught)
    finally:
        os.kill(worker, signal.SIGKILL)


def test_hold_is_reentrant_within_a_process(tmp_path):
    out = tmp_path / "x"
    with hold(out):
        with hold(out):
            assert lock_path(out).exists()
        assert lock_path(out).exists()
    assert not lock_path(out).exists()


def test_read_only_parent_is_refused_before_anything_is_written(read_only_folder, two_runs):
    ro = read_only_folder
    with pytest.raises(FolderError, match=r"--out: cannot write in .*ro: Read-only file system|Permission"):
        write_run(two_runs[0], ro / "run")
    assert list(ro.iterdir()) == []


# ------------------------------------------------------------------------------------------------
# kill -9 at many points: the old complete folder or the new complete one, never a mix
# ------------------------------------------------------------------------------------------------
_WRITER = textwrap.dedent("""
    import time
    from manipctl.results import read_run, write_run
    out, a, b, scratch = {args}
    runs = [read_run(a), read_run(b)]
    write_run(runs[0], scratch)  # warm up (first metrics, lazy imports): the kills land among real writes
    t0 = time.perf_counter()
    write_run(runs[1], scratch)
    READY = f"{{time.perf_counter() - t0:.4f}}"

    def run():
        k = 0
        while True:
            write_run(runs[k % 2], out)
            k += 1
""")


def test_kill_9_while_writing_leaves_the_old_or_the_new_folder_complete(tmp_path, two_runs, fork_server):
    a = write_run(two_runs[0], tmp_path / "src-a")
    b = write_run(two_runs[1], tmp_path / "src-b")
    payloads = {2.0, 15.0}
    rng = np.random.default_rng(20261219)
    out = tmp_path / "target"
    write_run(two_runs[1], out)  # the child's first write (run a) replaces it, its second puts b back, ...
    server = fork_server(_WRITER.format(args=repr((str(out), str(a), str(b), str(tmp_path / "scratch" / "w")))))
    one_write = float(server.ready[0])
    seen = []
    for trial in range(12):
        pid = server.start()  # a forked writer: it starts writing at once
        time.sleep(float(rng.uniform(0.0, 4.0 * one_write)))  # a few writes' worth: before, in and between them
        server.kill(pid)
        back = read_run(out)  # verifies every digest: a mixed folder raises
        manifest = json.loads((out / MANIFEST).read_text())
        assert back.scenario["payload"] in payloads, trial
        assert manifest["scenario"]["payload"] == back.scenario["payload"]
        assert json.loads((out / METRICS).read_text())["n_samples"] == back.metrics()["n_samples"]
        seen.append(back.scenario["payload"])
    print(f"kill -9 while writing ({one_write:.3f} s a write): folder found complete with payloads {seen}")
    # a later writer cleans what the killed ones left (temporary siblings, stale lock)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        write_run(two_runs[1], out)
    assert _siblings(out) == ["scratch", "src-a", "src-b", "target"]
