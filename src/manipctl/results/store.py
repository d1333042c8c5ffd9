"""Run folders: ``timeseries.nc`` (xarray / NetCDF-4 via h5netcdf), ``manifest.json``, ``metrics.json``,
and, when the run has them, ``design.json`` (the lossless design) and ``decomposition.json``.

``design.json`` is ``{"format": DESIGN_FILE_FORMAT, "design": ControllerDesign.to_data(), "content_hash",
"robot": {"name", "content_hash"} or null, "build": {...} or null}``: ``robot`` identifies the robot the run
simulated (its :meth:`~manipctl.description.robot.Robot.content_hash`), ``build`` how the front of the
pipeline was run (e.g. the CLI's ``samples``, ``seed``, ``region``, ``payload_range``).
:func:`load_design` reads it back (from the folder or the file) into a design whose runs are the same bits;
:func:`load_decomposition` reads ``decomposition.json`` (:meth:`Decomposition.to_data`).

A run folder is one unit: :func:`write_run` builds it in a temporary sibling folder and swaps it into
place as the last step (:mod:`manipctl.results.folders`); its ``manifest.json`` has ``kind: run`` and the
SHA-256 of every file beside it, which :func:`read_run` verifies. Every single file is also written
atomically: to a temporary file in the same folder, flushed and fsync'ed, then renamed over the target
with :func:`os.replace`, and the folder is fsync'ed. A failing write removes its temporary file and
leaves any previous version of the target untouched; a reader never sees a half-written file.
"""

from __future__ import annotations

import json
import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import xarray as xr

from manipctl.results.atomic import atomic_write, atomic_write_json, atomic_write_text
from manipctl.results.metrics import compute_metrics
from manipctl.simulation.result import SimResult

__all__ = [
    "DECOMPOSITION",
    "DESIGN",
    "DESIGN_FILE_FORMAT",
    "MANIFEST",
    "METRICS",
    "SavedDesign",
    "TIMESERIES",
    "atomic_write",
    "atomic_write_json",
    "atomic_write_text",
    "design_file_data",
    "load_decomposition",
    "load_design",
    "read_design_file",
    "netcdf_bytes",
    "read_run",
    "write_run",
    "write_run_files",
]

TIMESERIES = "timeseries.nc"
MANIFEST = "manifest.json"
METRICS = "metrics.json"
DESIGN = "design.json"
DECOMPOSITION = "decomposition.json"
#: ``format`` tag of ``design.json``.
DESIGN_FILE_FORMAT = "manipctl.design-file/1"


def _version() -> str:
    from manipctl import __version__

    return __version__


def _robot_identity(robot_block: Any) -> dict | None:
    """``{"name", "content_hash"}`` of a run's robot block (``SimResult.robot``), or None."""
    if not isinstance(robot_block, dict) or not isinstance(robot_block.get("description"), dict):
        return None
    from manipctl import serialization as ser
    from manipctl.description.robot import ROBOT_FORMAT

    return {"name": robot_block.get("name"),
            "content_hash": ser.content_hash({"format": ROBOT_FORMAT, "robot": robot_block["description"]})}


def design_file_data(design, robot=None, build: dict | None = None) -> dict:
    """The content of ``design.json`` for ``design`` (see the module docstring).

    Parameters
    ----------
    design : ControllerDesign
    robot : Robot or dict, optional
        The robot the design is for (a :class:`~manipctl.description.robot.Robot`, or a run's robot block
        ``SimResult.robot``); recorded as its name and content hash.
    build : dict, optional
        How the design was built (JSON data), recorded as is.
    """
    if robot is None:
        ident = None
    elif isinstance(robot, dict):
        ident = _robot_identity(robot)
    else:
        ident = {"name": robot.name, "content_hash": robot.content_hash()}
    from manipctl import serialization as ser

    data = design.to_data()
    return {"format": DESIGN_FILE_FORMAT, "design": data, "content_hash": ser.content_hash(data),
            "robot": ident, "build": build}


def write_run(result: SimResult, folder: str | os.PathLike, *, design=None, decomposition=None,
              build: dict | None = None, overwrite: bool = True, flags: dict | None = None) -> Path:
    """Write a run folder as one unit: timeseries.nc, metrics.json, design.json and decomposition.json
    (when given) and manifest.json.

    The files are built in a temporary sibling folder by :func:`write_run_files` and the folder is swapped
    into place as the last step (:func:`manipctl.results.folders.write_folder`): ``folder`` is always
    either the old complete run or the new one, never a mix, and a failing write (a full disk) leaves the
    old one untouched. The manifest records the SHA-256 of every file beside it (:func:`read_run` checks
    them).

    Parameters
    ----------
    result : SimResult
    folder : path
        A new path, an empty folder or (with ``overwrite``) a run folder; never a folder of another kind.
    design : ControllerDesign, optional
        The design the run simulated: written losslessly to ``design.json`` (with the run's robot
        identity and ``build``), so ``manipctl simulate --design FOLDER`` can rerun it.
    decomposition : Decomposition, optional
        Written losslessly to ``decomposition.json``.
    build : dict, optional
        How the design was built (recorded in ``design.json``).
    overwrite : bool
        Replace an existing run folder (default True; False refuses it).
    flags : dict, optional
        What the caller found about the run's physics (e.g. the CLI's ``payload_outside_design_range``,
        ``certificate_applies``, ``beyond_drive_rating``): recorded as the manifest's ``flags``.

    Returns
    -------
    Path
        The folder.

    Raises
    ------
    manipctl.results.folders.FolderError
        If ``folder`` is not free for a run (see :func:`manipctl.results.folders.check_out`) or is being
        written by another process.
    OSError
        If writing fails; nothing is left behind.
    """
    from manipctl.results.folders import write_folder

    def build_files(tmp: Path) -> dict:
        manifest = write_run_files(result, tmp, design=design, decomposition=decomposition, build=build)
        if flags is not None:
            manifest["flags"] = flags
        return manifest

    return write_folder(folder, "run", build_files, overwrite=overwrite)


def netcdf_bytes(ds: xr.Dataset) -> bytes:
    """A dataset as NetCDF-4 bytes (h5netcdf), built in memory.

    HDF5 never writes to the disk itself: a write that fails there (a full disk) left HDF5 handles in a
    failed state whose cleanup at exit crashed the interpreter (segmentation fault); plain file writes of
    these bytes fail with an ordinary OSError.
    """
    return bytes(ds.to_netcdf(engine="h5netcdf"))


def write_run_files(result: SimResult, folder: str | os.PathLike, *, design=None, decomposition=None,
                    build: dict | None = None) -> dict:
    """Write a run's files into ``folder`` (created if needed) and return its manifest (not written:
    :func:`write_run` adds the file digests and writes it last)."""
    from manipctl import serialization as ser

    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    data = netcdf_bytes(result.dataset)

    def write_nc(tmp: Path) -> None:
        with open(tmp, "wb") as fh:
            fh.write(data)

    atomic_write(folder / TIMESERIES, write_nc)
    atomic_write_json(folder / METRICS, compute_metrics(result))
    files = [TIMESERIES, METRICS]
    if design is not None:
        atomic_write_text(folder / DESIGN, ser.dumps(design_file_data(design, result.robot, build)))
        files.append(DESIGN)
    if decomposition is not None:
        atomic_write_text(folder / DECOMPOSITION, ser.dumps(decomposition.to_data()))
        files.append(DECOMPOSITION)
    return {
        "package": "manipctl", "version": _version(), "status": result.status, "message": result.message,
        "diverged_at": result.diverged_at, "cause_code": result.cause_code, "seed": result.seed,
        "robot": result.robot, "design": result.design, "scenario": result.scenario,
        "wall_time_s": result.wall_time_s, "files": files,
    }


# -------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class SavedDesign:
    """A design read back from ``design.json``, with what the file records about it.

    Attributes
    ----------
    design : ControllerDesign
    path : Path
        The design file.
    robot_name, robot_hash : str or None
        Name and content hash of the robot the design was saved for (None: not recorded; the design's
        own ``robot_name`` still names it).
    build : dict or None
        How the design was built, as recorded.
    """

    design: Any
    path: Path
    robot_name: str | None
    robot_hash: str | None
    build: dict | None

    @property
    def decomposition_path(self) -> Path | None:
        """``decomposition.json`` next to the design file, if there is one."""
        p = self.path.with_name(DECOMPOSITION)
        return p if p.is_file() else None


def _json_file(path: str | os.PathLike, default_name: str, what: str) -> tuple[Path, Any]:
    from manipctl.errors import ConfigError

    p = Path(path)
    if p.is_dir():
        p = p / default_name
        if not p.is_file():
            raise ConfigError(f"{path}: no {default_name} in this folder (a run folder written with a {what} has one)")
    _check_digest(p)
    try:
        text = p.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ConfigError(f"{p}: {what} file not found") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ConfigError(f"{p}: cannot read the {what} file ({exc})") from None
    try:
        return p, json.loads(text)
    except json.JSONDecodeError as exc:
        raise ConfigError(f"{p}: not a {what} file (invalid JSON: {exc.msg} at line {exc.lineno})") from None


def _check_digest(p: Path) -> None:
    """If ``p`` lies in a run folder whose manifest records digests, it must match its own (a design.json or
    decomposition.json copied in from another run is refused, naming the file)."""
    from manipctl.errors import ConfigError
    from manipctl.results.folders import sha256_file

    try:
        manifest = json.loads((p.parent / MANIFEST).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return
    digests = manifest.get("sha256") if isinstance(manifest, dict) else None
    if not isinstance(digests, dict) or p.name not in digests:
        return
    try:
        ok = sha256_file(p) == digests[p.name]
    except OSError:
        return
    if not ok:
        raise ConfigError(f"{p}: does not belong to this folder (its SHA-256 differs from the one in {MANIFEST})")


def read_design_file(path: str | os.PathLike) -> SavedDesign:
    """Read ``design.json`` (``path``: the file or a run folder holding it) with its records.

    The design is rebuilt with :meth:`ControllerDesign.from_data` and its content hash checked against
    the one recorded in the file (a file changed by hand is refused).

    Raises
    ------
    ConfigError
        One line naming the file: missing, unreadable, not JSON, not a design file, invalid content or a
        content-hash mismatch.
    """
    from manipctl.design.types import ControllerDesign
    from manipctl.errors import ConfigError

    p, data = _json_file(path, DESIGN, "design")
    if not isinstance(data, dict) or data.get("format") != DESIGN_FILE_FORMAT:
        got = data.get("format") if isinstance(data, dict) else type(data).__name__
        raise ConfigError(f"{p}: not a manipctl design file (format {got!r}, expected {DESIGN_FILE_FORMAT!r})")
    try:
        design = ControllerDesign.from_data(data.get("design"))
    except ConfigError as exc:
        raise ConfigError(f"{p}: {exc}") from None
    stored = data.get("content_hash")
    if stored is not None and design.content_hash() != stored:
        raise ConfigError(f"{p}: the design does not match its recorded content hash (the file was changed)")
    robot = data.get("robot") if isinstance(data.get("robot"), dict) else {}
    return SavedDesign(design=design, path=p, robot_name=robot.get("name"), robot_hash=robot.get("content_hash"),
                       build=data.get("build") if isinstance(data.get("build"), dict) else None)


def load_design(path: str | os.PathLike):
    """The :class:`~manipctl.design.types.ControllerDesign` saved in ``path`` (a run folder or a
    ``design.json`` file); see :func:`read_design_file` for the errors (ConfigError, one line)."""
    return read_design_file(path).design


def load_decomposition(path: str | os.PathLike):
    """The :class:`~manipctl.decomposition.bounds.Decomposition` saved in ``path`` (a run folder or a
    ``decomposition.json`` file).

    Raises
    ------
    ConfigError
        One line naming the file (missing, not JSON, not decomposition data).
    """
    from manipctl.decomposition.bounds import Decomposition
    from manipctl.errors import ConfigError

    p, data = _json_file(path, DECOMPOSITION, "decomposition")
    try:
        return Decomposition.from_data(data)
    except ConfigError as exc:
        raise ConfigError(f"{p}: {exc}") from None


def read_run(folder: str | os.PathLike) -> SimResult:
    """Read a run folder written by :func:`write_run` back into a :class:`SimResult`.

    Every file the manifest lists with a SHA-256 is checked first: a folder whose files do not belong
    together (one replaced by another run's, a file changed or missing) is refused.

    Raises
    ------
    FileNotFoundError
        If the manifest or the time series is missing.
    ConfigError
        If the manifest is not a run manifest, or a file does not match its recorded SHA-256 (naming it).
    """
    from manipctl.errors import ConfigError
    from manipctl.results.folders import verify_files

    folder = Path(folder)
    try:
        manifest = json.loads((folder / MANIFEST).read_text(encoding="utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ConfigError(f"{folder / MANIFEST}: not a run manifest ({exc})") from None
    if not isinstance(manifest, dict) or manifest.get("kind", "run") != "run" or "scenario" not in manifest:
        raise ConfigError(f"{folder / MANIFEST}: not a run manifest (kind "
                          f"{manifest.get('kind') if isinstance(manifest, dict) else None!r})")
    verify_files(folder, manifest)
    if (manifest.get("sha256") is not None and TIMESERIES not in manifest["sha256"]
            and (folder / TIMESERIES).exists()):
        raise ConfigError(f"{folder / TIMESERIES}: not listed in {MANIFEST}; it does not belong to this run")
    with xr.open_dataset(folder / TIMESERIES, engine="h5netcdf") as ds:
        data = ds.load()
    diverged_at = manifest.get("diverged_at")
    return SimResult(status=manifest["status"], message=manifest["message"], diverged_at=diverged_at,
                     dataset=data, scenario=manifest["scenario"], design=manifest["design"],
                     robot=manifest["robot"], seed=int(manifest["seed"]),
                     cause_code=int(manifest.get("cause_code", 0)), wall_time_s=math.nan)
