"""The repository stands on its own: user-facing text cites only what ships with it.

Scanned: every line of ``src/**/*.py`` (docstrings, strings, comments and the generated report text
of ``src/manipctl/report``), ``src/**/*.yaml`` (robot catalog, study files and their claim text),
``docs/*.md``, ``README.md`` and ``examples/``. Failures name the file and the line.

1. No reference to material that is not shipped: the reconstruction the methods were drawn from
   ("spec §4.3", "spec Q5", "the spec's ...", "../shared", "shared/spec") or the tracker's issues
   ("issue 12", "the simulation issue", "issues show").
2. Every "methods §N" / "docs/methods.md §N" reference, and every section reference inside
   docs/methods.md itself, names a section heading that exists in docs/methods.md.
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
METHODS = ROOT / "docs" / "methods.md"

FORBIDDEN = [
    ("reference to the unshipped methods reconstruction", re.compile(r"\bspec\s*§", re.I)),
    ("reference to the unshipped methods reconstruction", re.compile(r"\bspec\s+Q\d", re.I)),
    ("reference to the unshipped methods reconstruction", re.compile(r"\bspec(?:'s)? section\b", re.I)),
    ("reference to the unshipped methods reconstruction", re.compile(r"\bspec methods\.md\b", re.I)),
    ("reference to the unshipped methods reconstruction", re.compile(r"\bthe spec's\b", re.I)),
    ("reference to the unshipped methods reconstruction", re.compile(r"\bmanipctl spec\b", re.I)),
    ("path outside the repository", re.compile(r"\.\./shared")),
    ("path outside the repository", re.compile(r"\bshared/spec\b")),
    ("reference to an issue", re.compile(r"\bissues?\s*#\s*\d+|\bissue\s+\d+", re.I)),
    ("reference to an issue", re.compile(r"\b(?:the [\w-]+|simulation|design|methods) issue(?:'s)?\b", re.I)),
    ("reference to an issue", re.compile(r"\bissues show\b|\bsee the issues\b", re.I)),
]

#: "methods §4.3", "docs/methods.md §4.3, §5", "methods §4-§7"
METHODS_REF = re.compile(r"\bmethods(?:\.md)?\s+((?:§\s?\d+(?:\.\d+)*(?:\s*(?:,|-|–|and|or|/)\s*)?)+)")
SECTION = re.compile(r"§\s?(\d+(?:\.\d+)*)")
#: a heading of docs/methods.md: "## §4. Title", "### §4.3 Title"
HEADING = re.compile(r"^#{2,6}\s+§(\d+(?:\.\d+)*)\.?\s")
#: inside docs/methods.md, a "§N" that belongs to another document: "docs/certificates.md §1-§6"
OTHER_DOC_REF = re.compile(r"\b[\w./-]+\.md\s+((?:§\s?\d+(?:\.\d+)*(?:\s*(?:,|-|–|and|or|/)\s*)?)+)")


def _files() -> list[Path]:
    out: list[Path] = []
    for pattern in ("src/**/*.py", "src/**/*.yaml", "src/**/*.yml", "docs/*.md", "examples/**/*.py",
                    "examples/**/*.yaml", "examples/**/*.md"):
        out.extend(p for p in ROOT.glob(pattern) if "egg-info" not in p.parts and "__pycache__" not in p.parts)
    readme = ROOT / "README.md"
    if readme.exists():
        out.append(readme)
    return sorted(set(out))


def _lines(path: Path):
    for no, line in enumerate(path.read_text(encoding="utf-8").splitlines(), start=1):
        yield no, line


def _sections() -> set[str]:
    return {m.group(1) for _, line in _lines(METHODS) if (m := HEADING.match(line))}


def test_methods_document_exists_with_numbered_sections():
    sections = _sections()
    assert {str(i) for i in range(0, 16)} <= sections, sorted(sections)


def test_scanned_files_are_found():
    files = {p.relative_to(ROOT).as_posix() for p in _files()}
    for must in ("README.md", "docs/methods.md", "src/manipctl/report/study_report.py",
                 "src/manipctl/description/catalog/puma3.yaml"):
        assert must in files
    assert any(f.startswith("src/manipctl/studies/thesis/") and f.endswith(".yaml") for f in files)


def test_no_references_to_unshipped_material():
    problems = []
    for path in _files():
        rel = path.relative_to(ROOT).as_posix()
        lines = list(_lines(path))
        for no, line in lines:
            for what, rx in FORBIDDEN:
                m = rx.search(line)
                if m:
                    problems.append(f"{rel}:{no}: {what}: {m.group(0)!r} in {line.strip()[:120]!r}")
        # a reference broken across two lines ("... variant of spec" / "§13.5 ..."), comment markers dropped
        for (no, line), (_, nxt) in zip(lines, lines[1:]):
            head = line.rstrip()
            joined = head + " " + nxt.strip().lstrip("#*>").strip()
            for what, rx in FORBIDDEN:
                for m in rx.finditer(joined):
                    if m.start() < len(head) < m.end():
                        problems.append(f"{rel}:{no}-{no + 1}: {what}: {m.group(0)!r} across the line break")
    assert not problems, f"{len(problems)} reference(s) to material the repository does not ship:\n" + \
        "\n".join(problems)


def test_methods_references_name_existing_sections():
    sections = _sections()
    problems = []
    for path in _files():
        rel = path.relative_to(ROOT).as_posix()
        for no, line in _lines(path):
            refs = [s for m in METHODS_REF.finditer(line) for s in SECTION.findall(m.group(1))]
            if path == METHODS:
                others = {(m.start(1), m.end(1)) for m in OTHER_DOC_REF.finditer(line)
                          if not m.group(0).startswith("methods")}
                refs += [m.group(1) for m in SECTION.finditer(line)
                         if not any(a <= m.start() < b for a, b in others)]
            for ref in refs:
                if ref.rstrip(".") not in sections:
                    problems.append(f"{rel}:{no}: docs/methods.md has no §{ref}: {line.strip()[:120]!r}")
    assert not problems, "\n".join(problems)


@pytest.mark.parametrize("text, bad", [
    ("see spec §4.3 for the law", True),
    ("(spec Q5)", True),
    ("as the simulation issue's behaviour section says", True),
    ("issue 12 asks for", True),
    ("issue #3", True),
    ("source: simulation issue (behaviour)", True),
    ("the design issue", True),
    ("the issues show it", True),
    ("the loop issues a warning and continues", False),
    ("a FigureSpec: one spec per figure", False),
    ("docs/methods.md §4.3", False),
])
def test_patterns(text, bad):
    assert any(rx.search(text) for _, rx in FORBIDDEN) == bad
