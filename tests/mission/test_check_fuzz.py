"""Whatever the bytes, ``check_text()`` answers with problems, never a traceback.

Mutated shipped missions (wrong types, deleted keys, huge numbers), random YAML documents,
garbage bytes, deep nesting and YAML tags all go through the checker; each answer must be a
clean list of positioned problems (and a Mission only when that list is empty). The
checker's own safety net turns a bug into an "internal error" problem, so the test also
requires that none appears.
"""

from __future__ import annotations

import copy
from pathlib import Path
from typing import Any

import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from groundstation.mission.loader import Problem, check_text
from groundstation.mission.model import Mission

ROOT = Path(__file__).resolve().parents[2]
SHIPPED = [yaml.safe_load(p.read_text()) for p in sorted((ROOT / "missions").glob("*.yaml"))]
FAST = settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])

scalars = st.one_of(
    st.none(), st.booleans(), st.text(max_size=12),
    st.integers(min_value=-(10**40), max_value=10**40),
    st.floats(allow_nan=True, allow_infinity=True),
)
values = st.recursive(
    scalars,
    lambda inner: st.lists(inner, max_size=4)
    | st.dictionaries(st.text(max_size=10) | st.integers(), inner, max_size=4),
    max_leaves=12,
)


def _assert_clean(text: str | bytes) -> None:
    mission, problems = check_text(text, "fuzz.yaml")
    assert isinstance(problems, list)
    for p in problems:
        assert isinstance(p, Problem)
        assert p.pos.line >= 1 and p.pos.col >= 1
        assert not p.message.startswith("internal error"), p.message
        assert str(p).startswith("fuzz.yaml:")
    assert (mission is None) == bool(problems)
    if mission is not None:
        assert isinstance(mission, Mission)


def _paths(data: Any, prefix: tuple = ()) -> list[tuple]:
    out = [prefix]
    if isinstance(data, dict):
        for k, v in data.items():
            out += _paths(v, (*prefix, k))
    elif isinstance(data, list):
        for i, v in enumerate(data):
            out += _paths(v, (*prefix, i))
    return out


@st.composite
def mutated(draw: st.DrawFn) -> str:
    data = copy.deepcopy(draw(st.sampled_from(SHIPPED)))
    for _ in range(draw(st.integers(1, 4))):
        paths = [p for p in _paths(data) if p]
        if not paths:
            break
        path = draw(st.sampled_from(paths))
        parent = data
        for key in path[:-1]:
            parent = parent[key]
        if draw(st.booleans()):
            del parent[path[-1]]
        else:
            parent[path[-1]] = draw(values)
    return yaml.safe_dump(data, allow_unicode=True)


@FAST
@given(mutated())
def test_a_mutated_mission_gives_problems_not_a_traceback(text: str):
    _assert_clean(text)


@FAST
@given(values)
def test_a_random_yaml_document_gives_problems_not_a_traceback(data: Any):
    _assert_clean(yaml.safe_dump(data, allow_unicode=True))
    _assert_clean(yaml.safe_dump({"steps": data}, allow_unicode=True))


@FAST
@given(st.binary(max_size=200))
def test_garbage_bytes_give_problems_not_a_traceback(blob: bytes):
    _assert_clean(blob)


@FAST
@given(st.text(max_size=200))
def test_garbage_text_gives_problems_not_a_traceback(text: str):
    _assert_clean(text)


TAGS = ["!foo", "!!python/object:os.system", "!!binary", "!!timestamp", "!!set", "!!omap",
        "!!int", "!!float", "!!str", "!!map", "!!seq", "!<tag:example.com,2000:x>", "&a", "*a"]


@FAST
@given(st.data())
def test_yaml_tags_anywhere_give_problems_not_a_traceback(data: st.DataObject):
    text = (ROOT / "missions" / "perch_pose_change.yaml").read_text()
    words = text.split(" ")
    for _ in range(data.draw(st.integers(1, 3))):
        i = data.draw(st.integers(0, len(words) - 1))
        words.insert(i, data.draw(st.sampled_from(TAGS)))
    _assert_clean(" ".join(words))


@settings(max_examples=10, deadline=None)
@given(st.integers(1, 1500), st.sampled_from(["[", "{a: ", "- "]))
def test_deep_nesting_gives_problems_not_a_traceback(depth: int, opener: str):
    closer = {"[": "]", "{a: ": "}", "- ": ""}[opener]
    if opener == "- ":
        body = "".join("  " * i + "-\n" for i in range(min(depth, 400)))
    else:
        body = opener * depth + "1" + closer * depth
    _assert_clean(f"steps: {body}" if opener != "- " else "steps:\n" + body)
    _assert_clean(f"controller: {{perch: {body}}}" if opener != "- " else body)


def test_a_billion_laughs_is_refused_quickly():
    lines = ['a0: &a0 ["x"]'] + [
        f"a{i}: &a{i} [{', '.join([f'*a{i - 1}'] * 9)}]" for i in range(1, 10)
    ]
    _assert_clean("\n".join(lines) + "\ncontroller: *a9\nsteps: *a9\n")


def test_a_recursive_alias_is_refused():
    _assert_clean("controller: &c {perch: *c}\nsteps: &s [*s]\n")
