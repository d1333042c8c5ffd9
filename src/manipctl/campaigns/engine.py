"""Robustness campaigns: many scenarios x a few designs, on Dask, resumable, nothing lost.

The pipeline of a campaign (docs/campaigns.md)::

    campaign file --load_campaign--> Campaign --plan_chunks--> chunks (design x slice of scenario ids)
        each design entry:  decomposition (shared by designs with the same region) -> design, ONCE
        each chunk:         draws -> Scenarios -> simulate_batch (one compiled batch) -> Arrow table
                            -> Parquet bytes + SHA-256 -> DIR/chunks/chunk-NNNNN.parquet (atomic)
                            -> manifest entry "done" with the checksum (atomic)

:func:`run_campaign` sends designs and chunks to a Dask cluster (a local one, or an existing scheduler),
writes each finished chunk as it arrives, and resumes: chunks whose file matches its manifest checksum
are skipped, everything else is (re)computed. Because every scenario's values come from its own random
stream (keyed by seed, scenario id and axis) and a batch's metrics equal the single runs' metrics bit for
bit, the final table (:func:`read_results`) does not depend on chunking, on the number of workers, on
worker deaths or on interruptions. :func:`compute_campaign` computes the same table in-process, without
Dask and without files (the reference of the tests).

The library never prints: progress goes to a callback (:class:`CampaignProgress`); the CLI draws it.
"""

from __future__ import annotations

import contextlib
import logging
import math
import re
import signal
import threading
import time
import uuid
import warnings
from collections.abc import Callable
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import numpy as np

from manipctl.errors import ConfigError, ManipctlError
from manipctl.campaigns import store
from manipctl.campaigns.spec import (
    FORMAT,
    SCALE_PARAMETERS,
    Campaign,
    DesignEntry,
    Draw,
    load_campaign,
)

__all__ = [
    "DEFAULT_MAX_ATTEMPTS",
    "DEFAULT_WORKERS",
    "CampaignOutcome",
    "CampaignProgress",
    "Chunk",
    "ChunkContext",
    "ChunkOutput",
    "campaign_from_manifest",
    "compute_campaign",
    "load_campaign",
    "make_decomposition",
    "make_design",
    "plan_chunks",
    "read_manifest",
    "read_results",
    "result_columns",
    "result_schema",
    "run_campaign",
    "scenario_for_draw",
    "simulate_chunk",
]

DEFAULT_WORKERS = 2
#: Attempts per chunk (the first run plus resubmissions after a failure that is not a manipctl error).
DEFAULT_MAX_ATTEMPTS = 3

_STATUS_REJECTED = "rejected"


# ------------------------------------------------------------------------------------------------
# the plan
# ------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Chunk:
    """One unit of work: one design on a set of scenario ids sharing one time grid.

    Attributes
    ----------
    id : int
        0-based, global over the campaign (also the file name).
    design : str
        Design name.
    control_period : float or None
        The chunk's control period, s (None: the simulation's / the design's).
    ranges : tuple of (start, stop)
        The scenario ids, as half-open ranges in increasing order.
    """

    id: int
    design: str
    control_period: float | None
    ranges: tuple[tuple[int, int], ...]

    @property
    def n(self) -> int:
        return sum(b - a for a, b in self.ranges)

    def scenario_ids(self) -> np.ndarray:
        """The scenario ids, shape (n,), int64, increasing."""
        return np.concatenate([np.arange(a, b, dtype=np.int64) for a, b in self.ranges])

    def to_dict(self) -> dict:
        return {"id": self.id, "design": self.design, "control_period": self.control_period,
                "ranges": [list(r) for r in self.ranges], "n": self.n}


def _ranges(ids: np.ndarray) -> tuple[tuple[int, int], ...]:
    if len(ids) == 0:
        return ()
    breaks = np.nonzero(np.diff(ids) != 1)[0]
    starts = np.concatenate([[0], breaks + 1])
    stops = np.concatenate([breaks + 1, [len(ids)]])
    return tuple((int(ids[a]), int(ids[b - 1]) + 1) for a, b in zip(starts, stops))


def plan_chunks(campaign: Campaign) -> tuple[Chunk, ...]:
    """Split the campaign into chunks: per design (file order), per control period (increasing),
    consecutive scenario ids in slices of ``campaign.chunk_size``.

    The plan depends only on the campaign (not on the cluster), so a resumed run has the same chunks.
    """
    space = campaign.space
    n = campaign.robot.n
    N = space.n_scenarios
    ids = np.arange(N, dtype=np.int64)
    axis = space.axis("control_period")
    base_period = campaign.simulation.get("control_period")
    if axis is None:
        groups = [(None if base_period is None else float(base_period), ids)]
    elif axis.dist.kind == "constant":
        groups = [(float(axis.dist.params[0]), ids)]
    else:
        periods = np.array([space.axis_value("control_period", int(s), n)[0] for s in ids])
        groups = [(float(p), ids[periods == p]) for p in np.unique(periods)]
    chunks = []
    size = campaign.chunk_size
    for d in campaign.designs:
        for period, gids in groups:
            for start in range(0, len(gids), size):
                chunks.append(Chunk(id=len(chunks), design=d.name, control_period=period,
                                    ranges=_ranges(gids[start:start + size])))
    return tuple(chunks)


# ------------------------------------------------------------------------------------------------
# columns of the result table
# ------------------------------------------------------------------------------------------------
def _axis_columns(campaign: Campaign) -> list[tuple[str, str, int]]:
    """(column, axis name, index into the axis's values)."""
    joints = campaign.joint_names
    n = len(joints)
    out = []
    for a in campaign.space.axes:
        size = campaign.space.axis_size(a, n)
        if size == 1:
            out.append((a.name, a.name, 0))
        elif a.name == "perturbation":
            k = 0
            for i in range(n):
                for j in range(n):
                    if i != j:
                        out.append((f"perturbation[{joints[i]},{joints[j]}]", a.name, k))
                        k += 1
        else:
            out.extend((f"{a.name}[{jn}]", a.name, j) for j, jn in enumerate(joints))
    return out


def result_columns(campaign: Campaign) -> list[tuple[str, str]]:
    """The columns of the result table as (name, type) with type in {int64, float64, string}.

    In order: ``scenario``, ``design``, ``controller``, ``grid_point`` (only with grid axes), one
    column per drawn value (``payload``, ``scale.link.mass[shoulder]``, ``perturbation[waist,elbow]``,
    ``noise.q[waist]``, ``control_period``, ...), ``noise_seed``, ``resampled`` (redraws needed to get
    physical values), ``status`` ("ok", "diverged" or "rejected"), ``message``, ``diverged_at`` (s, NaN
    if none), then per kept metric its worst joint (``max_abs_error`` = max over joints of |value|) and
    its per-joint values (``max_abs_error[waist]``, ...).
    """
    cols: list[tuple[str, str]] = [("scenario", "int64"), ("design", "string"), ("controller", "string")]
    if campaign.space.grid_axes:
        cols.append(("grid_point", "int64"))
    cols += [(c, "float64") for c, _, _ in _axis_columns(campaign)]
    cols += [("noise_seed", "int64"), ("resampled", "int64"), ("status", "string"), ("message", "string"),
             ("diverged_at", "float64")]
    for m in campaign.metrics:
        if m.metric == "status":
            continue
        cols.append((m.name, "float64"))
        cols += [(f"{m.name}[{j}]", "float64") for j in campaign.joint_names]
    return cols


def result_schema(campaign: Campaign):
    """The pyarrow schema of every chunk file (with the campaign hash and format in its metadata)."""
    import pyarrow as pa

    types = {"int64": pa.int64(), "float64": pa.float64(), "string": pa.string()}
    return pa.schema([pa.field(name, types[t], nullable=True) for name, t in result_columns(campaign)],
                     metadata={"manipctl.format": FORMAT, "manipctl.campaign_sha256": campaign.sha256})


# ------------------------------------------------------------------------------------------------
# scenarios
# ------------------------------------------------------------------------------------------------
def scenario_for_draw(campaign: Campaign, draw: Draw, base=None):
    """The :class:`~manipctl.simulation.Scenario` of one draw (the simulation block + the drawn values).

    Raises
    ------
    ConfigError
        If the combination is not a valid scenario (the message names the field).
    """
    from manipctl.simulation.scenario import ParameterScale

    base = campaign.base_scenario() if base is None else base
    n = campaign.robot.n
    kw: dict[str, Any] = {"seed": draw.noise_seed, "name": f"scenario-{draw.scenario}"}
    ps: dict[str, Any] = {}
    for a in campaign.space.axes:
        v = draw.values[a.name]
        one = float(v[0]) if len(v) == 1 else tuple(map(float, v.tolist()))
        if a.name == "payload":
            kw["payload"] = one
        elif a.name == "control_period":
            kw["control_period"] = one
        elif a.name.startswith("scale."):
            ps[SCALE_PARAMETERS[a.name[len("scale."):]]] = one
        elif a.name == "perturbation":
            if len(v) == 1:
                kw["perturbation"] = one
            else:
                E = np.ones((n, n))
                E[~np.eye(n, dtype=bool)] = v
                kw["perturbation"] = tuple(tuple(float(x) for x in row) for row in E)
        elif a.name.startswith("noise."):
            kw["noise_" + a.name[len("noise."):]] = one
    if ps:
        kw["parameter_scale"] = ParameterScale(**ps)
    return base.with_(**kw)


# ------------------------------------------------------------------------------------------------
# designs (made once per design entry; designs of the same region share one decomposition)
# ------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class ChunkContext:
    """What a chunk needs besides its ids: the campaign, the design's model and the design itself."""

    campaign: Campaign
    entry: DesignEntry
    model: Any
    design: Any
    warnings: tuple[str, ...] = ()

    def summary(self) -> dict:
        """JSON-ready summary of the design for the manifest (controller, certificate, options)."""
        c = getattr(self.design, "certificate", None)
        eta = None if c is None else getattr(c, "eta", None)
        return {"controller": self.entry.controller, "options": self.entry.options,
                "certificate_holds": None if c is None else c.holds,
                "eta": None if eta is None or not math.isfinite(float(eta)) else float(eta),
                "decomposition_samples": self.entry.samples, "decomposition_seed": self.entry.seed,
                "payload_range": None if self.entry.payload_range is None else list(self.entry.payload_range),
                "warnings": list(self.warnings)}


def make_decomposition(campaign: Campaign, entry: DesignEntry):
    """The decomposition of a design entry's region (robot, its default trajectory, payload range).

    The same calls as :func:`manipctl.design.design_for_robot`, so a design built on it equals
    ``design_for_robot(robot, options, payload_range=..., samples=..., seed=...)``.
    """
    from manipctl.decomposition import decompose, region_from_trajectory
    from manipctl.trajectory import robot_default_trajectory
    from manipctl.dynamics.integrated import build_model

    robot = campaign.robot
    traj = robot_default_trajectory(robot)
    region = region_from_trajectory(robot, traj, payload_range=entry.payload_range)
    return decompose(build_model(robot), region, samples=entry.samples, seed=entry.seed, polish=True,
                     trajectory=traj)


def make_design(campaign: Campaign, entry: DesignEntry, decomposition=None) -> ChunkContext:
    """Design one entry (on ``decomposition`` if given, else on its own) -> :class:`ChunkContext`.

    Raises
    ------
    DesignError, ConfigError
        If the design cannot be built.
    """
    from manipctl.design import design_for_robot

    if decomposition is None:
        decomposition = make_decomposition(campaign, entry)
    # warnings of the design (it may run on a worker, whose stderr nobody reads) travel with the design;
    # the client re-emits them (see _emit_design_warnings)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        bundle = design_for_robot(campaign.robot, entry.design_options(), payload_range=entry.payload_range,
                                  samples=entry.samples, seed=entry.seed, decomposition=decomposition)
    texts = tuple(dict.fromkeys(str(w.message).splitlines()[0] for w in caught))
    return ChunkContext(campaign=campaign, entry=entry, model=bundle.model, design=bundle.design, warnings=texts)


def _emit_design_warnings(name: str, texts) -> None:
    for t in texts:
        warnings.warn(f"design {name!r}: {t}", UserWarning, stacklevel=3)


def _context_summary(ctx: ChunkContext) -> dict:
    return ctx.summary()


# ------------------------------------------------------------------------------------------------
# one chunk
# ------------------------------------------------------------------------------------------------
def simulate_chunk(ctx: ChunkContext, scenario_ids, *, parallel: bool = False):
    """Simulate one design on some scenario ids (one compiled batch) -> pyarrow Table.

    Parameters
    ----------
    ctx : ChunkContext
    scenario_ids : sequence of int
        Must share one control period (as the chunks of :func:`plan_chunks` do).
    parallel : bool
        Passed to :func:`manipctl.simulation.simulate_batch` (the table is the same either way). Dask
        workers run one thread each and use the serial kernel.

    Returns
    -------
    pyarrow.Table
        Rows in the order of ``scenario_ids``, columns of :func:`result_columns`.
    """
    import pyarrow as pa

    from manipctl.simulation.batch import simulate_batch

    campaign = ctx.campaign
    n = campaign.robot.n
    joints = campaign.joint_names
    base = campaign.base_scenario()
    draws = [campaign.space.draw(int(s), n) for s in scenario_ids]
    valid = [d for d in draws if d.valid]
    sims: dict[int, dict] = {}
    if valid:
        scenarios = [scenario_for_draw(campaign, d, base) for d in valid]
        # the design's own move (simulate_batch's default, manipctl.trajectory.run_trajectory)
        rows = simulate_batch(ctx.model, ctx.design, scenarios, parallel=parallel)
        sims = {d.scenario: r for d, r in zip(valid, rows)}
    cols: dict[str, list] = {name: [] for name, _ in result_columns(campaign)}
    axis_cols = _axis_columns(campaign)
    metrics = [m for m in campaign.metrics if m.metric != "status"]
    nan = float("nan")
    for d in draws:
        cols["scenario"].append(d.scenario)
        cols["design"].append(ctx.entry.name)
        cols["controller"].append(ctx.entry.controller)
        if "grid_point" in cols:
            cols["grid_point"].append(d.grid_point)
        for c, a, k in axis_cols:
            cols[c].append(float(d.values[a][k]))
        cols["noise_seed"].append(d.noise_seed)
        cols["resampled"].append(d.resampled)
        r = sims.get(d.scenario)
        if r is None:
            cols["status"].append(_STATUS_REJECTED)
            cols["message"].append(d.reason)
            cols["diverged_at"].append(nan)
        else:
            cols["status"].append(str(r["status"]))
            cols["message"].append(str(r["message"]))
            cols["diverged_at"].append(nan if r["diverged_at"] is None else float(r["diverged_at"]))
        for m in metrics:
            vals = [nan] * n if r is None else [nan if v is None else float(v) for v in r[m.metric]]
            cols[m.name].append(float(np.max(np.abs(vals))))
            for j, jn in enumerate(joints):
                cols[f"{m.name}[{jn}]"].append(vals[j])
    schema = result_schema(campaign)
    return pa.table({name: pa.array(cols[name], type=schema.field(name).type) for name in schema.names},
                    schema=schema)


@dataclass(frozen=True)
class ChunkOutput:
    """A finished chunk as it travels from a worker to the client: Parquet bytes and counters."""

    chunk_id: int
    data: bytes
    sha256: str
    rows: int
    diverged: int
    rejected: int
    resampled: int
    wall_s: float
    worker: str


def _count(table, column: str, value: str) -> int:
    import pyarrow.compute as pc

    return int(pc.sum(pc.equal(table[column], value)).as_py() or 0)


def _warm_worker() -> None:
    """Import the simulator and the modules a chunk's context unpickles into (a task sent to the workers
    that do not design at the start of a run, while the design is made; results are not affected)."""
    import pandas  # noqa: F401 - pyarrow imports it when it builds the first table
    import pyarrow.parquet  # noqa: F401

    import manipctl.design.centralized  # noqa: F401 - the run memo checks a design against its types
    import manipctl.design.common  # noqa: F401
    import manipctl.simulation.batch  # noqa: F401

    # numba fills its typing and lowering registries when it first loads a compiled function (0.2 s):
    # done here, the first chunk only loads its kernels
    from numba.core.registry import cpu_target

    cpu_target.typing_context.refresh()
    cpu_target.target_context.refresh()


def _run_chunk(ctx: ChunkContext, chunk: Chunk) -> ChunkOutput:
    """The task a worker runs for one chunk."""
    import pyarrow.compute as pc

    t0 = time.perf_counter()
    table = simulate_chunk(ctx, chunk.scenario_ids(), parallel=False)
    data = store.table_to_parquet_bytes(table)
    try:
        from distributed import get_worker

        worker = get_worker().address
    except (ImportError, ValueError):
        worker = "local"
    return ChunkOutput(chunk_id=chunk.id, data=data, sha256=store.sha256_bytes(data), rows=table.num_rows,
                       diverged=_count(table, "status", "diverged"), rejected=_count(table, "status", _STATUS_REJECTED),
                       resampled=int(pc.sum(table["resampled"]).as_py() or 0), wall_s=time.perf_counter() - t0,
                       worker=worker)


# ------------------------------------------------------------------------------------------------
# in-process (no Dask, no files): the reference
# ------------------------------------------------------------------------------------------------
def _design_contexts(campaign: Campaign, names=None) -> dict[str, ChunkContext]:
    decs: dict[tuple, Any] = {}
    out = {}
    for e in campaign.designs:
        if names is not None and e.name not in names:
            continue
        key = e.decomposition_key()
        if key not in decs:
            decs[key] = make_decomposition(campaign, e)
        out[e.name] = make_design(campaign, e, decs[key])
        _emit_design_warnings(e.name, out[e.name].warnings)
    return out


def compute_campaign(campaign: Campaign, *, parallel: bool = True, contexts: dict | None = None):
    """The whole result table computed in this process, without Dask and without files.

    Returns
    -------
    pandas.DataFrame
        Sorted like :func:`read_results` (design order of the file, then scenario id).
    """
    import pyarrow as pa

    ctxs = _design_contexts(campaign) if contexts is None else contexts
    tables = [simulate_chunk(ctxs[c.design], c.scenario_ids(), parallel=parallel) for c in plan_chunks(campaign)]
    return _sorted_frame(campaign_order(campaign), pa.concat_tables(tables))


def campaign_order(campaign: Campaign) -> list[str]:
    return [d.name for d in campaign.designs]


def _sorted_frame(design_order: list[str], table):
    df = table.to_pandas()
    rank = {name: i for i, name in enumerate(design_order)}
    key = df["design"].map(rank).astype("int64") * (1 << 40) + df["scenario"].astype("int64")
    df = df.iloc[np.argsort(key.to_numpy(), kind="stable")].reset_index(drop=True)
    return df


# ------------------------------------------------------------------------------------------------
# progress and outcome
# ------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class CampaignProgress:
    """A progress report (rows = design x scenario results).

    Attributes
    ----------
    phase : {'start', 'chunk', 'retry', 'finished'}
    total, done, diverged, failed, remaining : int
        Rows in all, finished (including reused ones), diverged among the finished, in chunks that
        failed for good in this run, and neither done nor failed.
    reused : int
        Finished rows found valid on disk at the start (a resumed run).
    chunks_done, chunks_total : int
    rate : float
        Rows per second computed in this run (0 before the first chunk).
    elapsed_s : float
    message : str
    """

    phase: str
    total: int
    done: int
    diverged: int
    failed: int
    remaining: int
    reused: int
    chunks_done: int
    chunks_total: int
    rate: float
    elapsed_s: float
    message: str = ""


@dataclass(frozen=True)
class CampaignOutcome:
    """What :func:`run_campaign` did.

    ``complete`` is True when every chunk is done; ``failed_chunks`` lists chunks that failed for good
    (a rerun retries them); ``recomputed`` lists chunks whose file was missing or corrupt at the start.
    """

    folder: Path
    total: int
    done: int
    diverged: int
    rejected: int
    resampled: int
    reused_chunks: int
    computed_chunks: int
    failed_chunks: tuple[int, ...]
    recomputed: tuple[int, ...]
    wall_s: float
    complete: bool
    manifest: dict = field(repr=False, default_factory=dict)


def _now() -> str:
    return datetime.now(UTC).isoformat(timespec="seconds")


def _version() -> str:
    from manipctl import __version__

    return __version__


# ------------------------------------------------------------------------------------------------
# the manifest
# ------------------------------------------------------------------------------------------------
def _plan_sha(chunks) -> str:
    import hashlib
    import json

    text = json.dumps([c.to_dict() for c in chunks], sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()


def _new_manifest(campaign: Campaign, chunks) -> dict:
    return {
        "format": FORMAT, "kind": "campaign", "package": "manipctl", "version": _version(), "created": _now(),
        "campaign_file": campaign.source, "campaign_text": campaign.text, "campaign": campaign.to_dict(),
        "campaign_sha256": campaign.sha256, "plan_sha256": _plan_sha(chunks),
        "seeds": {"scenarios": campaign.space.seed,
                  "designs": {d.name: d.seed for d in campaign.designs},
                  "streams": "numpy default_rng([seed, scenario_id, crc32(axis_name)])"},
        "n_scenarios": campaign.n_scenarios, "n_rows": campaign.n_rows, "chunk_size": campaign.chunk_size,
        "designs": {d.name: {"controller": d.controller, "options": d.options} for d in campaign.designs},
        "metrics": [{"name": m.name, "metric": m.metric} for m in campaign.metrics],
        "columns": [{"name": n, "type": t} for n, t in result_columns(campaign)],
        "chunks": [dict(c.to_dict(), state="pending", file=store.chunk_relpath(c.id), sha256=None, rows=None,
                        diverged=None, rejected=None, resampled=None, attempts=0, worker=None, wall_s=None,
                        error=None) for c in chunks],
        "totals": {}, "runs": [], "status": "incomplete",
    }


def _totals(manifest: dict) -> dict:
    done = [c for c in manifest["chunks"] if c["state"] == "done"]
    return {"chunks": len(manifest["chunks"]), "chunks_done": len(done),
            "chunks_failed": sum(c["state"] == "failed" for c in manifest["chunks"]),
            "rows": manifest["n_rows"], "rows_done": sum(c["rows"] for c in done),
            "diverged": sum(c["diverged"] for c in done), "rejected": sum(c["rejected"] for c in done),
            "resampled": sum(c["resampled"] for c in done)}


def _check_manifest(folder: Path, manifest: dict, campaign: Campaign, chunks) -> None:
    where = folder / store.MANIFEST
    if manifest.get("campaign_sha256") != campaign.sha256:
        raise ConfigError(f"{where}: the folder holds results of a different campaign (file "
                          f"{manifest.get('campaign_file')!r}); use another --out folder, or --restart to discard them")
    if manifest.get("version") != _version():
        raise ConfigError(f"{where}: results were computed by manipctl {manifest.get('version')}, this is "
                          f"{_version()}; a resumed table would mix versions: use another --out folder or --restart")
    if manifest.get("plan_sha256") != _plan_sha(chunks) or len(manifest.get("chunks", [])) != len(chunks):
        raise ConfigError(f"{where}: the chunk plan differs from this campaign's; use --restart")


def read_manifest(folder: str | Path) -> dict:
    """The manifest of a campaign folder.

    Raises
    ------
    ConfigError
        If there is none, or it is not a campaign manifest.
    """
    m = store.read_manifest(folder)
    if m is None:
        raise ConfigError(f"{folder}: no campaign manifest here (run `manipctl campaign FILE --out {folder}`)")
    return m


def campaign_from_manifest(manifest: dict) -> Campaign:
    """The :class:`Campaign` a manifest was written for (its file text, with the robot exactly as recorded).

    Raises
    ------
    ConfigError
        If the re-read campaign does not hash to the manifest's ``campaign_sha256``.
    """
    from manipctl.description import robot_from_dict
    from manipctl.campaigns.spec import parse_campaign_text

    robot = robot_from_dict(manifest["campaign"]["robot_description"], source="manifest robot_description")
    c = parse_campaign_text(manifest["campaign_text"], source=manifest.get("campaign_file", "<manifest>"),
                            robot=robot)
    if c.sha256 != manifest.get("campaign_sha256"):
        raise ConfigError(f"{manifest.get('campaign_file')}: the campaign recorded in the manifest does not "
                          "reproduce its hash (written by another manipctl version?)")
    return c


def read_results(folder: str | Path, *, allow_partial: bool = False):
    """The campaign's table from its folder: every finished chunk, checksums verified, sorted by design
    (file order) then scenario id.

    Raises
    ------
    ConfigError
        If the folder has no manifest, a chunk file is corrupt, or (unless ``allow_partial``) the
        campaign is not complete.
    """
    import pyarrow as pa

    folder = Path(folder)
    m = read_manifest(folder)
    done = [c for c in m["chunks"] if c["state"] == "done"]
    if not allow_partial and len(done) != len(m["chunks"]):
        raise ConfigError(f"{folder}: the campaign is incomplete ({len(done)} of {len(m['chunks'])} chunks done); "
                          "rerun the same `manipctl campaign` command to finish it")
    order = [d["name"] for d in m["campaign"]["designs"]]
    if not done:
        import pandas as pd

        return pd.DataFrame({c["name"]: [] for c in m["columns"]})
    tables = [store.read_chunk_table(folder, c) for c in done]
    return _sorted_frame(order, pa.concat_tables(tables))


# ------------------------------------------------------------------------------------------------
# the distributed run
# ------------------------------------------------------------------------------------------------
@contextlib.contextmanager
def _sigint_ignored():
    """Ignore SIGINT while child processes are started (main thread only; restored afterwards)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)


#: A Dask scheduler address: [protocol://]host:port (host a name, IPv4 or [IPv6]).
_SCHEDULER_ADDRESS = re.compile(r"^(?:(?:tcp|tls|ucx|ws|wss)://)?(?:[A-Za-z0-9](?:[A-Za-z0-9.-]*[A-Za-z0-9])?"
                                r"|\[[0-9A-Fa-f:.]+\]):\d{1,5}$")


def check_scheduler_address(text: str) -> str:
    """ConfigError unless ``text`` looks like a scheduler address (``tcp://HOST:PORT``), before connecting."""
    if not isinstance(text, str) or not _SCHEDULER_ADDRESS.match(text.strip()) \
            or not 0 < int(text.strip().rsplit(":", 1)[1]) < 65536:
        raise ConfigError(f"--scheduler: not a scheduler address (expected tcp://HOST:PORT, got {text!r})")
    return text.strip()


def _connect(scheduler: str | None, workers: int | None, timeout_s: float):
    """(client, cluster or None, description). The caller closes both."""
    try:
        from distributed import Client, LocalCluster
    except ImportError as exc:  # pragma: no cover - a declared dependency
        raise ConfigError(f"campaigns need dask[distributed]: {exc}") from None
    if scheduler is not None:
        if workers is not None:
            raise ConfigError("--workers: applies to the local cluster only (the scheduler at --scheduler "
                              "has its own workers)")
        check_scheduler_address(scheduler)
        # distributed logs its own traceback of a failed connection: the one line below says it all
        quiet = [logging.getLogger(n) for n in ("distributed", "distributed.client", "distributed.core",
                                                "distributed.comm", "asyncio", "tornado")]
        levels = [lg.level for lg in quiet]
        for lg in quiet:
            lg.setLevel(logging.CRITICAL + 1)
        try:
            client = Client(scheduler, timeout=f"{timeout_s}s", set_as_default=False)
        except (OSError, TimeoutError, ValueError, TypeError) as exc:
            raise ConfigError(f"--scheduler: cannot connect to {scheduler!r}: "
                              f"{' '.join(str(exc).split()) or type(exc).__name__}") from None
        finally:
            for lg, lv in zip(quiet, levels):
                lg.setLevel(lv)
        return client, None, f"scheduler {scheduler}"
    n = DEFAULT_WORKERS if workers is None else workers
    if not isinstance(n, int) or n < 1:
        raise ConfigError(f"--workers: must be an integer >= 1, got {workers!r}")
    # loopback only; the scheduler's HTTP server (dashboard / health) on a free port, not 8787. The worker
    # processes are started with SIGINT ignored (inherited), so a Ctrl-C at the terminal, which reaches
    # the whole process group, interrupts this process only: it then cancels the work and closes them.
    import dask
    with _sigint_ignored(), dask.config.set({"distributed.worker.profile.enabled": False}):
        cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True, host="127.0.0.1",
                               dashboard_address="127.0.0.1:0", silence_logs=logging.ERROR,
                               preload=["manipctl.campaigns.worker"])  # exits without finalising
    try:
        client = Client(cluster, set_as_default=False)
    except BaseException:
        cluster.close()
        raise
    return client, cluster, f"local cluster, {n} workers x 1 thread"


def run_campaign(campaign: Campaign | str | Path, out: str | Path, *, scheduler: str | None = None,
                 workers: int | None = None, client=None, progress: Callable[[CampaignProgress], None] | None = None,
                 max_attempts: int = DEFAULT_MAX_ATTEMPTS, restart: bool = False,
                 connect_timeout_s: float = 30.0) -> CampaignOutcome:
    """Run (or resume) a campaign on Dask, writing DIR/manifest.json and DIR/chunks/*.parquet.

    Parameters
    ----------
    campaign : Campaign or path
    out : path
        The campaign folder (created if needed). If it holds a manifest of the same campaign, finished
        chunks whose files match their checksums are kept and everything else is computed.
    scheduler : str, optional
        Address of an existing Dask scheduler (``tcp://host:port``). Default: start a
        ``LocalCluster`` of ``workers`` processes with one thread each, closed at the end.
    workers : int, optional
        Local cluster size (default 2); an error together with ``scheduler``.
    client : distributed.Client, optional
        Use this client (not closed here); overrides ``scheduler`` / ``workers``.
    progress : callable, optional
        Called with a :class:`CampaignProgress` at the start, after every chunk and at the end.
    max_attempts : int
        Attempts per chunk for failures that are not manipctl errors (a task raising, a worker lost
        too often); then the chunk is marked "failed" and the run goes on (a rerun retries it). A worker
        that dies mid-chunk is handled by Dask itself: the chunk is recomputed elsewhere.
    restart : bool
        Discard the folder's manifest and chunk files first.

    The folder must be new, empty, or a campaign folder (resumed; see
    :func:`manipctl.results.folders.check_out`); its writer's lock (``.DIR.lock`` beside it) is held for
    the whole run, so a second run on the same folder is refused. Chunk files the manifest does not list
    as done are deleted at the start: they are never read as results.

    Returns
    -------
    CampaignOutcome

    Raises
    ------
    ConfigError
        For a bad campaign, a folder holding another campaign, or a scheduler that cannot be reached.
    DesignError
        If a design cannot be built (no chunk of it can run).
    KeyboardInterrupt
        Passed on after cancelling the outstanding work and writing the manifest (finished chunks stay).
    """
    if not isinstance(campaign, Campaign):
        campaign = load_campaign(campaign)
    if not isinstance(max_attempts, int) or max_attempts < 1:
        raise ConfigError(f"max_attempts: must be an integer >= 1, got {max_attempts!r}")
    from manipctl.results.folders import check_out, hold

    folder = check_out(out, "campaign", overwrite=restart, resume=True)
    with hold(folder):
        return _run_campaign_locked(campaign, folder, scheduler=scheduler, workers=workers, client=client,
                                    progress=progress, max_attempts=max_attempts, restart=restart,
                                    connect_timeout_s=connect_timeout_s)


def _remove_unlisted_chunks(folder: Path, manifest: dict) -> list[str]:
    """Delete chunk files the manifest does not list as done (left by another run into this folder, or
    written just before a kill): DIR/chunks holds only results of this manifest."""
    listed = {Path(e["file"]).name for e in manifest["chunks"] if e.get("state") == "done"}
    removed = []
    for p in sorted((folder / store.CHUNK_DIR).glob("*.parquet")):
        if p.name not in listed:
            with contextlib.suppress(OSError):
                p.unlink()
                removed.append(p.name)
    return removed


def _run_campaign_locked(campaign: Campaign, folder: Path, *, scheduler, workers, client, progress, max_attempts,
                         restart, connect_timeout_s) -> CampaignOutcome:
    """:func:`run_campaign` with the folder checked and its writer's lock held."""
    folder.mkdir(parents=True, exist_ok=True)
    chunks = plan_chunks(campaign)
    t_start = time.perf_counter()
    if restart:
        for p in (folder / store.CHUNK_DIR).glob("chunk-*.parquet"):
            p.unlink()
        (folder / store.MANIFEST).unlink(missing_ok=True)
    store.remove_temp_files(folder)
    manifest = store.read_manifest(folder)
    if manifest is None:
        manifest = _new_manifest(campaign, chunks)
    else:
        _check_manifest(folder, manifest, campaign, chunks)
    entries = {c["id"]: c for c in manifest["chunks"]}
    recomputed = []
    for e in manifest["chunks"]:
        if e["state"] == "done":
            ok, reason = store.verify_chunk(folder, e)
            if not ok:
                recomputed.append(e["id"])
                e.update(state="pending", error=f"recomputed: {reason}")
        elif e["state"] == "failed":
            e["state"] = "pending"
    _remove_unlisted_chunks(folder, manifest)
    pending = [c for c in chunks if entries[c.id]["state"] != "done"]
    reused_rows = sum(entries[c.id]["rows"] for c in chunks if entries[c.id]["state"] == "done")
    run = {"started": _now(), "finished": None, "cluster": None, "status": "running",
           "reused_chunks": len(chunks) - len(pending), "computed_chunks": 0, "recomputed": recomputed,
           "failed": []}
    manifest["runs"].append(run)
    manifest["status"] = "incomplete"
    manifest["totals"] = _totals(manifest)
    store.write_manifest(folder, manifest)

    state = {"computed_rows": 0, "failed_rows": 0, "t0": None}

    def report(phase: str, message: str = "") -> None:
        if progress is None:
            return
        tot = _totals(manifest)
        elapsed = time.perf_counter() - t_start
        t0 = state["t0"]
        rate = state["computed_rows"] / (time.perf_counter() - t0) if t0 and state["computed_rows"] else 0.0
        progress(CampaignProgress(phase=phase, total=tot["rows"], done=tot["rows_done"], diverged=tot["diverged"],
                                  failed=state["failed_rows"],
                                  remaining=tot["rows"] - tot["rows_done"] - state["failed_rows"],
                                  reused=reused_rows, chunks_done=tot["chunks_done"], chunks_total=tot["chunks"],
                                  rate=rate, elapsed_s=elapsed, message=message))

    report("start", f"{len(pending)} of {len(chunks)} chunks to compute")
    failed: list[int] = []
    cluster = None
    own_client = client is None
    try:
        if pending:
            if client is None:
                client, cluster, run["cluster"] = _connect(scheduler, workers, connect_timeout_s)
            else:
                run["cluster"] = f"client of {_scheduler_address(client)}"
            store.write_manifest(folder, manifest)
            state["t0"] = time.perf_counter()
            failed = _drive(client, campaign, chunks, pending, folder, manifest, entries, run, state, report,
                            max_attempts)
        run["status"] = "complete" if not failed else "failed"
    except KeyboardInterrupt:
        run["status"] = "interrupted"
        raise
    except BaseException as exc:
        run["status"] = f"error: {type(exc).__name__}: {exc}"
        raise
    finally:
        if own_client and client is not None:
            _close(client, cluster)
        run["finished"] = _now()
        run["failed"] = failed
        manifest["totals"] = _totals(manifest)
        manifest["status"] = "complete" if manifest["totals"]["chunks_done"] == len(chunks) else "incomplete"
        store.write_manifest(folder, manifest)
    report("finished", run["status"])
    tot = manifest["totals"]
    return CampaignOutcome(folder=folder, total=tot["rows"], done=tot["rows_done"], diverged=tot["diverged"],
                           rejected=tot["rejected"], resampled=tot["resampled"],
                           reused_chunks=run["reused_chunks"], computed_chunks=run["computed_chunks"],
                           failed_chunks=tuple(failed), recomputed=tuple(recomputed),
                           wall_s=time.perf_counter() - t_start, complete=manifest["status"] == "complete",
                           manifest=manifest)


def _scheduler_address(client) -> str:
    try:
        return str(client.scheduler.address)
    except AttributeError:  # pragma: no cover - not a distributed.Client
        return type(client).__name__


def _close(client, cluster) -> None:
    # closing must not mask the run's own outcome (an interrupt, an error): failures are ignored
    with contextlib.suppress(Exception):
        client.close(timeout=10)
    if cluster is not None:
        with contextlib.suppress(Exception):
            cluster.close(timeout=10)


def _drive(client, campaign: Campaign, chunks, pending, folder: Path, manifest: dict, entries: dict, run: dict,
           state: dict, report, max_attempts: int) -> list[int]:
    """Submit designs and pending chunks, write results as they come; returns the chunks that failed."""
    from distributed import as_completed

    token = uuid.uuid4().hex[:10]
    by_id = {c.id: c for c in chunks}
    need = [e for e in campaign.designs if any(c.design == e.name for c in pending)]
    dec_futs: dict[tuple, Any] = {}
    ctx_futs: dict[str, Any] = {}

    try:
        addresses = list(client.scheduler_info().get("workers", {}))
    except Exception:  # noqa: BLE001 - placing the first designs is an optimisation only
        addresses = []
    busy: list[str] = []  # workers given a decomposition to start with

    def context_future(entry: DesignEntry):
        fut = ctx_futs.get(entry.name)
        if fut is not None and fut.status != "error":
            return fut
        key = entry.decomposition_key()
        dfut = dec_futs.get(key)
        if dfut is None or dfut.status == "error":
            # the first decompositions go to distinct workers (a preference, not a restriction), which
            # skip the warm-up below: their first chunk imports the simulator
            place = {}
            if len(busy) < len(addresses):
                busy.append(addresses[len(busy)])
                place = {"workers": [busy[-1]], "allow_other_workers": True}
            dfut = client.submit(make_decomposition, campaign, entry, key=f"campaign-decomposition-{entry.name}-"
                                 f"{uuid.uuid4().hex[:8]}", pure=False, **place)
            dec_futs[key] = dfut
        fut = client.submit(make_design, campaign, entry, dfut, key=f"campaign-design-{entry.name}-"
                            f"{uuid.uuid4().hex[:8]}", pure=False)
        ctx_futs[entry.name] = fut
        return fut

    def submit(chunk: Chunk):
        e = entries[chunk.id]
        e["attempts"] = int(e.get("attempts") or 0) + 1
        ctx = context_future(campaign.design(chunk.design))
        return client.submit(_run_chunk, ctx, chunk, key=f"campaign-chunk-{chunk.id:05d}-{token}-{e['attempts']}",
                             pure=False)

    # the designs first (every chunk waits for its design), then the other workers import the simulator
    # meanwhile (otherwise they would do it after, on their first chunk)
    summaries = {e.name: client.submit(_context_summary, context_future(e), pure=False,
                                       key=f"campaign-summary-{e.name}-{token}") for e in need}
    warm = [client.submit(_warm_worker, workers=[a], allow_other_workers=False, pure=False,
                          key=f"campaign-warm-{token}-{i}") for i, a in enumerate(addresses) if a not in busy]
    live: dict[str, tuple[Any, int]] = {}
    for c in pending:
        f = submit(c)
        live[f.key] = (f, c.id)
    ac = as_completed([f for f, _ in live.values()], with_results=False, loop=client.loop)
    failed: list[int] = []
    try:
        for fut in ac:
            _, cid = live.pop(fut.key)
            e = entries[cid]
            if fut.status == "finished":
                out: ChunkOutput = fut.result()
                fut.release()
                store.write_chunk_bytes(folder, cid, out.data)
                e.update(state="done", sha256=out.sha256, rows=out.rows, diverged=out.diverged,
                         rejected=out.rejected, resampled=out.resampled, worker=out.worker,
                         wall_s=round(out.wall_s, 6), error=None)
                run["computed_chunks"] += 1
                state["computed_rows"] += out.rows
                _collect_summaries(summaries, manifest)
                manifest["totals"] = _totals(manifest)
                store.write_manifest(folder, manifest)
                report("chunk")
                continue
            exc = fut.exception()
            fut.release()
            if isinstance(exc, ManipctlError):
                e.update(state="failed", error=f"{type(exc).__name__}: {exc}")
                raise exc
            text = f"{type(exc).__name__}: {exc}"
            if e["attempts"] < max_attempts:
                e["error"] = f"attempt {e['attempts']}: {text}"
                nf = submit(by_id[cid])
                live[nf.key] = (nf, cid)
                ac.add(nf)
                report("retry", f"chunk {cid}: {text}; resubmitted")
            else:
                e.update(state="failed", error=text)
                failed.append(cid)
                state["failed_rows"] += by_id[cid].n
                report("retry", f"chunk {cid} failed after {e['attempts']} attempts: {text}")
            store.write_manifest(folder, manifest)
        _collect_summaries(summaries, manifest, wait=True)
    finally:
        rest = [f for f, _ in live.values()] + list(summaries.values()) + list(ctx_futs.values()) \
            + list(dec_futs.values()) + warm
        if rest:
            with contextlib.suppress(Exception):  # cancelling is best effort (the scheduler may be gone)
                client.cancel(rest, force=True)
    return failed


def _collect_summaries(summaries: dict, manifest: dict, wait: bool = False) -> None:
    for name, f in list(summaries.items()):
        if f.status == "finished" or (wait and f.status == "pending"):
            try:
                summary = f.result(timeout=60)
            except Exception as exc:  # noqa: BLE001 - a summary is informative only
                manifest["designs"][name]["summary_error"] = f"{type(exc).__name__}: {exc}"
            else:
                manifest["designs"][name].update(summary)
                _emit_design_warnings(name, summary.get("warnings", ()))
            summaries.pop(name)
