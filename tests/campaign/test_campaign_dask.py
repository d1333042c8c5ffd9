"""Campaigns on a real Dask cluster (scheduler + two worker processes started by the fixtures): through
``--scheduler``, with a worker killed mid-chunk, interrupted by SIGINT and resumed, and on a local cluster.
Every check compares with the serial in-process table, bit for bit."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time

import campaign_support as S
import numpy as np
import pandas as pd
import pytest

from manipctl import cli
from manipctl.campaigns.engine import read_manifest, read_results, run_campaign
from manipctl.campaigns.spec import load_campaign

#: Seconds the subprocess tests wait for a chunk to finish / for the interrupted process to exit.
WAIT_S = 180.0


def _each_row_once(table, campaign) -> None:
    keys = list(zip(table["design"], table["scenario"]))
    assert len(keys) == len(set(keys)) == campaign.n_rows
    assert set(keys) == {(d.name, s) for d in campaign.designs for s in range(campaign.n_scenarios)}


def test_campaign_through_scheduler_equals_serial(cluster, tmp_path, serial_reference, capsys):
    path = S.write_campaign(tmp_path)
    c = load_campaign(path)
    code = cli.main(["campaign", str(path), "--out", str(tmp_path / "out"), "--scheduler",
                              cluster.address, "--json"])
    out, err = capsys.readouterr()
    assert code == 0, err
    summary = json.loads(out)
    assert summary["complete"] and summary["done"] == c.n_rows == 40 and summary["computed_chunks"] == 8
    table = read_results(tmp_path / "out")
    _each_row_once(table, c)
    pd.testing.assert_frame_equal(table, serial_reference(c), check_exact=True)
    m = read_manifest(tmp_path / "out")
    assert m["status"] == "complete" and m["campaign_sha256"] == c.sha256 and m["campaign_text"] == path.read_text()
    assert {e["state"] for e in m["chunks"]} == {"done"}
    assert {e["worker"] for e in m["chunks"]} <= set(_worker_addresses(cluster))
    assert m["designs"]["local"]["controller"] == "local" and "certificate_holds" in m["designs"]["local"]
    # a design's warnings (raised on a worker) are in the manifest and printed once by the command
    for name, d in m["designs"].items():
        for text in d["warnings"]:
            assert err.count(f"warning: design {name!r}: {text}") == 1
    # the Parquet dataset reads as a whole with pandas too
    raw = pd.read_parquet(tmp_path / "out" / "chunks")
    assert len(raw) == c.n_rows

    # rerunning the finished campaign computes nothing and changes nothing
    before = {e["id"]: e["sha256"] for e in m["chunks"]}
    code = cli.main(["campaign", str(path), "--out", str(tmp_path / "out"), "--scheduler",
                              cluster.address, "--json"])
    again = json.loads(capsys.readouterr()[0])
    assert code == 0 and again["computed_chunks"] == 0 and again["reused_chunks"] == 8
    assert {e["id"]: e["sha256"] for e in read_manifest(tmp_path / "out")["chunks"]} == before


def _worker_addresses(cluster) -> list[str]:
    with cluster.client() as c:
        return list(c.scheduler_info()["workers"])


def test_worker_killed_mid_chunk_costs_only_a_recomputation(tmp_path_factory, tmp_path, serial_reference, numba_warm):
    """SIGKILL one of two workers while it holds a chunk in progress: the chunk is recomputed by the other
    worker, every scenario is in the table exactly once, and the table equals the serial one."""
    cl = S.DaskCluster(tmp_path_factory.mktemp("dask-kill"), n_workers=2)
    try:
        # longer runs (2 s at a 0.1 ms step, 4 scenarios a chunk) so that a chunk is in progress for a while
        path = S.write_campaign(tmp_path, chunk_size=4, designs=[S.BASE_CAMPAIGN["designs"][0]],
                               simulation={"duration": 2.0, "control_period": 0.001, "step": 0.0001})
        c = load_campaign(path)
        killed = {}
        with cl.client() as client:
            info = client.scheduler_info()["workers"]
            name_of = {addr: w["name"] for addr, w in info.items()}

            def progress(p):
                if p.phase != "chunk" or killed:
                    return
                busy = {a: ks for a, ks in client.processing().items() if any("campaign-chunk" in str(k) for k in ks)}
                if not busy:
                    return
                addr = min(busy)
                done = [e["id"] for e in read_manifest(tmp_path / "out")["chunks"] if e["state"] == "done"]
                # its chunk tasks only: a design or summary task it may hold has no chunk id in its key
                held = [str(k) for k in busy[addr] if "campaign-chunk" in str(k)]
                killed.update(address=addr, tasks=held, done_before=done)
                cl.kill(name_of[addr])

            outcome = run_campaign(c, tmp_path / "out", client=client, progress=progress)
        assert killed, "no worker was found busy with a chunk"
        assert killed["tasks"] and len(killed["done_before"]) < len(outcome.manifest["chunks"])
        assert outcome.complete and outcome.computed_chunks == 5 and not outcome.failed_chunks
        table = read_results(tmp_path / "out")
        _each_row_once(table, c)
        pd.testing.assert_frame_equal(table, serial_reference(c), check_exact=True)
        # the chunks the dead worker held (and had not delivered) were finished by the survivor
        held = {int(t.split("-")[2]) for t in killed["tasks"]} - set(killed["done_before"])
        by_id = {e["id"]: e for e in outcome.manifest["chunks"]}
        assert all(by_id[i]["worker"] != killed["address"] for i in held)
    finally:
        cl.close()


def test_sigint_then_resume_gives_the_identical_table(cluster, tmp_path, serial_reference):
    """A real SIGINT to this process after the second finished chunk: run_campaign cancels the rest,
    keeps the finished chunks, and the rerun computes only the others; the table and every chunk file are
    identical to an uninterrupted run's."""
    path = S.write_campaign(tmp_path, chunk_size=3)
    c = load_campaign(path)
    n_chunks = 14
    count = {"chunks": 0}

    def interrupt(p):
        if p.phase == "chunk":
            count["chunks"] += 1
            if count["chunks"] == 2:
                os.kill(os.getpid(), signal.SIGINT)

    # Python's own SIGINT handler for this test: a process started in the background by a shell without job
    # control (`make test &`) inherits SIGINT ignored, and Python keeps it ignored
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        with pytest.raises(KeyboardInterrupt):
            run_campaign(c, tmp_path / "out", scheduler=cluster.address, progress=interrupt)
    finally:
        signal.signal(signal.SIGINT, previous)
    m = read_manifest(tmp_path / "out")
    done = [e["id"] for e in m["chunks"] if e["state"] == "done"]
    assert m["runs"][-1]["status"] == "interrupted" and m["status"] == "incomplete"
    assert 2 <= len(done) < n_chunks
    outcome = run_campaign(c, tmp_path / "out", scheduler=cluster.address)
    assert outcome.complete and outcome.reused_chunks == len(done) and outcome.computed_chunks == n_chunks - len(done)
    resumed = read_results(tmp_path / "out")
    pd.testing.assert_frame_equal(resumed, serial_reference(c), check_exact=True)
    # an uninterrupted run of the same campaign writes the same files, byte for byte
    full = run_campaign(c, tmp_path / "full", scheduler=cluster.address)
    assert [e["sha256"] for e in full.manifest["chunks"]] == [e["sha256"] for e in outcome.manifest["chunks"]]


def test_cli_sigint_exit_130_and_resume(cluster, tmp_path, serial_reference):
    """The command interrupted with SIGINT by another process exits 130 and says how to resume; the same
    command then finishes the campaign."""
    # 20 chunks of two 2 s runs at a 0.1 ms step (~0.1 s each): the campaign is still running when the
    # first chunk file appears
    path = S.write_campaign(tmp_path, chunk_size=2, designs=[S.BASE_CAMPAIGN["designs"][1]],
                           scenarios=dict(S.BASE_CAMPAIGN["scenarios"], samples=40),
                           simulation={"duration": 2.0, "control_period": 0.001, "step": 0.0001})
    c = load_campaign(path)
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "manipctl.cli", "campaign", str(path), "--out", str(out),
           "--scheduler", cluster.address, "--no-progress"]
    # the command gets the default SIGINT disposition (Python then installs its handler), whatever this
    # process inherited (SIGINT is ignored in processes started in the background without job control)
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    try:
        deadline = time.monotonic() + WAIT_S
        while True:
            assert proc.poll() is None, proc.communicate()
            assert time.monotonic() < deadline, "no chunk finished in time"
            try:
                m = json.loads((out / "manifest.json").read_text())
            except (OSError, ValueError):
                m = None
            if m and any(e["state"] == "done" for e in m["chunks"]):
                break
            time.sleep(0.02)
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=WAIT_S)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 130, err
    assert "rerun the same command to resume" in err
    m = read_manifest(out)
    n_done = sum(e["state"] == "done" for e in m["chunks"])
    assert m["runs"][-1]["status"] == "interrupted" and 1 <= n_done < len(m["chunks"])
    p = subprocess.run([*cmd, "--json"], capture_output=True, text=True, timeout=WAIT_S, check=False)
    assert p.returncode == 0, p.stderr
    assert json.loads(p.stdout)["reused_chunks"] == n_done
    pd.testing.assert_frame_equal(read_results(out), serial_reference(c), check_exact=True)


def test_local_cluster_records_divergence_exit_1(tmp_path, serial_reference, capsys, numba_warm):
    """Without --scheduler a LocalCluster of --workers processes runs the campaign. With a divergence limit
    of 5 mrad the linear baseline (errors ~15-20 mrad here) diverges on every scenario and the robust local
    design (~1 mrad) on none: diverged runs are rows with their status, time and cause, and exit code 1."""
    sim = {"duration": 0.5, "control_period": 0.001, "step": 0.001, "divergence_error": 0.005}
    path = S.write_campaign(tmp_path, simulation=sim, chunk_size=10)
    c = load_campaign(path)
    code = cli.main(["campaign", str(path), "--out", str(tmp_path / "out"), "--workers", "2",
                              "--no-progress"])
    out, err = capsys.readouterr()
    assert code == 1, err
    assert "20 diverged" in out
    table = read_results(tmp_path / "out")
    _each_row_once(table, c)
    pd.testing.assert_frame_equal(table, serial_reference(c), check_exact=True)
    lin = table[table["design"] == "linear"]
    loc = table[table["design"] == "local"]
    assert (lin["status"] == "diverged").all() and (loc["status"] == "ok").all()
    assert lin["message"].str.contains("divergence_error 0.005 rad").all()
    assert np.all((lin["diverged_at"] > 0) & (lin["diverged_at"] < 0.5))
    assert np.all(lin["max_abs_error"] > 0.005) and np.all(loc["diverged_at"].isna())
    assert read_manifest(tmp_path / "out")["runs"][-1]["cluster"] == "local cluster, 2 workers x 1 thread"


def test_a_workers_start_imports_neither_xarray_nor_scipy_optimize(tmp_path, contexts_for):
    """What a worker imports before its first chunk stays light: the campaign engine without xarray and
    pandas (run folders only), a chunk's context (a design) unpickled without scipy.optimize (the design
    methods import it where they run) and without pydantic (the robot files' schema: a Robot unpickles
    without the loader); the warm-up task imports pandas (pyarrow builds tables with it)."""
    import pickle

    from manipctl.campaigns.spec import campaign_from_dict

    ctx = next(iter(contexts_for(campaign_from_dict(S.campaign_data())).values()))
    path = tmp_path / "context.pickle"
    path.write_bytes(pickle.dumps(ctx))
    code = f"""
import pickle, sys
heavy = ("xarray", "pandas", "scipy.optimize", "pydantic")
import manipctl.campaigns.engine as engine
print(sorted(m for m in heavy if m in sys.modules))
ctx = pickle.loads(open({str(path)!r}, "rb").read())
print(type(ctx).__name__, sorted(m for m in heavy if m in sys.modules))
engine._warm_worker()
print(sorted(m for m in heavy if m in sys.modules))
"""
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.split("\n")[:3] == ["[]", "ChunkContext []", "['pandas']"], out


def test_a_local_clusters_worker_exits_without_finalising(tmp_path):
    """The local cluster's workers load manipctl.campaigns.worker (a preload); its exit handler ends the
    process with os._exit(0) after flushing stdout and stderr: output written before is kept, the handlers
    registered before it (here one that would write a file) and the interpreter's finalisation are skipped."""
    from manipctl.campaigns.engine import _close, _connect

    client, cluster, _ = _connect(None, 1, 30.0)
    try:
        loaded = client.run(lambda: "manipctl.campaigns.worker" in sys.modules)
    finally:
        _close(client, cluster)
    assert list(loaded.values()) == [True]

    marker = tmp_path / "finalised"
    code = f"""
import atexit, sys
atexit.register(lambda: open({str(marker)!r}, "w").write("ran"))
from manipctl.campaigns.worker import dask_setup
dask_setup(None)
sys.stdout.write("kept")
sys.stderr.write("kept too")
sys.exit(0)
"""
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert (res.returncode, res.stdout, res.stderr) == (0, "kept", "kept too")
    assert not marker.exists()
