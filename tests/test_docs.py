"""Every document the repository cites is in the repository.

The design lives in ``docs/`` (docs/README.md indexes it). Code, missions, tests and the
Markdown files may point at ``docs/<name>.md`` (or a file beside it) only if that file exists;
the reference documents the project was started from are not in the repository, so their
names must not appear at all; and code and missions cite a document by its name and a topic,
never by a section number, which would silently point elsewhere after an edit.
"""

from __future__ import annotations

import os
import re
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
SUFFIXES = (".py", ".yaml", ".md")
SKIP_DIRS = {".venv", ".git", "logs", "node_modules", "__pycache__", ".pytest_cache",
             ".ruff_cache", ".hypothesis"}
HISTORY = {Path("bench/RESULTS.md")}
"""Kept as written: a results log cites what it cited when it was written."""
THIS = Path(__file__).resolve().relative_to(ROOT)

DOC_REF = re.compile(r"(?<![\w/.-])docs/([\w-]+\.(?:md|json|svg|png))")
"""``docs/frames.md`` as cited in a docstring, a comment or a Markdown file."""
OUTSIDE = re.compile(
    r"design\.md|physics doc|crtp-fake|textual-notes|mcap-recording|field-survey"
    r"|firmware-facts|house-review|newcomer-review|crazyflie-physics-and-control"
    r"|shared/docs|\.\./shared",
    re.IGNORECASE,
)
"""The reference documents that are not in the repository, however they were cited."""
MD_LINK = re.compile(r"\]\(([^)#\s]+\.md)(?:#[^)]*)?\)")
"""A relative Markdown link to another page, ``[text](frames.md)``."""


def _files() -> list[Path]:
    out = []
    for folder, dirs, names in os.walk(ROOT):
        dirs[:] = [d for d in dirs if d not in SKIP_DIRS]  # never walk into .venv
        for name in names:
            rel = (Path(folder) / name).relative_to(ROOT)
            if rel.suffix in SUFFIXES and rel != THIS:
                out.append(rel)
    return sorted(out)


def _lines(rel: Path) -> list[tuple[int, str]]:
    text = (ROOT / rel).read_text(encoding="utf-8", errors="replace")
    return list(enumerate(text.splitlines(), start=1))


def test_the_design_documents_exist_and_are_indexed():
    index = (ROOT / "docs" / "README.md").read_text(encoding="utf-8")
    for name in ("architecture", "frames", "perch-physics", "fake-crazyflie", "recording",
                 "tui"):
        assert (ROOT / "docs" / f"{name}.md").is_file(), name
        assert f"({name}.md)" in index, f"docs/README.md does not link {name}.md"


def test_every_cited_docs_file_exists():
    missing = [
        f"{rel}:{n}: docs/{m.group(1)} does not exist"
        for rel in _files() if rel not in HISTORY
        for n, line in _lines(rel)
        for m in DOC_REF.finditer(line)
        if not (ROOT / "docs" / m.group(1)).is_file()
    ]
    assert missing == []


def test_relative_markdown_links_resolve():
    broken = [
        f"{rel}:{n}: {m.group(1)} does not exist"
        for rel in _files() if rel.suffix == ".md" and rel not in HISTORY
        for n, line in _lines(rel)
        for m in MD_LINK.finditer(line)
        if "://" not in m.group(1) and not ((ROOT / rel).parent / m.group(1)).is_file()
    ]
    assert broken == []


def test_no_document_outside_the_repository_is_cited():
    cited = [
        f"{rel}:{n}: {m.group(0)!r} is not in the repository (cite docs/<name>.md)"
        for rel in _files() if rel not in HISTORY
        for n, line in _lines(rel)
        for m in OUTSIDE.finditer(line)
    ]
    assert cited == []


def test_code_and_missions_cite_no_section_numbers():
    numbered = [
        f"{rel}:{n}: {line.strip()[:80]!r}: cite a document by name and topic, not by §"
        for rel in _files()
        if rel.suffix in (".py", ".yaml") or rel.parts[0] == "docs"
        for n, line in _lines(rel)
        if "§" in line
    ]
    assert numbered == []
