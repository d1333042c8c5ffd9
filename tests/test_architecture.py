"""Import direction: every module under src/manipctl imports only its own layer or the layers below it.

The pipeline, bottom to top: foundation -> description -> dynamics -> decomposition -> design ->
simulation -> results -> studies / campaigns -> report -> cli. A module may import ``manipctl.*`` modules of its
own layer and of lower layers, never of a higher one. Every import statement counts: absolute and
relative, at module level, inside functions and under ``if TYPE_CHECKING``. ``manipctl/__init__.py``
(the public-API facade, whose names load lazily) is exempt as an importer.
"""

from __future__ import annotations

import ast
from dataclasses import dataclass
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src"
PACKAGE = SRC / "manipctl"

#: Layer of each top-level module and subpackage of manipctl (higher may import lower, never the reverse).
#: The foundation modules get the lowest ranks, each decided by what it imports.
LAYERS: dict[str, int] = {
    "errors": 0,         # the exception classes; imports nothing of manipctl
    "serialization": 0,  # canonical JSON and content hashes; imports nothing of manipctl
    "_jit": 0,           # numba plumbing: cache keys and compile lock, intrinsics, vector width, thread pool
    "_lazy": 0,          # package attributes loaded on first access; imports nothing of manipctl
    "children": 0,       # child processes that die with their parent; imports nothing of manipctl
    "limits": 1,         # the stated ranges of every input and their checks; imports errors
    "checks": 1,         # one way to report a configuration file's problems; imports errors
    "trajectory": 1,     # desired motions; imports errors and serialization
    "yamlio": 2,         # the YAML reader with limits; imports errors and limits
    "description": 3,    # robot files -> Robot
    "dynamics": 4,       # Robot -> IntegratedModel, compiled kernels
    "decomposition": 5,  # regions, bounds, interval enclosures
    "validation": 5,     # cross-checks of the model against other engines (MuJoCo's dcmotor)
    "design": 6,         # controllers and their certificates
    "simulation": 7,     # the sampled-data loop, its SimResult and metric accumulator
    "results": 8,        # run folders, stored runs, metric tables, a run's physical flags
    "studies": 9,        # case studies, rules
    "campaigns": 9,      # robustness campaigns on Dask (spec, engine, chunk store, campaign report)
    "export": 9,         # a saved design's laws as C for the drives (reads run folders, writes its own)
    "report": 10,        # figures, reports, reproduce (runs studies and writes their report)
    "cli": 11,           # the command line
}

#: The facade ``manipctl`` itself as an import target: ``__version__`` is defined there (it costs nothing);
#: any other name of it reaches the whole public API, which only the top layer may use.
FACADE_FOUNDATION_NAMES = frozenset({"__version__"})
TOP = max(LAYERS.values())


@dataclass(frozen=True)
class Violation:
    path: str
    line: int
    importer: str
    target: str
    importer_layer: str
    target_layer: str

    def __str__(self) -> str:
        return (f"{self.path}:{self.line}: {self.importer} ({self.importer_layer}) imports {self.target} "
                f"({self.target_layer}), a higher layer")


def _layer_name(rank: int) -> str:
    names = [k for k, v in LAYERS.items() if v == rank]
    return names[0] if rank > 2 else "foundation"


def module_name(path: Path) -> str:
    """``src/manipctl/a/b.py`` -> ``manipctl.a.b``; ``src/manipctl/a/__init__.py`` -> ``manipctl.a``."""
    parts = list(path.relative_to(SRC).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _is_module(dotted: str) -> bool:
    """Is ``manipctl.x.y`` a module or package of the source tree?"""
    p = SRC.joinpath(*dotted.split("."))
    return p.with_suffix(".py").is_file() or (p / "__init__.py").is_file()


def imports_of(tree: ast.AST, module: str, is_package: bool) -> list[tuple[int, str, str | None]]:
    """Every import of ``manipctl.*`` in ``tree``: (line, target module, imported name or None)."""
    package = module if is_package else module.rpartition(".")[0]
    out: list[tuple[int, str, str | None]] = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out += [(node.lineno, a.name, None) for a in node.names
                    if a.name == "manipctl" or a.name.startswith("manipctl.")]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                if node.level > 1:
                    base = base[: len(base) - (node.level - 1)]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            if target != "manipctl" and not target.startswith("manipctl."):
                continue
            for a in node.names:
                sub = f"{target}.{a.name}"
                # ``from manipctl.x import y``: y may be a submodule (then that is the target) or a name
                if a.name != "*" and _is_module(sub):
                    out.append((node.lineno, sub, None))
                else:
                    out.append((node.lineno, target, a.name))
    return out


def layer_of(dotted: str, name: str | None = None) -> int:
    """The layer of module ``manipctl.x...`` (``name``: the name imported from it, for the facade)."""
    parts = dotted.split(".")
    if parts == ["manipctl"]:
        return 0 if name in FACADE_FOUNDATION_NAMES else TOP
    top = parts[1]
    if top not in LAYERS:
        raise KeyError(f"{dotted}: manipctl.{top} has no layer in tests/test_architecture.py LAYERS")
    return LAYERS[top]


def check_source(source: str, module: str, path: str, *, is_package: bool = False) -> list[Violation]:
    """The upward imports of one module's source text."""
    tree = ast.parse(source, filename=path)
    mine = layer_of(module)
    found: list[Violation] = []
    for line, target, name in imports_of(tree, module, is_package):
        theirs = layer_of(target, name)
        if theirs > mine:
            shown = target if name is None or target != "manipctl" else f"{target}.{name}"
            v = Violation(path, line, module, shown, _layer_name(mine), _layer_name(theirs))
            if v not in found:  # one line per import statement and target (not per imported name)
                found.append(v)
    return found


def source_files() -> list[Path]:
    return sorted(p for p in PACKAGE.rglob("*.py") if p != PACKAGE / "__init__.py")


# ------------------------------------------------------------------------------------------------
def test_every_module_has_a_layer():
    tops = {p.relative_to(PACKAGE).parts[0].removesuffix(".py") for p in source_files()}
    assert tops - set(LAYERS) == set(), "add these to LAYERS (with their reason)"
    assert set(LAYERS) - tops == set(), "LAYERS names modules that do not exist"


def test_no_module_imports_a_higher_layer():
    violations: list[Violation] = []
    for f in source_files():
        rel = f.relative_to(SRC.parent).as_posix()
        violations += check_source(f.read_text(encoding="utf-8"), module_name(f), rel,
                                   is_package=f.name == "__init__.py")
    assert not violations, "upward imports:\n" + "\n".join(map(str, violations))


# ------------------------------------------------------------------------------------------------
# the checker itself
# ------------------------------------------------------------------------------------------------
def test_the_checker_catches_an_absolute_upward_import():
    src = "import numpy as np\nfrom manipctl.errors import ConfigError\nfrom manipctl.cli.common import console\n"
    (v,) = check_source(src, "manipctl.description.robot", "synthetic.py")
    assert (v.path, v.line, v.target, v.importer_layer, v.target_layer) == (
        "synthetic.py", 3, "manipctl.cli.common", "description", "cli")
    assert str(v) == ("synthetic.py:3: manipctl.description.robot (description) imports manipctl.cli.common "
                      "(cli), a higher layer")


def test_the_checker_catches_a_relative_upward_import_inside_a_function():
    src = ("from .scenario import Scenario\n"
           "\n"
           "def f():\n"
           "    from ..results import store\n"
           "    from ..results.metrics import compute_metrics\n"
           "    import manipctl.studies.runner\n"
           "    return store, compute_metrics\n")
    found = check_source(src, "manipctl.simulation.engine", "engine.py")
    assert [(v.line, v.target) for v in found] == [
        (4, "manipctl.results.store"), (5, "manipctl.results.metrics"), (6, "manipctl.studies.runner")]
    # in a package's __init__, "." is the package itself
    (v,) = check_source("from .. import report\n", "manipctl.studies", "studies/__init__.py", is_package=True)
    assert v.target == "manipctl.report"


def test_the_checker_allows_downward_and_same_layer_imports_and_the_facade_version():
    src = ("from manipctl import __version__\n"
           "from manipctl.simulation import simulate\n"
           "from manipctl.results.store import write_run\n"
           "from . import spec\n"
           "from manipctl.errors import ConfigError\n")
    assert check_source(src, "manipctl.studies.runner", "runner.py") == []
    (v,) = check_source("from manipctl import simulate\n", "manipctl.design.api", "api.py")
    assert v.target == "manipctl.simulate" and v.target_layer == "cli"


def test_the_checker_orders_the_foundation():
    (v,) = check_source("from manipctl.limits import check_real\n", "manipctl.errors", "errors.py")
    assert v.target == "manipctl.limits"
    assert check_source("from manipctl.limits import check_real\n", "manipctl.yamlio", "yamlio.py") == []


def test_an_unknown_top_level_module_is_an_error():
    with pytest.raises(KeyError, match="manipctl.nowhere has no layer"):
        check_source("from manipctl.nowhere import x\n", "manipctl.cli.main", "main.py")
