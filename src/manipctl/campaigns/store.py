"""The campaign folder on disk: the manifest and one Parquet file per finished chunk.

Layout of an output folder ``DIR``::

    DIR/manifest.json              campaign (file text, normalised form, hash), package version, seeds,
                                   the chunk plan and every chunk's state, checksum and counters, and a
                                   log of the runs (invocations) that worked on it
    DIR/chunks/chunk-00000.parquet one file per finished chunk (a chunk is one design x a slice of
    DIR/chunks/chunk-00001.parquet scenario ids, computed as one compiled batch)
    DIR/report/                    written by ``manipctl campaign-report``

Every file is written atomically (:func:`manipctl.results.store.atomic_write`: temporary file in the
same folder, flush + fsync, rename, fsync of the folder). A chunk counts as finished only when the
manifest says ``"state": "done"`` *and* the file's SHA-256 equals the manifest's; anything else (a
missing, truncated, corrupt or foreign file) is recomputed. ``pandas.read_parquet(DIR / "chunks")``
reads the whole table (temporary files start with a dot and are ignored by Arrow).
"""

from __future__ import annotations

import contextlib
import hashlib
import io
import json
from pathlib import Path
from typing import Any

from manipctl.errors import ConfigError
from manipctl.results.atomic import atomic_write, atomic_write_json

__all__ = [
    "CHUNK_DIR",
    "MANIFEST",
    "chunk_relpath",
    "read_chunk_table",
    "read_manifest",
    "remove_temp_files",
    "sha256_bytes",
    "sha256_file",
    "table_to_parquet_bytes",
    "verify_chunk",
    "write_chunk_bytes",
    "write_manifest",
]

MANIFEST = "manifest.json"
CHUNK_DIR = "chunks"
_PARQUET_COMPRESSION = "zstd"


def chunk_relpath(chunk_id: int) -> str:
    """Path of a chunk's file relative to the campaign folder."""
    return f"{CHUNK_DIR}/chunk-{int(chunk_id):05d}.parquet"


def sha256_bytes(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def sha256_file(path: str | Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def table_to_parquet_bytes(table) -> bytes:
    """A pyarrow Table as Parquet bytes (deterministic: same table, same bytes)."""
    import pyarrow.parquet as pq

    buf = io.BytesIO()
    pq.write_table(table, buf, compression=_PARQUET_COMPRESSION)
    return buf.getvalue()


def write_chunk_bytes(folder: str | Path, chunk_id: int, data: bytes) -> Path:
    """Atomically write a chunk's Parquet bytes; returns the file path."""
    path = Path(folder) / chunk_relpath(chunk_id)

    def writer(tmp: Path) -> None:
        with open(tmp, "wb") as fh:
            fh.write(data)

    return atomic_write(path, writer)


def verify_chunk(folder: str | Path, entry: dict) -> tuple[bool, str]:
    """Check a chunk that the manifest says is done: file present and its SHA-256 as recorded.

    Returns
    -------
    (ok, reason)
        ``reason`` says what is wrong ("" when ok).
    """
    path = Path(folder) / entry["file"]
    if not path.is_file():
        return False, "file missing"
    try:
        digest = sha256_file(path)
    except OSError as exc:
        return False, f"unreadable ({exc})"
    if digest != entry.get("sha256"):
        return False, "checksum mismatch (corrupt or half-written file)"
    return True, ""


def read_chunk_table(folder: str | Path, entry: dict):
    """Read a finished chunk's table after checking its checksum.

    Raises
    ------
    ConfigError
        If the file is missing or corrupt (rerun the campaign to recompute it).
    """
    import pyarrow.parquet as pq

    ok, reason = verify_chunk(folder, entry)
    if not ok:
        raise ConfigError(f"{Path(folder) / entry['file']}: {reason}; rerun the campaign to recompute chunk "
                          f"{entry['id']}")
    return pq.read_table(Path(folder) / entry["file"])


def read_manifest(folder: str | Path) -> dict | None:
    """The folder's manifest, or None if there is none.

    Raises
    ------
    ConfigError
        If the manifest exists but is not a campaign manifest (unreadable JSON, another format).
    """
    path = Path(folder) / MANIFEST
    if not path.exists():
        return None
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        raise ConfigError(f"{path}: unreadable campaign manifest ({exc}); use another --out folder or --restart")
    from manipctl.campaigns.spec import FORMAT

    if not isinstance(data, dict) or data.get("format") != FORMAT:
        raise ConfigError(f"{path}: not a campaign manifest of format {FORMAT!r}; use another --out folder")
    return data


def write_manifest(folder: str | Path, manifest: dict[str, Any]) -> Path:
    """Atomically write the manifest (strict JSON)."""
    return atomic_write_json(Path(folder) / MANIFEST, manifest)


def remove_temp_files(folder: str | Path) -> list[str]:
    """Remove temporary files left by an interrupted atomic write; returns their names."""
    removed = []
    for sub in (Path(folder), Path(folder) / CHUNK_DIR):
        if not sub.is_dir():
            continue
        for p in sub.glob(".*.tmp"):
            with contextlib.suppress(OSError):
                p.unlink()
                removed.append(p.name)
    return removed
