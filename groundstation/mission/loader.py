"""Load a mission YAML into :class:`~groundstation.mission.model.Mission`, or report every
problem in it as ``file:line:col: message``.

The file goes through four stages, and every problem of every stage is collected, so one
``groundstation check`` run shows everything to fix:

1. :mod:`~groundstation.mission.yaml_source`: decode, compose, refuse tags and duplicate keys,
   bound aliases, turn nodes into plain data;
2. the step list's shape (one kind per item), read from the nodes here;
3. pydantic validates the sections and each step against the models
   (:mod:`~groundstation.mission.model`); :mod:`~groundstation.mission.messages` words its
   errors and :meth:`Source.nodes_at` places them;
4. :mod:`~groundstation.mission.checks` runs the rules across keys and sections on what
   validated.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from pydantic import BaseModel, ValidationError
from yaml.nodes import MappingNode, Node, ScalarNode, SequenceNode

from groundstation.mission.checks import Context, Phases, check_step
from groundstation.mission.messages import Issue, suggest, translate
from groundstation.mission.model import (
    STEP_KINDS,
    STEP_TYPES,
    Mission,
    SourcePos,
    StepKind,
    file_keys,
    friction_mu,
    perch_thrust_min_n,
)
from groundstation.mission.summary import step_time_s, summary
from groundstation.mission.values import describe
from groundstation.mission.yaml_source import (
    BAD,
    Loc,
    Problem,
    Source,
    compose,
    is_empty,
    position,
)

__all__ = ["MissionError", "Problem", "check", "check_text", "friction_mu", "load",
           "perch_thrust_min_n", "step_time_s", "summary"]

_COMMON = ("name", "until", "timeout_s", "on_failure")
_OUT_OF_PLACE = (*_COMMON, "duration_s", "height_m", "theta_d_rad")
"""Step parameters written beside the kind instead of inside it."""
_FILE = {"file": True}
"""Validation context of a file (null is not a value where a key may be left out)."""


class MissionError(ValueError):
    """A mission file that cannot be flown; ``problems`` lists every reason."""

    def __init__(self, problems: list[Problem]) -> None:
        self.problems = problems
        super().__init__("\n".join(str(p) for p in problems))


# ---------------------------------------------------------------------------- helpers


def _mark(value: Any, loc: Loc, reported: set[Loc], memo: dict[int, Any]) -> Any:
    """``value`` with the paths of its :data:`BAD` parts in ``reported``. A bad value keeps
    its place, so that an unknown key is still named and a list still has its length; the
    validation errors about the value itself are not reported again."""
    if value is BAD:
        reported.add(loc)
        return BAD
    if not isinstance(value, dict | list):
        return value
    if id(value) in memo:
        return memo[id(value)]
    out: Any
    if isinstance(value, dict):
        out = {k: _mark(v, (*loc, k), reported, memo) for k, v in value.items()}
    else:
        out = [_mark(v, (*loc, i), reported, memo) for i, v in enumerate(value)]
    memo[id(value)] = out
    return out


def _runtime_keys(data: dict[str, Any], model: type[BaseModel]) -> list[dict[str, Any]]:
    """Keys of the file that name a field the loader fills: taken out, reported as unknown."""
    runtime = set(model.model_fields) - set(file_keys(model))
    found = [k for k in data if k in runtime]
    for k in found:
        del data[k]
    return [{"type": "extra_forbidden", "loc": (k,), "input": None} for k in found]


def _validate(model: type[BaseModel], data: dict[str, Any]) -> tuple[Any, list[Any]]:
    try:
        return model.model_validate(data, context=_FILE), []
    except ValidationError as exc:
        return None, list(exc.errors())


def _under(loc: Loc, prefixes: set[Loc]) -> bool:
    return any(loc[: len(p)] == p for p in prefixes)


def _keep(errors: list[Any], base: Loc, reported: set[Loc]) -> list[Any]:
    """Errors worth a message: none about a value already reported, none of pydantic's
    "too short" when it only counts the items that failed."""
    out = []
    for e in errors:
        loc = (*base, *e["loc"])
        if _under(loc, reported) and e["type"] != "extra_forbidden":
            continue
        value, ctx = e.get("input"), e.get("ctx") or {}
        if e["type"] == "too_short" and isinstance(value, list | tuple) and \
                len(value) >= ctx.get("min_length", 0):
            continue
        out.append(e)
    return out


def _bad_at(key_loc: Loc, errors: list[Any], reported: set[Loc], exact: bool = False) -> bool:
    """Something is wrong at ``key_loc`` (``exact``: there itself, else there or inside)."""
    if exact:
        return key_loc in reported or any(tuple(e["loc"]) == key_loc for e in errors)
    n = len(key_loc)
    return _under(key_loc, reported) or any(r[:n] == key_loc for r in reported) or any(
        tuple(e["loc"][:n]) == key_loc for e in errors)


def _params(raw: dict[str, Any], step: Any, errors: list[Any], reported: set[Loc]) -> dict:
    """The step's keys as the checks read them: each key the file wrote, with its value
    (validated when the step is), :data:`BAD` where it was wrong or is missing."""

    def value(obj: Any, key: str, written: Any) -> Any:
        return getattr(obj, key) if obj is not None else written

    p: dict[str, Any] = {}
    for key, v in raw.items():
        if key == "until" and not _bad_at((key,), errors, reported, exact=True):
            guard = step.until if step is not None else None
            p[key] = {g: BAD if _bad_at((key, g), errors, reported) else value(guard, g, gv)
                      for g, gv in (v or {}).items()}
        elif key == "targets" and isinstance(v, list) and not any(
                _bad_at((key, *tail), errors, reported, exact=True)
                for tail in [(), *((j,) for j in range(len(v)))]):
            targets = []
            for j, t in enumerate(v):
                typed = step.targets[j] if step is not None else None
                entry = {k: BAD if _bad_at((key, j, k), errors, reported)
                         else value(typed, k, tv) for k, tv in (t or {}).items()}
                for e in errors:
                    if e["type"] == "missing" and tuple(e["loc"][:2]) == (key, j):
                        entry[str(e["loc"][2])] = BAD
                targets.append(entry)
            p[key] = targets
        else:
            p[key] = BAD if _bad_at((key,), errors, reported) else value(step, key, v)
    for e in errors:
        if len(e["loc"]) == 1:
            p[str(e["loc"][0])] = BAD
    for loc in reported:
        if len(loc) == 1:
            p[str(loc[0])] = BAD
    return p


# ----------------------------------------------------------------------------- the check


class _Check:
    """One file's check: collects issues, places them, builds the Mission when clean."""

    def __init__(self, src: Source, text: str) -> None:
        self.src, self.text = src, text
        self.issues: list[Issue] = []
        self.refused: set[Loc] = set()
        """Where validation refused a key or a value: nothing inside it was looked at."""

    # ------------------------------------------------------------------- positions

    def _node(self, issue: Issue) -> Node | None:
        src, loc = self.src, issue.loc
        if issue.at == "owner":
            parent = loc[:-1]
            if not parent:
                return src.root
            key, node = src.nodes_at(parent)
            step_params = len(parent) == 3 and parent[0] == "steps"
            return node if isinstance(parent[-1], int) or step_params else key
        if issue.at == "controller":
            return _locate(src.nodes_at(("controller",))[1] or src.root, issue.message)
        key, node = src.nodes_at(loc)
        if issue.at == "key":
            return key or node
        if issue.at == "params":
            return node if isinstance(node, MappingNode) else key
        while node is None and loc:
            loc = loc[:-1]
            key, node = src.nodes_at(loc)
        return node

    def place(self) -> None:
        for issue in self.issues:
            self.src.report(self._node(issue), issue.message)

    # ---------------------------------------------------------------------- stages

    def run(self) -> Mission | None:
        src, root = self.src, self.src.root
        if not isinstance(root, MappingNode):
            value = [] if isinstance(root, SequenceNode) else src.scalar(root)
            if value is not BAD:
                src.report(root, f"the mission must be a mapping, got {describe(value)}")
            return None
        header: dict[str, Any] = {}
        steps_node: Node | None = None
        for key, _, v_node in src.entries(root, "the mission"):
            if key in header or (key == "steps" and steps_node is not None):
                continue
            if key == "steps":
                steps_node = v_node
            elif key == "controller":
                header[key] = src.plain(v_node, "controller")
            else:
                header[key] = src.data(v_node, (key,))
        reported: set[Loc] = set()
        header = _mark(header, (), reported, {})
        if header.get("controller") is BAD:
            del header["controller"]
        errors = _runtime_keys(header, Mission)
        if header.get("name", "") == "":
            header["name"] = Path(src.file).stem
        if steps_node is not None:
            header["steps"] = ()
        header.update(source=src.file, text=self.text)
        mission, found = _validate(Mission, header)
        ctx = self._context(header, errors + found, reported)
        errors = _keep(errors + found, (), reported)
        self.refused = {tuple(e["loc"]) for e in errors if e["type"] != "missing"}
        self.issues += translate(errors, Mission)
        steps = self._steps(steps_node, ctx) if steps_node is not None else None
        src.flush(self.refused)
        self.place()
        if src.problems or mission is None or steps is None:
            return None
        return mission.model_copy(update={"steps": steps})

    def _context(self, header: dict[str, Any], errors: list[Any], reported: set[Loc]) -> Context:
        """The sections the steps are checked against: each key that validated, the
        default for each that did not."""
        repaired = dict(header, steps=())
        for loc in [tuple(e["loc"]) for e in errors] + sorted(reported, key=len):
            if not loc:
                continue
            parent, i = repaired, 0
            while i < len(loc) - 1 and isinstance(parent.get(loc[i]), dict):
                child = dict(parent[loc[i]])
                parent[loc[i]] = child
                parent, i = child, i + 1
            if isinstance(parent, dict):
                parent.pop(loc[i], None)
        repaired["steps"] = ()
        mission, _ = _validate(Mission, repaired)
        if mission is None:
            mission = Mission(steps=())
        friction_bad = _bad_at(("world", "friction"), errors, reported)
        return Context(mission.vehicle, mission.safety, mission.world,
                       None if friction_bad else friction_mu(mission.world.friction))

    def _steps(self, node: Node, ctx: Context) -> tuple[Any, ...] | None:
        """The step list: one-kind items, their parameters, then the checks across steps."""
        src = self.src
        if id(node) in src.bad_nodes:
            return None
        if not isinstance(node, SequenceNode):
            got = "a mapping" if isinstance(node, MappingNode) else describe(src.scalar(node))
            src.report(node, f"steps must be a list of steps (e.g. '- hover: "
                             f"{{duration_s: 2}}'), got {got}")
            return None
        if not node.value:
            src.report(node, "steps must not be empty")
            return None
        phases = Phases()
        steps: list[Any] = []
        here = (0.0, 0.0, 0.0)
        good = True
        for i, item in enumerate(node.value):
            parsed = self._item(item, i)
            if parsed is None:
                good = False
                phases.lost()
                continue
            kind, raw = parsed
            loc: Loc = ("steps", i, kind)
            reported: set[Loc] = set()
            raw = _mark(raw, (), reported, {})
            model = STEP_TYPES[StepKind(kind)]
            errors = _runtime_keys(raw, model)
            data = dict(raw, pos=position(src.file, item))
            if raw.get("name", "") == "":
                data["name"] = f"{i + 1}:{kind}"
            step, found = _validate(model, data)
            errors = _keep(errors + found, (), reported)
            self.refused |= {(*loc, *e["loc"]) for e in errors if e["type"] != "missing"}
            self.issues += translate(errors, model, loc)
            if (issue := phases.step(kind, loc)) is not None:
                self.issues.append(issue)
            p = _params(raw, step, errors, reported)
            outcome = check_step(kind, loc, p, ctx, here, self.issues)
            if step is None or not outcome.ok:
                good = False
                continue
            here = outcome.here
            if kind == "approach":
                step = step.model_copy(update={"duration_s": outcome.duration_s})
            steps.append(step)
        if good and (issue := phases.end()) is not None:
            self.issues.append(issue)
        return tuple(steps) if good else None

    def _item(self, item: Node, i: int) -> tuple[str, dict[str, Any]] | None:
        """One list item ``{kind: {params}}``: exactly one known kind, then its parameters
        as plain data (None: reported, or already reported)."""
        src, path = self.src, f"steps[{i}]"
        if id(item) in src.bad_nodes:
            return None
        if not isinstance(item, MappingNode):
            got = "a list" if isinstance(item, SequenceNode) else describe(src.scalar(item))
            src.report(item, f"{path} must be a mapping with one step kind "
                             f"(e.g. '- hover: {{duration_s: 2}}'), got {got}")
            return None
        kinds = []
        for key, k_node, v_node in src.entries(item, path):
            if key in STEP_KINDS:
                kinds.append((key, k_node, v_node))
            elif key in _OUT_OF_PLACE:
                src.report(k_node, f"'{key}' in {path} belongs inside the step kind's mapping "
                                   f"(e.g. '- hover: {{{key}: ...}}')")
            else:
                src.report(k_node, f"unknown step kind '{key}' in {path}"
                                   f"{suggest(key, [str(k) for k in STEP_KINDS])}")
        if not kinds:
            if not item.value:
                src.report(item, f"{path} is empty: expected one of "
                                 f"{', '.join(STEP_KINDS)}")
            return None
        for extra in kinds[1:]:
            src.report(extra[1], f"{path} has two step kinds ('{kinds[0][0]}' and "
                                 f"'{extra[0]}'): give each its own list item")
        if len(kinds) > 1:
            return None
        kind, _, v_node = kinds[0]
        if id(v_node) in src.bad_nodes:
            return None
        if isinstance(v_node, ScalarNode):
            value = src.scalar(v_node)
            if value is None:
                return kind, {}
            if value is not BAD:
                src.report(v_node, f"{path}.{kind} must be a mapping, got {describe(value)}")
            return None
        if not isinstance(v_node, MappingNode):
            src.report(v_node, f"{path}.{kind} must be a mapping, got a list")
            return None
        return kind, src.data(v_node, ("steps", i, kind))


def _locate(section: Node, message: str) -> Node:
    """The node a ``controller.a.b must ...`` message is about, as deep as the file has it."""
    import re

    match = re.match(r"^controller((?:\.[^\s.]+)*)", message)
    target = section
    if not match:
        return target
    parts = [p for p in match.group(1).split(".") if p]
    for i, part in enumerate(parts):
        if not isinstance(target, MappingNode):
            break
        found = next(((k, v) for k, v in target.value
                      if isinstance(k, ScalarNode) and k.value == part), None)
        if found is None:
            break
        last = i == len(parts) - 1
        target = found[0] if last and "not a known" in message else found[1]
    return target


# --------------------------------------------------------------------------------- API


def check_text(text: str | bytes, source: str = "<mission>") -> tuple[Mission | None,
                                                                     list[Problem]]:
    """:func:`check` on text already read (``source`` names it in messages)."""
    try:
        return _check_text(text, source)
    except Exception as exc:  # a bug in the checker must still come out as a message
        return None, [Problem(SourcePos(file=source, line=1, col=1),
                              f"internal error while checking: {type(exc).__name__}: {exc}")]


def _check_text(data: str | bytes, source: str) -> tuple[Mission | None, list[Problem]]:
    text, root, problems = compose(data, source)
    if problems:
        return None, problems
    if is_empty(root):
        return None, [Problem(position(source, root),
                              "the mission file is empty (expected a mapping with 'steps')")]
    assert root is not None
    src = Source(source, root)
    src.scan()
    mission = None if id(root) in src.bad_nodes else _Check(src, text).run()
    found = sorted(set(src.problems), key=lambda p: (p.pos.line, p.pos.col, p.message))
    return (mission if not found else None), found


def check(path: str | Path) -> tuple[Mission | None, list[Problem]]:
    """Validate a mission file: the Mission if it is flyable, and every problem found.

    Never raises for a bad file: an unreadable file is a problem at line 1 too.
    """
    source = str(path)
    try:
        data = Path(path).read_bytes()
    except OSError as exc:
        return None, [Problem(SourcePos(file=source, line=1, col=1),
                              f"cannot read the file: {exc.strerror}")]
    return check_text(data, source)


def load(path: str | Path) -> Mission:
    """The validated Mission, or :class:`MissionError` listing every problem."""
    mission, problems = check(path)
    if mission is None:
        raise MissionError(problems)
    return mission


