"""The house's shape rules, checked: small modules with one job, classes with one
responsibility.

A module of ``groundstation/`` or ``controllers/`` stays under :data:`MAX_MODULE_LINES` lines
and a class under :data:`MAX_CLASS_METHODS` methods. One that must be larger says why in its
own docstring, in a paragraph that starts ``Size:``; this test reads that paragraph, so the
reason lives next to the code it excuses.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("groundstation", "controllers")
MAX_MODULE_LINES = 500
MAX_CLASS_METHODS = 25


def _modules() -> list[Path]:
    return sorted(p for pkg in PACKAGES for p in (ROOT / pkg).rglob("*.py"))


def _excused(doc: str | None) -> bool:
    return doc is not None and any(par.lstrip().startswith("Size:")
                                   for par in doc.split("\n\n"))


@pytest.mark.parametrize("path", _modules(), ids=lambda p: str(p.relative_to(ROOT)))
def test_a_module_is_small_or_says_why(path: Path) -> None:
    text = path.read_text(encoding="utf-8")
    lines = text.count("\n")
    tree = ast.parse(text)
    if lines > MAX_MODULE_LINES:
        assert _excused(ast.get_docstring(tree)), (
            f"{path.relative_to(ROOT)} has {lines} lines (> {MAX_MODULE_LINES}) and its "
            f"docstring has no 'Size:' paragraph saying why")
    for node in ast.walk(tree):
        if isinstance(node, ast.ClassDef):
            methods = [n for n in node.body
                       if isinstance(n, ast.FunctionDef | ast.AsyncFunctionDef)]
            if len(methods) > MAX_CLASS_METHODS:
                assert _excused(ast.get_docstring(node)), (
                    f"{path.relative_to(ROOT)}: class {node.name} has {len(methods)} methods "
                    f"(> {MAX_CLASS_METHODS}) and its docstring has no 'Size:' paragraph")


def test_the_rule_itself_reads_a_size_paragraph() -> None:
    assert _excused("One line.\n\nSize: the CRTP table is one contract, read as one.")
    assert not _excused("One line.\n\nIt is large.")
    assert not _excused(None)
