"""Every ```python block of README.md runs as written, and the public API it uses is ``manipctl``'s own.

Each block runs in a fresh namespace, in this process (the compiled kernels are shared with the rest of
the suite), with the repository as the working directory.
"""

from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest

import manipctl

README = Path(__file__).resolve().parents[1] / "README.md"
_BLOCK = re.compile(r"^```python[ \t]*\n(.*?)^```[ \t]*$", re.S | re.M)


def python_blocks(text: str) -> list[tuple[int, str]]:
    """(line number of the opening fence, code) of every ```python block."""
    return [(text.count("\n", 0, m.start()) + 1, m.group(1)) for m in _BLOCK.finditer(text)]


BLOCKS = python_blocks(README.read_text(encoding="utf-8"))


def test_readme_has_python_examples():
    assert len(BLOCKS) >= 2
    assert all(code.strip() for _, code in BLOCKS)


def test_block_extraction():
    text = "a\n```python\nx = 1\n```\n```\nshell\n```\n```python\ny = 2\n```\n"
    assert python_blocks(text) == [(2, "x = 1\n"), (8, "y = 2\n")]


@pytest.mark.parametrize("line, code", BLOCKS, ids=[f"README.md:{line}" for line, _ in BLOCKS])
def test_readme_example_runs(line, code, monkeypatch, capsys):
    monkeypatch.chdir(README.parent)
    exec(compile(code, f"README.md:{line}", "exec"), {"__name__": "__readme__"})
    capsys.readouterr()


@pytest.mark.parametrize("line, code", BLOCKS, ids=[f"README.md:{line}" for line, _ in BLOCKS])
def test_readme_examples_import_from_the_public_api(line, code):
    """The examples import manipctl's names from ``manipctl``, and each of them is in ``__all__``."""
    for node in ast.walk(ast.parse(code)):
        if isinstance(node, ast.ImportFrom) and (node.module or "").startswith("manipctl"):
            assert node.module == "manipctl", f"README.md:{line}: imports from {node.module}"
            for alias in node.names:
                assert alias.name in manipctl.__all__, f"README.md:{line}: {alias.name} is not in manipctl.__all__"


def test_public_api_names_resolve():
    for name in manipctl.__all__:
        assert getattr(manipctl, name) is not None, name
    assert set(manipctl.__all__) <= set(dir(manipctl))
    assert manipctl.design_for_robot.__module__ == "manipctl.design.api"
    assert manipctl.read_run.__module__ == "manipctl.results.store"


def test_design_is_the_subpackage_and_calls_the_design_function(monkeypatch):
    """``manipctl.design`` stays the subpackage (``import manipctl.design`` binds it) and calling it is
    ``manipctl.design.api.design``."""
    import manipctl.design as package
    import manipctl.design.api as api

    assert package is manipctl.design
    seen = []
    monkeypatch.setattr(api, "design", lambda *a, **k: seen.append((a, k)) or "designed")
    assert manipctl.design(1, "local", trajectory=None) == "designed"
    assert seen == [((1, "local"), {"trajectory": None})]
