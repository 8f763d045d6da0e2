"""Every broken mission in the corpus gives exactly the problems its comments declare.

Each file starts with comments; ``# expect: LINE:COL: message`` lines list the problems
``check()`` must report, no more and no fewer, so a message change is a visible diff.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from groundstation.mission.loader import check

CORPUS = sorted((Path(__file__).parent / "corpus").glob("*.yaml"))


def _expected(path: Path) -> set[str]:
    text = path.read_bytes().decode("utf-8", "replace")
    return {
        line.removeprefix("# expect:").strip()
        for line in text.splitlines()
        if line.startswith("# expect:")
    }


def test_the_corpus_covers_at_least_twenty_kinds_of_mistake():
    assert len(CORPUS) >= 20


@pytest.mark.parametrize("path", CORPUS, ids=lambda p: p.stem)
def test_a_broken_mission_reports_exactly_its_declared_problems(path: Path):
    expected = _expected(path)
    assert expected, f"{path.name} declares no '# expect:' lines"
    mission, problems = check(path)
    assert mission is None
    for p in problems:
        assert str(p).startswith(f"{path}:")
    assert {f"{p.pos.line}:{p.pos.col}: {p.message}" for p in problems} == expected
