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
                 "tui", "hardware", "flight", "perch", "review", "evaluate", "simulator",
                 "scripting", "benchmarks"):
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


README_MAX_BYTES = 15 * 1024
"""The README is the user's manual, one sitting long; the rest lives in docs/."""
ANY_LINK = re.compile(r"!?\[[^\]]*\]\(([^)\s]+)\)")
"""A Markdown link or image, ``[text](target)``: the target, with its ``#anchor`` if any."""
HEADING = re.compile(r"^#{1,6}\s+(.+?)\s*#*\s*$")


def _anchor(heading: str) -> str:
    """GitHub's anchor for a heading: lower case, punctuation dropped, spaces to hyphens."""
    text = re.sub(r"[`*_]|\[([^\]]*)\]\([^)]*\)", r"\1", heading).strip().lower()
    return re.sub(r"[^\w\- ]", "", text).replace(" ", "-")


def _anchors(path: Path) -> set[str]:
    out, fenced = set(), False
    for _, line in _lines(path.relative_to(ROOT)):
        if line.startswith("```"):
            fenced = not fenced
        elif not fenced and (m := HEADING.match(line)):
            out.add(_anchor(m.group(1)))
    return out


def test_the_readme_is_a_manual_not_a_log():
    size = (ROOT / "README.md").stat().st_size
    assert size <= README_MAX_BYTES, (f"README.md is {size} B, over {README_MAX_BYTES} B: "
                                      "move the detail to docs/")


def test_every_relative_link_and_anchor_resolves():
    broken = []
    for rel in _files():
        if rel.suffix != ".md" or rel in HISTORY:
            continue
        for n, line in _lines(rel):
            for m in ANY_LINK.finditer(line):
                target = m.group(1)
                if re.match(r"[a-z][a-z0-9+.-]*:", target):  # https:, mailto:
                    continue
                name, _, anchor = target.partition("#")
                path = ((ROOT / rel).parent / name).resolve() if name else ROOT / rel
                if not path.exists():
                    broken.append(f"{rel}:{n}: {target}: no such file")
                elif anchor and path.suffix == ".md" and anchor not in _anchors(path):
                    broken.append(f"{rel}:{n}: {target}: no heading #{anchor} in {name or rel}")
    assert broken == []


def test_the_anchor_rule_is_githubs():
    assert _anchor("The perch in the summary: measured, and true") == \
        "the-perch-in-the-summary-measured-and-true"
    assert _anchor("`groundstation fly`: fly a mission") == "groundstation-fly-fly-a-mission"
