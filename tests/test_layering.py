"""Layering rules of design.md: the simulator knows nothing of the app, controllers nothing of
cflib, MCAP or Textual."""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def _imports(package: Path) -> dict[str, set[str]]:
    found: dict[str, set[str]] = {}
    for path in package.rglob("*.py"):
        names: set[str] = set()
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Import):
                names.update(alias.name for alias in node.names)
            elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
                names.add(node.module)
        found[str(path.relative_to(ROOT))] = names
    return found


def _offenders(package: str, forbidden: tuple[str, ...]) -> list[str]:
    return [
        f"{path} imports {name}"
        for path, names in _imports(ROOT / package).items()
        for name in sorted(names)
        if any(name == f or name.startswith(f + ".") for f in forbidden)
    ]


APP = ("groundstation.cli", "groundstation.flight", "groundstation.mission",
       "groundstation.recording", "groundstation.review", "groundstation.tui",
       "groundstation.link", "textual", "mcap")


def test_the_simulator_knows_nothing_of_the_app():
    assert _offenders("groundstation/sim", APP) == []


def test_controllers_are_pure():
    assert _offenders("controllers", ("cflib", "mcap", "textual", "groundstation")) == []
