"""Output folders that manipctl owns: the check before any computation, the writer's lock, and the
folder written as one unit.

Rules (docs/cli.md, "Output folders"):

* **Owned.** Every folder manipctl writes has a ``manifest.json`` whose ``kind`` says what it is
  (:data:`KINDS`: a ``run``, a ``study`` (also ``reproduce``), a ``campaign``, a ``certificate``).
  :func:`check_out` refuses, before anything is computed, an output path that is empty, a file, under a
  file, a non-empty folder that is not a manipctl folder, a folder of another kind (always, even with
  ``overwrite``), or a folder of the same kind unless ``overwrite`` (or, for a campaign, ``resume``)
  is given. An empty existing folder is fine.
* **One unit.** :func:`write_folder` builds the whole folder in a temporary sibling
  (``.NAME.tmp-XXXX``), records the SHA-256 of every file in its manifest (``sha256``), fsyncs, and
  swaps it into place as the last step (``renameat2(RENAME_EXCHANGE)`` where the system has it, so the
  path always names one complete folder, the old or the new; else two renames). The old folder is
  removed after the swap. :func:`verify_files` checks a folder against its manifest.
* **Locked.** A folder being written has a lock file beside it, ``.NAME.lock`` (the writer's pid and
  host), held with ``flock``: a second writer is refused with one line naming the pid; a lock left by a
  process that died (``kill -9``) is taken over, with a warning saying so. Temporary siblings left by
  a dead writer are removed by the next one.

Errors are :class:`FolderError` (a :class:`~manipctl.errors.ConfigError`: exit 2 on the command line),
one line naming the option, the path and the reason.
"""

from __future__ import annotations

import contextlib
import ctypes
import errno
import hashlib
import json
import os
import shutil
import socket
import tempfile
import threading
import warnings
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

from manipctl.errors import ConfigError

__all__ = [
    "KINDS",
    "MANIFEST",
    "FolderError",
    "check_out",
    "file_digests",
    "finish_manifest",
    "folder_kind",
    "hold",
    "lock_path",
    "read_manifest",
    "sha256_file",
    "verify_files",
    "write_folder",
]

MANIFEST = "manifest.json"
#: The kinds of folder manipctl writes (``manifest.json``'s ``kind``).
KINDS = ("run", "study", "campaign", "certificate", "export")
#: Largest manifest read to find a folder's kind (a campaign's manifest with its chunk table is the largest).
_MAX_MANIFEST_BYTES = 256 << 20
_TMP_TAG = ".tmp-"
_OLD_TAG = ".old-"


class FolderError(ConfigError):
    """An output folder that cannot be used or written (one line: option, path, reason)."""


def _a(kind: str) -> str:
    """``kind`` with its indefinite article ("a run", "an export")."""
    return ("an " if kind[:1] in "aeiou" else "a ") + kind


def _one_line(text: str) -> str:
    return " ".join(str(text).split())


def _oserror_text(exc: OSError) -> str:
    return _one_line(exc.strerror or str(exc))


# ------------------------------------------------------------------------------------------------
# what a folder is
# ------------------------------------------------------------------------------------------------
def read_manifest(folder: str | os.PathLike) -> dict | None:
    """``folder``'s manifest.json as a dict, or None when it is missing, unreadable, larger than the
    manifest cap or not a JSON object."""
    path = Path(folder) / MANIFEST
    try:
        with open(path, "rb") as fh:
            data = fh.read(_MAX_MANIFEST_BYTES + 1)
    except OSError:
        return None
    if len(data) > _MAX_MANIFEST_BYTES:
        return None
    try:
        m = json.loads(data.decode("utf-8"))
    except (UnicodeDecodeError, ValueError):
        return None
    return m if isinstance(m, dict) else None


def folder_kind(folder: str | os.PathLike) -> str | None:
    """The kind of manipctl folder ``folder`` is (one of :data:`KINDS`), or None.

    The manifest's ``kind``; for folders written before kinds were recorded: a campaign manifest (its
    ``format``), a run manifest (``package`` manipctl with a ``scenario``), a ``certificate.json``, or a
    study report (``verdicts.json``).
    """
    folder = Path(folder)
    m = read_manifest(folder)
    if m is not None:
        kind = m.get("kind")
        if kind in KINDS:
            return kind
        fmt = m.get("format")
        if isinstance(fmt, str) and fmt.startswith("manipctl.campaign"):
            return "campaign"
        if m.get("package") == "manipctl" and "scenario" in m:
            return "run"
    if (folder / "certificate.json").is_file():
        return "certificate"
    if (folder / "verdicts.json").is_file():
        return "study"
    return None


def _file_under(path: Path) -> Path | None:
    """The nearest existing ancestor of ``path`` if it is not a folder (a path "under a file")."""
    for anc in path.absolute().parents:
        if anc.exists():
            return None if anc.is_dir() else anc
    return None


def check_out(text: str | os.PathLike | None, kind: str, *, overwrite: bool = False, resume: bool = False,
              option: str = "--out") -> Path | None:
    """Check an output path for a folder of ``kind`` before any computation.

    Parameters
    ----------
    text : str or path or None
        The path given (None: no output, returns None).
    kind : str
        One of :data:`KINDS`.
    overwrite : bool
        Allow replacing an existing folder of the same kind.
    resume : bool
        Allow an existing folder of the same kind (a campaign resumes in its own folder).
    option : str
        The option named in messages.

    Returns
    -------
    Path or None

    Raises
    ------
    FolderError
        One line naming the option, the path and why.
    """
    if kind not in KINDS:  # pragma: no cover - a programming error
        raise ValueError(f"unknown folder kind {kind!r}")
    if text is None:
        return None
    if not str(os.fspath(text)).strip():
        raise FolderError(f"{option}: must be a non-empty path (got {str(os.fspath(text))!r})")
    out = Path(text)
    here = Path(os.path.abspath(os.getcwd()))
    target = Path(os.path.abspath(out))
    if target == here or target in here.parents:
        raise FolderError(f"{option}: {out} is the current folder or contains it; give the output a folder of its own")
    under = _file_under(out)
    if under is not None:
        raise FolderError(f"{option}: {out} is under {under}, which is a file, not a folder")
    if out.is_symlink() and not out.exists():
        raise FolderError(f"{option}: {out} is a dangling symbolic link")
    if out.exists():
        if not out.is_dir():
            raise FolderError(f"{option}: {out} exists and is not a folder")
        try:
            empty = next(out.iterdir(), None) is None
        except OSError as exc:
            raise FolderError(f"{option}: cannot list {out}: {_oserror_text(exc)}") from None
        if not empty:
            found = folder_kind(out)
            if found is None and (out / MANIFEST).is_file() and read_manifest(out) is None:
                raise FolderError(f"{option}: {out / MANIFEST}: unreadable {kind} manifest (not a JSON object, or "
                                  "not UTF-8); the folder's kind is unknown, so it is left alone: choose another "
                                  "folder")
            if found is None:
                raise FolderError(f"{option}: {out} exists and is not empty, and it is not {_a(kind)} folder (no "
                                  f"manipctl manifest); choose a new or empty folder (--overwrite replaces only a "
                                  f"{kind} folder)")
            if found != kind:
                raise FolderError(f"{option}: {out} is {_a(found)} folder, not {_a(kind)} folder; choose another "
                                  "folder (a folder of another kind is never replaced, even with --overwrite)")
            if not (overwrite or resume):
                raise FolderError(f"{option}: {out} exists and is not empty (it holds {_a(kind)} folder); use "
                                  "--overwrite to replace it, or choose another folder")
    return out


# ------------------------------------------------------------------------------------------------
# the lock
# ------------------------------------------------------------------------------------------------
def lock_path(out: str | os.PathLike) -> Path:
    """The lock file of the folder ``out``: ``.NAME.lock`` beside it."""
    out = Path(os.path.abspath(out))
    return out.parent / f".{out.name}.lock"


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def _lock_owner(text: str) -> int | None:
    try:
        return int(text.split()[0])
    except (IndexError, ValueError):
        return None


class _Lock:
    def __init__(self, out: Path, option: str):
        self.out, self.option = out, option
        self.path = lock_path(out)
        self.fd: int | None = None
        self.count = 0

    def acquire(self) -> None:
        import fcntl

        parent = self.path.parent
        try:
            parent.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise FolderError(f"{self.option}: cannot create {parent}: {_oserror_text(exc)}") from None
        for _ in range(20):
            try:
                fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
            except OSError as exc:
                raise FolderError(f"{self.option}: cannot write in {parent}: {_oserror_text(exc)}") from None
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError as exc:
                text = _read_fd(fd)
                os.close(fd)
                if exc.errno in (errno.EWOULDBLOCK, errno.EAGAIN, errno.EACCES):
                    pid = _lock_owner(text)
                    who = f"process {pid}" if pid is not None else "another process"
                    raise FolderError(f"{self.option}: {self.out} is being written by {who} (lock {self.path}); "
                                      "wait for it to finish or choose another folder") from None
                raise FolderError(f"{self.option}: cannot lock {self.path}: {_oserror_text(exc)}") from None
            try:
                same = os.fstat(fd).st_ino == os.stat(self.path).st_ino
            except FileNotFoundError:
                same = False
            if not same:  # the holder removed the file between our open and our lock: try again
                os.close(fd)
                continue
            old = _lock_owner(_read_fd(fd))
            if old is not None and old != os.getpid():
                state = "no longer running" if not _pid_alive(old) else "no longer holding it"
                warnings.warn(f"{self.out}: took over the stale lock of process {old} ({state}); "
                              f"{self.path}", UserWarning, stacklevel=4)
            try:
                os.ftruncate(fd, 0)
                os.pwrite(fd, f"{os.getpid()} {socket.gethostname()}\n".encode(), 0)
            except OSError as exc:
                os.close(fd)
                raise FolderError(f"{self.option}: cannot write the lock {self.path}: {_oserror_text(exc)}") from None
            self.fd = fd
            _clean_siblings(self.out)
            return
        raise FolderError(f"{self.option}: cannot lock {self.path}: it keeps being replaced")  # pragma: no cover

    def release(self) -> None:
        if self.fd is None:
            return
        with contextlib.suppress(OSError):
            if os.fstat(self.fd).st_ino == os.stat(self.path).st_ino:
                os.unlink(self.path)
        with contextlib.suppress(OSError):
            os.close(self.fd)
        self.fd = None


def _read_fd(fd: int) -> str:
    try:
        return os.pread(fd, 200, 0).decode("utf-8", "replace")
    except OSError:
        return ""


_HELD: dict[str, _Lock] = {}
_HELD_GUARD = threading.Lock()


def _forget_locks_in_child() -> None:
    """After ``fork``: the child holds none of its parent's writer locks.

    A flock belongs to the open file, which a forked child shares: a worker forked while a folder is being
    written (a figure or design pool) would keep the lock alive after its parent was killed, and the next
    writer would be refused in the moment before the orphaned worker exits. The child closes its copies of
    the lock files (the parent keeps its locks) and starts with a fresh registry.
    """
    global _HELD_GUARD
    for lock in list(_HELD.values()):
        if lock.fd is not None:
            with contextlib.suppress(OSError):
                os.close(lock.fd)
            lock.fd = None
    _HELD.clear()
    _HELD_GUARD = threading.Lock()  # another thread may have held it at the fork


if hasattr(os, "register_at_fork"):
    os.register_at_fork(after_in_child=_forget_locks_in_child)


@contextlib.contextmanager
def hold(out: str | os.PathLike, *, option: str = "--out") -> Iterator[Path]:
    """Hold the writer's lock of ``out`` (re-entrant within this process).

    Raises
    ------
    FolderError
        If another live process holds it, or the lock cannot be written (read-only or missing parent).
    """
    out = Path(out)
    key = str(lock_path(out))
    with _HELD_GUARD:
        lock = _HELD.get(key)
        if lock is None:
            lock = _Lock(out, option)
            lock.acquire()
            _HELD[key] = lock
        lock.count += 1
    try:
        yield out
    finally:
        with _HELD_GUARD:
            lock.count -= 1
            if lock.count == 0:
                _HELD.pop(key, None)
                lock.release()


def _clean_siblings(out: Path) -> None:
    """Remove temporary siblings of ``out`` left by a writer that died (called with the lock held);
    put back an old folder if a two-rename swap was cut between its renames."""
    out = Path(os.path.abspath(out))
    parent = out.parent
    try:
        names = os.listdir(parent)
    except OSError:
        return
    olds = sorted(n for n in names if n.startswith(f".{out.name}{_OLD_TAG}"))
    if not out.exists() and olds:
        with contextlib.suppress(OSError):
            os.rename(parent / olds[0], out)
            olds = olds[1:]
    for n in names:
        if n.startswith(f".{out.name}{_TMP_TAG}") or n in olds:
            shutil.rmtree(parent / n, ignore_errors=True)


# ------------------------------------------------------------------------------------------------
# digests and the manifest
# ------------------------------------------------------------------------------------------------
def sha256_file(path: str | os.PathLike, *, fsync: bool = False) -> str:
    """SHA-256 of a file (optionally fsync'ed on the way)."""
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
        if fsync:
            os.fsync(fh.fileno())
    return h.hexdigest()


def file_digests(folder: str | os.PathLike, *, fsync: bool = False) -> dict[str, str]:
    """``{relative path: SHA-256}`` of every file under ``folder`` except its manifest (POSIX separators)."""
    folder = Path(folder)
    out = {}
    for root, dirs, files in os.walk(folder):
        dirs.sort()
        for name in sorted(files):
            p = Path(root) / name
            rel = p.relative_to(folder).as_posix()
            if rel == MANIFEST:
                continue
            out[rel] = sha256_file(p, fsync=fsync)
        if fsync:
            _fsync_dir(Path(root))
    return out


def _fsync_dir(folder: Path) -> None:
    if os.name != "posix":  # pragma: no cover
        return
    fd = os.open(folder, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def finish_manifest(folder: str | os.PathLike, kind: str, manifest: dict[str, Any]) -> dict:
    """Write ``folder``/manifest.json: ``manifest`` with ``kind`` and the SHA-256 of every other file
    (``sha256``), atomically, after fsync'ing every file. Returns the manifest written."""
    from manipctl.results.atomic import atomic_write_json

    folder = Path(folder)
    m = dict(manifest)
    m["kind"] = kind
    m["sha256"] = file_digests(folder, fsync=True)
    atomic_write_json(folder / MANIFEST, m)
    return m


def verify_files(folder: str | os.PathLike, manifest: dict) -> None:
    """Check every file the manifest's ``sha256`` lists (a manifest without it is not checked).

    Raises
    ------
    ConfigError
        Naming the first file that is missing or whose content is not the one recorded.
    """
    folder = Path(folder)
    digests = manifest.get("sha256")
    if digests is None:
        return
    if not isinstance(digests, dict):
        raise ConfigError(f"{folder / MANIFEST}: 'sha256' must map file names to digests")
    for rel, digest in sorted(digests.items()):
        p = folder / rel
        if not p.is_file():
            raise ConfigError(f"{p}: missing (listed in {MANIFEST}); the folder is incomplete")
        try:
            got = sha256_file(p)
        except OSError as exc:
            raise ConfigError(f"{p}: cannot read: {_oserror_text(exc)}") from None
        if got != digest:
            raise ConfigError(f"{p}: does not belong to this folder (its SHA-256 differs from the one in "
                              f"{MANIFEST}); the folder was changed or mixed with another one")


# ------------------------------------------------------------------------------------------------
# writing a folder as one unit
# ------------------------------------------------------------------------------------------------
_RENAME_EXCHANGE = 2
_AT_FDCWD = -100


def _exchange(a: Path, b: Path) -> bool:
    """Atomically swap two paths (Linux renameat2 RENAME_EXCHANGE); False where unsupported."""
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        fn = libc.renameat2
    except (OSError, AttributeError):
        return False
    fn.argtypes = [ctypes.c_int, ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p, ctypes.c_uint]
    fn.restype = ctypes.c_int
    if fn(_AT_FDCWD, os.fsencode(a), _AT_FDCWD, os.fsencode(b), _RENAME_EXCHANGE) == 0:
        return True
    err = ctypes.get_errno()
    if err in (errno.ENOSYS, errno.EINVAL, errno.ENOTSUP, errno.EOPNOTSUPP):
        return False
    raise OSError(err, os.strerror(err), str(b))


def _commit(tmp: Path, out: Path) -> None:
    """Put the complete folder ``tmp`` at ``out`` (the old ``out``, if any, removed after)."""
    parent = out.parent
    if out.exists():
        if _exchange(tmp, out):
            _fsync_dir(parent)
            shutil.rmtree(tmp, ignore_errors=True)
            return
        old = parent / f".{out.name}{_OLD_TAG}{os.getpid()}"
        os.rename(out, old)
        os.rename(tmp, out)
        _fsync_dir(parent)
        shutil.rmtree(old, ignore_errors=True)
        return
    os.rename(tmp, out)
    _fsync_dir(parent)


def write_folder(out: str | os.PathLike, kind: str, build: Callable[[Path], dict | None], *,
                 overwrite: bool = True, option: str = "--out") -> Path:
    """Write the folder ``out`` of ``kind`` as one unit.

    ``build(tmp)`` writes every file into the empty temporary folder ``tmp`` and returns the manifest
    (a dict; ``kind`` and ``sha256`` are added here and it is written last as ``manifest.json``).
    Then the folder is swapped into place; on any failure the temporary folder is removed and ``out``
    is left as it was.

    Raises
    ------
    FolderError
        If ``out`` cannot take a folder of ``kind`` (see :func:`check_out`) or is locked by another writer.
    OSError
        If writing fails (e.g. a full disk): nothing is left half-written.
    """
    given = Path(out)
    check_out(given, kind, overwrite=overwrite, option=option)
    out = Path(os.path.abspath(given))
    with hold(out, option=option):
        parent = out.parent
        tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}{_TMP_TAG}", dir=parent))
        try:
            umask = os.umask(0)
            os.umask(umask)
            os.chmod(tmp, 0o777 & ~umask)  # mkdtemp's 0700 would become the folder's mode
            manifest = build(tmp)
            finish_manifest(tmp, kind, manifest or {})
            _fsync_dir(tmp)
            _commit(tmp, out)
        except BaseException:
            shutil.rmtree(tmp, ignore_errors=True)
            raise
    return given
