"""``controllers/`` imports numpy, pydantic (its config models), the standard library and
itself, nothing else."""

from __future__ import annotations

import ast
import sys
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[2] / "controllers"
ALLOWED = {"numpy", "pydantic", "controllers", "__future__"}


def _top_level_imports(path: Path) -> set[str]:
    names: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            names.update(alias.name.split(".")[0] for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names.add(node.module.split(".")[0])
    return names


def test_controllers_import_only_numpy_pydantic_and_the_standard_library() -> None:
    offenders = {
        f"{path.name}: {name}"
        for path in PACKAGE.rglob("*.py")
        for name in _top_level_imports(path)
        if name not in ALLOWED and name not in sys.stdlib_module_names
    }
    assert offenders == set()
