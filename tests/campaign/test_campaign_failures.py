"""Failures: a chunk task that raises is resubmitted, then marked failed (a rerun retries it); a design that
cannot be built stops the campaign as bad input; manipctl errors inside a chunk are not retried."""

from __future__ import annotations

import campaign_support as S
import pandas as pd
import pytest

from manipctl import cli
from manipctl.errors import SimulationError
from manipctl.campaigns import engine as campaign_module
from manipctl.campaigns.engine import read_manifest, read_results, run_campaign
from manipctl.campaigns.spec import load_campaign


@pytest.fixture
def threaded_client():
    """An in-process Dask cluster (one worker thread), so a test can patch the chunk task."""
    from distributed import Client, LocalCluster

    cluster = LocalCluster(n_workers=1, threads_per_worker=1, processes=False, dashboard_address="127.0.0.1:0")
    client = Client(cluster, set_as_default=False)
    try:
        yield client
    finally:
        client.close()
        cluster.close()


def test_failing_chunk_is_retried_then_marked_failed_and_rerun(threaded_client, tmp_path, monkeypatch,
                                                               serial_reference):
    path = S.write_campaign(tmp_path, designs=[S.BASE_CAMPAIGN["designs"][1]])  # 4 chunks of 5
    c = load_campaign(path)
    real = campaign_module._run_chunk
    log = tmp_path / "calls.txt"  # Dask may pickle the task function by value: count calls in a file

    def flaky(ctx, chunk):
        with open(log, "a") as fh:
            fh.write(f"{chunk.id}\n")
        n_calls = log.read_text().split().count(str(chunk.id))
        if chunk.id == 1 and n_calls == 1:
            raise OSError("transient: disk unplugged")
        if chunk.id == 2:
            raise MemoryError("chunk 2 always fails")
        return real(ctx, chunk)

    monkeypatch.setattr(campaign_module, "_run_chunk", flaky)
    seen = []
    outcome = run_campaign(c, tmp_path / "out", client=threaded_client, max_attempts=2,
                           progress=lambda p: seen.append(p))
    assert not outcome.complete and outcome.failed_chunks == (2,)
    calls = log.read_text().split()
    assert {i: calls.count(str(i)) for i in range(4)} == {0: 1, 1: 2, 2: 2, 3: 1}
    m = read_manifest(tmp_path / "out")
    by_id = {e["id"]: e for e in m["chunks"]}
    assert by_id[1]["state"] == "done" and by_id[1]["attempts"] == 2
    assert by_id[2]["state"] == "failed" and by_id[2]["error"] == "MemoryError: chunk 2 always fails"
    assert m["status"] == "incomplete" and m["runs"][-1]["status"] == "failed"
    last = seen[-1]
    assert (last.done, last.failed, last.remaining, last.total) == (15, 5, 0, 20)
    assert any(p.phase == "retry" and "resubmitted" in p.message for p in seen)

    monkeypatch.setattr(campaign_module, "_run_chunk", real)
    again = run_campaign(c, tmp_path / "out", client=threaded_client)
    assert again.complete and again.computed_chunks == 1 and again.reused_chunks == 3
    pd.testing.assert_frame_equal(read_results(tmp_path / "out"), serial_reference(c), check_exact=True)


def test_manipctl_error_in_a_chunk_is_not_retried(threaded_client, tmp_path, monkeypatch):
    path = S.write_campaign(tmp_path, designs=[S.BASE_CAMPAIGN["designs"][1]])
    log = tmp_path / "calls.txt"

    def broken(ctx, chunk):
        with open(log, "a") as fh:
            fh.write(f"{chunk.id}\n")
        raise SimulationError("simulation loop failed: boom")

    monkeypatch.setattr(campaign_module, "_run_chunk", broken)
    with pytest.raises(SimulationError, match="boom"):
        run_campaign(load_campaign(path), tmp_path / "out", client=threaded_client)
    calls = log.read_text().split()
    assert calls and len(calls) == len(set(calls))  # no chunk ran twice
    m = read_manifest(tmp_path / "out")
    assert m["runs"][-1]["status"].startswith("error: SimulationError")


def test_design_that_cannot_be_built_is_bad_input(cluster, tmp_path, capsys):
    """A 0-200 kg design range makes some b_i^min <= 0: DesignError from the worker -> exit 2."""
    designs = [{"name": "heavy", "controller": "local", "payload_range": [0.0, 200.0]}]
    path = S.write_campaign(tmp_path, designs=designs)
    code = cli.main(["campaign", str(path), "--out", str(tmp_path / "out"), "--scheduler",
                              cluster.address, "--no-progress"])
    _, err = capsys.readouterr()
    assert code == 2, err
    assert "b_i^min <= 0" in err and "Traceback" not in err
    assert read_manifest(tmp_path / "out")["totals"]["chunks_done"] == 0
