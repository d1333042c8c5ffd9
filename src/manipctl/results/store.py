"""Run folders: ``timeseries.nc`` (xarray / NetCDF-4 via h5netcdf), ``manifest.json``, ``metrics.json``.

Every file is written atomically: to a temporary file in the same folder, flushed and fsync'ed, then
renamed over the target with :func:`os.replace` (atomic on POSIX and Windows within one file system),
and the folder is fsync'ed. A failing write removes its temporary file and leaves any previous
version of the target untouched; a reader never sees a half-written file.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

import xarray as xr

from manipctl.results.metrics import compute_metrics
from manipctl.results.simresult import SimResult

__all__ = [
    "MANIFEST",
    "METRICS",
    "TIMESERIES",
    "atomic_write",
    "atomic_write_json",
    "atomic_write_text",
    "read_run",
    "write_run",
]

TIMESERIES = "timeseries.nc"
MANIFEST = "manifest.json"
METRICS = "metrics.json"


def _fsync_dir(folder: Path) -> None:
    if os.name != "posix":  # pragma: no cover
        return
    fd = os.open(folder, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def atomic_write(path: str | os.PathLike, writer: Callable[[Path], None]) -> Path:
    """Write ``path`` atomically: ``writer(tmp_path)`` fills a temporary file next to it.

    Raises whatever ``writer`` raises, after removing the temporary file (the old ``path``, if any, is
    left intact).
    """
    path = Path(path)
    folder = path.parent
    folder.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=folder)
    os.close(fd)
    tmp_path = Path(tmp)
    try:
        writer(tmp_path)
        with open(tmp_path, "rb+") as fh:
            fh.flush()
            os.fsync(fh.fileno())
        # mkstemp creates owner-only files; give results the ordinary mode a plain open() would (0666 & ~umask)
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp_path, 0o666 & ~umask)
        os.replace(tmp_path, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            tmp_path.unlink()
        raise
    _fsync_dir(folder)
    return path


def atomic_write_text(path: str | os.PathLike, text: str) -> Path:
    """Atomically write UTF-8 text."""
    def w(tmp: Path) -> None:
        with open(tmp, "w", encoding="utf-8") as fh:
            fh.write(text)
    return atomic_write(path, w)


def _clean(obj: Any) -> Any:
    """JSON-safe copy: non-finite floats become None (strict JSON has no NaN/inf)."""
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {str(k): _clean(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_clean(v) for v in obj]
    if hasattr(obj, "tolist"):
        return _clean(obj.tolist())
    return obj


def atomic_write_json(path: str | os.PathLike, obj: Any) -> Path:
    """Atomically write strict JSON (sorted keys, indent 2; NaN/inf written as null)."""
    return atomic_write_text(path, json.dumps(_clean(obj), indent=2, sort_keys=True, allow_nan=False) + "\n")


def _version() -> str:
    from manipctl import __version__

    return __version__


def write_run(result: SimResult, folder: str | os.PathLike) -> Path:
    """Write a run folder: timeseries.nc, manifest.json and metrics.json (each atomically).

    The time series are written first and the manifest last, so a folder with a manifest has its data.

    Returns
    -------
    Path
        The folder.
    """
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    ds = result.dataset

    def write_nc(tmp: Path) -> None:
        ds.to_netcdf(tmp, engine="h5netcdf")

    atomic_write(folder / TIMESERIES, write_nc)
    atomic_write_json(folder / METRICS, compute_metrics(result))
    manifest = {
        "package": "manipctl", "version": _version(), "status": result.status, "message": result.message,
        "diverged_at": result.diverged_at, "cause_code": result.cause_code, "seed": result.seed,
        "robot": result.robot, "design": result.design, "scenario": result.scenario,
        "wall_time_s": result.wall_time_s, "files": [TIMESERIES, METRICS],
    }
    atomic_write_json(folder / MANIFEST, manifest)
    return folder


def read_run(folder: str | os.PathLike) -> SimResult:
    """Read a run folder written by :func:`write_run` back into a :class:`SimResult`.

    Raises
    ------
    FileNotFoundError
        If the manifest or the time series is missing.
    """
    folder = Path(folder)
    manifest = json.loads((folder / MANIFEST).read_text(encoding="utf-8"))
    with xr.open_dataset(folder / TIMESERIES, engine="h5netcdf") as ds:
        data = ds.load()
    diverged_at = manifest.get("diverged_at")
    return SimResult(status=manifest["status"], message=manifest["message"], diverged_at=diverged_at,
                     dataset=data, scenario=manifest["scenario"], design=manifest["design"],
                     robot=manifest["robot"], seed=int(manifest["seed"]),
                     cause_code=int(manifest.get("cause_code", 0)), wall_time_s=math.nan)
