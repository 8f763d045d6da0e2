"""The core never imports Textual (docs/architecture.md, the import rules), checked twice:
statically (every import statement of the packages) and at run time (a fresh interpreter
imports them all)."""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
CORE = ("controllers", "groundstation/sim", "groundstation/mission", "groundstation/flight",
        "groundstation/recording", "groundstation/review", "groundstation/link")


def _textual_imports(package: Path) -> list[str]:
    bad = []
    for path in package.rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            names = []
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
                names = [node.module]
            bad += [f"{path.relative_to(ROOT)}: {n}" for n in names
                    if n == "textual" or n.startswith(("textual.", "groundstation.tui"))]
    return bad


def test_no_core_module_imports_textual_or_the_tui():
    offenders = [b for pkg in CORE if (ROOT / pkg).is_dir() for b in _textual_imports(ROOT / pkg)]
    assert offenders == []


def test_importing_the_whole_core_loads_no_textual():
    modules = []
    for pkg in CORE:
        base = ROOT / pkg
        if not base.is_dir():
            continue
        for path in base.rglob("*.py"):
            rel = path.relative_to(ROOT).with_suffix("")
            parts = rel.parts[:-1] if rel.name == "__init__" else rel.parts
            if "__main__" not in parts:
                modules.append(".".join(parts))
    code = ("import importlib, sys\n"
            f"for m in {sorted(modules)!r}:\n    importlib.import_module(m)\n"
            "print(sorted(m for m in sys.modules if m == 'textual' or m.startswith('textual.')"
            " or m.startswith('groundstation.tui')))")
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True,
                         text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "[]"
