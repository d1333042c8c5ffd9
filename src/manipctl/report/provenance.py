"""The reproducibility block of a study report: what ran, on what code, with which settings.

:func:`reproducibility_block` returns a JSON-ready dict (written into the study folder's
``manifest.json``, ``verdicts.json`` and ``parameters.json``, and shown at the top of ``report.html`` and
``report.md``)::

    command        the command line (as given to the runner)
    mode           "quick" or "full"
    code           {"git_commit", "git_dirty", "git_changed_paths"} of the checkout the package was imported
                   from, or {"git_commit": None, "version": manipctl.__version__} outside a git checkout
    versions       python, manipctl, numpy, numba, scipy, cvxpy, clarabel, ... (those importable)
    platform       the OS / machine string, the processor and the number of CPUs
    config_hash    SHA-256 of the canonical configuration (:func:`config_hash`)
    studies        per study: the RK4 steps, control periods, coordinator periods and horizons of its runs
                   (the values the simulator used, from the runs' own attributes)

The configuration hash covers the study definitions (every field of each :class:`~manipctl.studies.spec.Study`
except where its file lives), every planned record (design options, scenario, payload range, trajectory,
certificate settings and the content hash of its robot), the mode and the decomposition's samples and
seed. It does not depend on the machine, the time or the output folder: two runs of the same
configuration give the same hash.
"""

from __future__ import annotations

import importlib
import math
import os
import platform
import subprocess
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

__all__ = ["VERSION_PACKAGES", "code_identity", "config_data", "config_hash", "package_versions",
           "platform_info", "reproducibility_block", "study_settings"]

#: The packages whose versions the block lists (those that import).
VERSION_PACKAGES = ("numpy", "numba", "scipy", "cvxpy", "clarabel", "xarray", "matplotlib")


def _plain(obj: Any) -> Any:
    """Plain JSON data of a study value (dataclasses, option objects, mappings, tuples, numpy values; non-finite
    floats as "nan" / "inf" / "-inf"): :func:`manipctl.serialization.plain`."""
    from manipctl.serialization import plain

    return plain(obj, nonfinite="string", objects=True)


def _study_data(study) -> dict:
    d = _plain(study)
    for k in ("source", "base_dir"):  # where the file lives is not configuration
        d.pop(k, None)
    return d


def config_data(plans: Sequence[tuple[Any, Sequence[Any]]], *, quick: bool, samples: int, seed: int,
                robot_hash=None) -> dict:
    """The canonical configuration of a reproduction: ``plans`` are (Study, [PlannedRun, ...]) pairs.

    ``robot_hash(ref)`` gives the content hash of a planned run's robot (default: load it).
    """
    if robot_hash is None:
        from manipctl.description import load_robot

        cache: dict[str, str] = {}

        def robot_hash(ref: str) -> str:
            if ref not in cache:
                cache[ref] = load_robot(ref).content_hash()
            return cache[ref]

    studies = []
    for study, planned in plans:
        runs = []
        for p in planned:
            runs.append({"case": p.case, "kind": p.kind, "params": _plain(p.params),
                         "robot": robot_hash(p.robot_ref), "payload_range": _plain(p.payload_range),
                         "trajectory": _plain(p.trajectory),
                         "options": None if p.options is None else _plain(p.options.to_dict()),
                         "scenario": None if p.scenario is None else _plain(p.scenario.to_dict()),
                         "certify": _plain(p.certify)})
        studies.append({"study": _study_data(study), "runs": runs})
    return {"mode": "quick" if quick else "full", "samples": int(samples), "seed": int(seed), "studies": studies}


def config_hash(data: dict) -> str:
    """SHA-256 (hex) of the canonical JSON of :func:`config_data`."""
    from manipctl.serialization import content_hash

    return content_hash(data)


def _git(args: Sequence[str], cwd: Path) -> str | None:
    try:
        proc = subprocess.run(["git", *args], cwd=cwd, capture_output=True, text=True, timeout=20, check=False)
    except (OSError, subprocess.SubprocessError):
        return None
    return proc.stdout if proc.returncode == 0 else None


def code_identity(path: str | os.PathLike | None = None) -> dict:
    """The git commit of the checkout holding ``path`` (default: this package's source) and whether its
    work tree has changes; outside a git checkout, the package version only."""
    from manipctl import __version__

    here = Path(path) if path is not None else Path(__file__).resolve().parent
    top = _git(["rev-parse", "--show-toplevel"], here)
    if top and path is None:
        # an installed copy inside some other repository (a venv in a project) is not a checkout of manipctl
        init = Path(__file__).resolve().parent.parent / "__init__.py"
        if _git(["ls-files", "--error-unmatch", str(init)], here) is None:
            top = None
    commit = _git(["rev-parse", "HEAD"], here) if top else None
    if not commit:
        return {"git_commit": None, "git_dirty": None, "version": __version__,
                "note": "not a git checkout: the package version identifies the code"}
    status = _git(["status", "--porcelain", "--untracked-files=normal"], here)
    changed = [] if status is None else [ln[3:] for ln in status.splitlines() if ln.strip()]
    return {"git_commit": commit.strip(), "git_dirty": bool(changed), "git_changed_paths": len(changed),
            "version": __version__}


def package_versions(packages: Sequence[str] = VERSION_PACKAGES) -> dict:
    """``{"python": ..., "manipctl": ..., package: version}`` for the packages that import."""
    from manipctl import __version__

    out = {"python": platform.python_version(), "manipctl": __version__}
    for name in packages:
        try:
            mod = importlib.import_module(name)
        except Exception:  # noqa: BLE001 - not installed or broken: not listed
            continue
        out[name] = str(getattr(mod, "__version__", "unknown"))
    return out


def _cpu_name() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text(encoding="utf-8", errors="replace").splitlines():
            if line.lower().startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def platform_info() -> dict:
    return {"platform": platform.platform(), "machine": platform.machine(), "cpu": _cpu_name(),
            "cpus": os.cpu_count(), "python_implementation": platform.python_implementation(),
            "executable_bits": "64" if sys.maxsize > 2**32 else "32"}


def _distinct(values) -> list:
    out: list = []
    for v in values:
        if v is None:
            continue
        v = float(v)
        if not any(math.isclose(v, w, rel_tol=1e-12, abs_tol=0.0) for w in out):
            out.append(v)
    return sorted(out)


def study_settings(result) -> dict:
    """Steps, control periods, coordinator periods and horizons of a study's runs (from the runs' own
    attributes; the planned scenario where a run has none), and the mode."""
    steps, periods, coords, horizons = [], [], [], []
    for r in result.records:
        if r.kind != "simulation":
            continue
        res, sc = r.result, r.planned.scenario
        attr = getattr(res, "_attr", None)

        def get(name, fallback):
            try:
                v = attr(name) if attr is not None else None
            except Exception:  # noqa: BLE001 - a stored result without that attribute
                v = None
            return fallback if v is None else v

        steps.append(get("step", sc.step))
        periods.append(get("control_period", sc.control_period))
        c = get("coordinator_period", None)
        if c is None and r.planned.options is not None:
            c = r.planned.options.coordinator_period
        if c:  # 0 / None: no coordinator
            coords.append(c)
        horizons.append(sc.duration)
    s = result.study
    return {"id": s.id, "slug": s.slug, "mode": "quick" if result.quick else "full", "step_s": _distinct(steps),
            "control_period_s": _distinct(periods), "coordinator_period_s": _distinct(coords),
            "horizon_s": _distinct(horizons),
            "runs": sum(1 for r in result.records if r.kind == "simulation")}


def reproducibility_block(results: Sequence[Any], *, command: str, quick: bool, config: dict,
                          samples: int, seed: int) -> dict:
    """The block described in the module docstring (``config`` from :func:`config_data`)."""
    return {"command": command, "mode": "quick" if quick else "full", "code": code_identity(),
            "versions": package_versions(), "platform": platform_info(), "config_hash": config_hash(config),
            "config_hash_of": "the study definitions, every planned design and scenario, the robots' content, "
                              "the mode, samples and seed (manipctl.serialization.content_hash)",
            "decomposition": {"samples": int(samples), "seed": int(seed)},
            "studies": [study_settings(r) for r in results]}
