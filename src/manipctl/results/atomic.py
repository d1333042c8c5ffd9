"""Atomic file writes: a reader never sees a half-written file.

Each write goes to a temporary file in the target's folder (``.NAME.XXXX.tmp``), is flushed and
fsync'ed, renamed over the target with :func:`os.replace`, and the folder is fsync'ed. A failing write
removes its temporary file and leaves any previous version of the target untouched.

A module of its own, light to import (no xarray, no pandas): the run folders
(:mod:`manipctl.results.store`), the campaign store (whose Dask workers import it) and the reports use it.
"""

from __future__ import annotations

import contextlib
import json
import os
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

from manipctl.results.folders import _fsync_dir
from manipctl.serialization import plain

__all__ = ["atomic_write", "atomic_write_json", "atomic_write_text"]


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


def atomic_write_json(path: str | os.PathLike, obj: Any) -> Path:
    """Atomically write strict JSON (sorted keys, indent 2; NaN/inf written as null)."""
    return atomic_write_text(path, json.dumps(plain(obj, nonfinite="none"), indent=2, sort_keys=True,
                                              allow_nan=False) + "\n")
