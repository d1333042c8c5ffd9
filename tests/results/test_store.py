"""Run folders: NetCDF round trip, manifest, metrics, and atomic writes."""

from __future__ import annotations

import json

import numpy as np
import pytest
import xarray as xr
from simulation_support import LinearDesign

import manipctl
from manipctl.results import read_run, write_run
from manipctl.results.metrics import compute_metrics
from manipctl.results.store import (
    MANIFEST,
    METRICS,
    TIMESERIES,
    atomic_write,
    atomic_write_json,
)
from manipctl.simulation import Scenario, simulate


@pytest.fixture(scope="module")
def result(puma3_model, quick_design):
    return simulate(puma3_model, quick_design, Scenario(payload=7.0, duration=0.3, noise_q=1e-5, seed=9))


def test_netcdf_round_trip(tmp_path, result):
    folder = write_run(result, tmp_path / "run")
    assert sorted(p.name for p in folder.iterdir()) == sorted([TIMESERIES, MANIFEST, METRICS])
    back = read_run(folder)
    xr.testing.assert_equal(back.dataset, result.dataset)
    for v in result.dataset.data_vars:
        np.testing.assert_array_equal(back[v], result[v])  # bit for bit
        assert back.dataset[v].attrs["units"] == result.dataset[v].attrs["units"]
    assert back.joints == ["waist", "shoulder", "elbow"]
    assert (back.status, back.message, back.seed, back.diverged_at) == ("ok", "", 9, None)
    assert Scenario.from_dict(back.scenario) == Scenario(payload=7.0, duration=0.3, noise_q=1e-5, seed=9)
    assert back.metrics() == compute_metrics(result)
    manifest = json.loads((folder / MANIFEST).read_text())
    assert manifest["version"] == manipctl.__version__ and manifest["robot"]["name"] == "puma3"
    assert manifest["design"]["controller"] == "linear"
    assert json.loads((folder / METRICS).read_text()) == compute_metrics(result)
    # the NetCDF file alone describes its run
    with xr.open_dataset(folder / TIMESERIES, engine="h5netcdf") as ds:
        assert ds.attrs["status"] == "ok" and json.loads(ds.attrs["scenario"])["payload"] == 7.0


def test_diverged_run_round_trip(tmp_path, puma3_model, quick_design):
    bad = LinearDesign(K_blocks=-0.3 * quick_design.K_blocks)
    res = simulate(puma3_model, bad, Scenario(payload=10.0))
    assert res.status == "diverged"
    back = read_run(write_run(res, tmp_path / "div"))
    assert (back.status, back.message, back.diverged_at) == (res.status, res.message, res.diverged_at)
    assert len(back.time) == len(res.time) < 3001
    manifest = json.loads((tmp_path / "div" / MANIFEST).read_text())
    assert manifest["status"] == "diverged" and manifest["diverged_at"] == res.diverged_at


def test_failing_write_leaves_the_old_file_intact(tmp_path, result, monkeypatch):
    folder = write_run(result, tmp_path / "run")
    old = {name: (folder / name).read_bytes() for name in (TIMESERIES, MANIFEST, METRICS)}

    def broken_to_netcdf(self, path=None, *args, **kwargs):
        if path is not None:  # (the store builds the file in memory: path is None there)
            with open(path, "wb") as fh:  # half a file, then the disk fills up
                fh.write(b"\x89HDF\r\n\x1a\n" + b"\0" * 100)
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(xr.Dataset, "to_netcdf", broken_to_netcdf)
    other = result  # same run, a second write over the folder
    with pytest.raises(OSError, match="No space left"):
        write_run(other, folder)
    for name, data in old.items():
        assert (folder / name).read_bytes() == data, name
    assert sorted(p.name for p in folder.iterdir()) == sorted(old)  # no temporary file left behind
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run"]  # nor a temporary folder, nor the lock
    read_run(folder)  # still readable


def test_atomic_write_replaces_only_on_success(tmp_path):
    target = tmp_path / "m.json"
    atomic_write_json(target, {"a": 1.0, "nan": float("nan")})
    assert json.loads(target.read_text()) == {"a": 1.0, "nan": None}  # strict JSON

    def half(tmp):
        tmp.write_text('{"a": 2')
        raise RuntimeError("interrupted")

    with pytest.raises(RuntimeError, match="interrupted"):
        atomic_write(target, half)
    assert json.loads(target.read_text()) == {"a": 1.0, "nan": None}
    assert [p.name for p in tmp_path.iterdir()] == ["m.json"]


def test_atomic_write_gives_ordinary_file_mode(tmp_path):
    import os

    from manipctl.results.store import atomic_write_text

    p = atomic_write_text(tmp_path / "x.json", "{}")
    umask = os.umask(0)
    os.umask(umask)
    assert (p.stat().st_mode & 0o777) == (0o666 & ~umask)
