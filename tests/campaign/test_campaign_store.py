"""The campaign folder: corrupt, half-written or missing chunk files are detected by their checksum and
recomputed (only those); leftovers of interrupted atomic writes are ignored; a folder of another campaign
is refused."""

from __future__ import annotations

import json

import campaign_support as S
import pandas as pd
import pytest

from manipctl import cli
from manipctl.errors import ConfigError
from manipctl.campaigns.engine import read_manifest, read_results, run_campaign
from manipctl.campaigns.spec import load_campaign
from manipctl.campaigns.store import chunk_relpath, sha256_file


@pytest.fixture
def finished(cluster, tmp_path, serial_reference):
    """A finished two-design campaign (8 chunks) in tmp_path/out, and its serial reference table."""
    path = S.write_campaign(tmp_path)
    c = load_campaign(path)
    outcome = run_campaign(c, tmp_path / "out", scheduler=cluster.address)
    assert outcome.complete
    return c, tmp_path / "out", serial_reference(c), cluster


def test_corrupt_and_half_written_chunks_are_recomputed(finished):
    c, out, ref, cluster = finished
    m0 = read_manifest(out)
    sums = {e["id"]: e["sha256"] for e in m0["chunks"]}
    f1, f2, f5 = (out / chunk_relpath(i) for i in (1, 2, 5))
    data = bytearray(f1.read_bytes())
    data[len(data) // 2] ^= 0xFF  # one flipped byte in the middle of a page
    f1.write_bytes(bytes(data))
    f2.write_bytes(f2.read_bytes()[: f2.stat().st_size // 2])  # a half-written file
    f5.unlink()  # a lost file
    stray = out / "chunks" / ".chunk-00003.parquet.abc123.tmp"  # leftover of an interrupted atomic write
    stray.write_bytes(b"PAR1 half")
    with pytest.raises(ConfigError, match="checksum mismatch"):
        read_results(out)
    outcome = run_campaign(c, out, scheduler=cluster.address)
    assert sorted(outcome.recomputed) == [1, 2, 5]
    assert outcome.computed_chunks == 3 and outcome.reused_chunks == 5 and outcome.complete
    assert not stray.exists()
    m = read_manifest(out)
    assert {e["id"]: e["sha256"] for e in m["chunks"]} == sums  # byte-identical files again
    assert all(sha256_file(out / e["file"]) == e["sha256"] for e in m["chunks"])
    assert m["runs"][-1]["recomputed"] == [1, 2, 5]
    pd.testing.assert_frame_equal(read_results(out), ref, check_exact=True)


def test_chunk_file_without_manifest_entry_is_recomputed(finished):
    """A crash between the chunk file's rename and the manifest update leaves a file the manifest does not
    count as done: it is recomputed, not trusted."""
    c, out, ref, cluster = finished
    m = json.loads((out / "manifest.json").read_text())
    m["chunks"][4].update(state="pending", sha256=None)
    (out / "manifest.json").write_text(json.dumps(m))
    outcome = run_campaign(c, out, scheduler=cluster.address)
    assert outcome.computed_chunks == 1 and outcome.reused_chunks == 7
    pd.testing.assert_frame_equal(read_results(out), ref, check_exact=True)


def test_folder_of_another_campaign_is_refused(finished, tmp_path, capsys):
    c, out, _, cluster = finished
    other = S.write_campaign(tmp_path, name="other.yaml",
                             scenarios=dict(S.BASE_CAMPAIGN["scenarios"], seed=8))
    argv = ["campaign", str(other), "--out", str(out), "--scheduler", cluster.address, "--no-progress"]
    code = cli.main(argv)
    _, err = capsys.readouterr()
    assert code == 2
    assert "holds results of a different campaign" in err and "--restart" in err
    assert read_manifest(out)["campaign_sha256"] == c.sha256  # untouched
    code = cli.main(argv + ["--restart", "--json"])
    res = json.loads(capsys.readouterr()[0])
    assert code == 0 and res["computed_chunks"] == 8 and res["reused_chunks"] == 0
    assert read_manifest(out)["campaign_sha256"] == load_campaign(other).sha256


def test_unreadable_manifest_is_bad_input(tmp_path):
    (tmp_path / "out").mkdir()
    (tmp_path / "out" / "manifest.json").write_text("{half")
    with pytest.raises(ConfigError, match="unreadable campaign manifest"):
        run_campaign(load_campaign(S.write_campaign(tmp_path)), tmp_path / "out")
