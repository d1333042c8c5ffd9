"""Compiling an export with the system C compiler, and loading it through cffi (for in-the-loop tests).

:func:`find_compiler` looks for ``$CC``, then ``cc``, ``gcc``, ``clang`` on ``PATH``.
:func:`check_export` compiles every source with the strict flags (:data:`STRICT_FLAGS`);
:func:`build_shared` links the export into a shared library and :func:`load_export` opens it with
cffi's ABI mode (cffi is an optional dependency: ``pip install manipctl[export]``).
"""

from __future__ import annotations

import os
import shlex
import shutil
import subprocess
from dataclasses import dataclass
from pathlib import Path

from manipctl.errors import ConfigError, ManipctlError
from manipctl.export.writer import STRICT_FLAGS

__all__ = ["NoCompilerError", "CompileError", "find_compiler", "check_export", "build_shared", "load_export",
           "LoadedExport"]


class NoCompilerError(ConfigError):
    """No C compiler on this machine (``$CC``, ``cc``, ``gcc``, ``clang``)."""


class CompileError(ManipctlError):
    """The generated code did not compile with the strict flags (a manipctl defect)."""


def find_compiler() -> list[str]:
    """The C compiler command (``$CC`` split like a shell would, or the first of cc, gcc, clang found)."""
    env = os.environ.get("CC")
    if env:
        cmd = shlex.split(env)
        if cmd and shutil.which(cmd[0]):
            return cmd
        raise NoCompilerError(f"$CC={env!r} is not a command on this machine")
    for name in ("cc", "gcc", "clang"):
        if shutil.which(name):
            return [name]
    raise NoCompilerError("no C compiler found ($CC, cc, gcc or clang on PATH)")


def _run(cmd: list[str], cwd: Path) -> None:
    proc = subprocess.run(cmd, cwd=cwd, capture_output=True, text=True)
    if proc.returncode != 0:
        msg = (proc.stderr or proc.stdout).strip().splitlines()
        raise CompileError(f"{' '.join(cmd)} failed in {cwd}: " + (" | ".join(msg[:6]) if msg else "no output"))


def _sources(folder: Path) -> list[str]:
    from manipctl.results.folders import read_manifest

    manifest = read_manifest(folder)
    if not isinstance(manifest, dict) or manifest.get("kind") != "export":
        raise ConfigError(f"{folder}: not an export folder (no export manifest.json)")
    return list(manifest["sources"])


def check_export(folder: str | os.PathLike, opt: str = "-O2") -> list[str]:
    """Compile every source of the export in ``folder`` with the strict flags (objects in a temporary
    folder, nothing written beside the sources). Returns the compiler command used.

    Raises
    ------
    NoCompilerError
        Without a C compiler.
    CompileError
        If a source does not compile warning-free.
    """
    import tempfile

    folder = Path(folder).resolve()
    cc = find_compiler()
    with tempfile.TemporaryDirectory(prefix="manipctl-export-check-") as tmp:
        for src in _sources(folder):
            _run([*cc, opt, *STRICT_FLAGS, "-I", str(folder), "-c", str(folder / src), "-o",
                  str(Path(tmp) / (src[:-2] + ".o"))], cwd=Path(tmp))
    return cc


def build_shared(folder: str | os.PathLike, out: str | os.PathLike, opt: str = "-O2",
                 extra: tuple[str, ...] = ()) -> Path:
    """Compile the export in ``folder`` with the strict flags into the shared library ``out``."""
    folder, out = Path(folder).resolve(), Path(out).resolve()
    cc = find_compiler()
    srcs = [str(folder / s) for s in _sources(folder)]
    _run([*cc, opt, *STRICT_FLAGS, "-fPIC", "-shared", "-I", str(folder), *srcs, *extra, "-o", str(out), "-lm"],
         cwd=out.parent)
    return out


@dataclass
class LoadedExport:
    """An export opened with cffi: ``ffi`` (the declarations) and ``lib`` (the functions)."""

    ffi: object
    lib: object
    path: Path


def load_export(folder: str | os.PathLike, cdef: str, library: str | os.PathLike, opt: str = "-O2") -> LoadedExport:
    """Build ``folder`` into ``library`` and open it with cffi (ABI mode), declaring ``cdef``
    (:func:`manipctl.export.c_source.cdef`)."""
    try:
        import cffi
    except ImportError:  # pragma: no cover - depends on the installation
        raise ConfigError("loading an export needs cffi (pip install 'manipctl[export]')") from None
    path = build_shared(folder, library, opt=opt)
    ffi = cffi.FFI()
    ffi.cdef(cdef)
    return LoadedExport(ffi=ffi, lib=ffi.dlopen(str(path)), path=path)
