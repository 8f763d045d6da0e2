"""A mission file as YAML nodes: decoding, composing, the safety pre-pass, plain data, and the
way back from a key path to a line and column.

Why not ``yaml.safe_load``: it loses positions and keeps the last of duplicate keys silently.
The file is composed into SafeLoader nodes (``yaml.compose``; nothing is ever constructed from
a tag), one pass refuses unknown tags and duplicate keys and bounds aliased trees, and only
then are scalars constructed, into plain dicts, lists and scalars that pydantic validates. Each
problem found here is reported once, and the value it spoils becomes :data:`BAD` so that it
gives no second message downstream.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import yaml
from yaml.nodes import MappingNode, Node, ScalarNode, SequenceNode

from groundstation.mission.model import SourcePos
from groundstation.mission.values import describe

_YAML = "tag:yaml.org,2002:"
_STANDARD_TAGS = {
    _YAML + t
    for t in ("null", "bool", "int", "float", "str", "seq", "map", "binary", "timestamp",
              "set", "omap", "pairs", "merge", "value")
}
"""Tags ``yaml.safe_load`` understands; anything else (``!foo``, ``!!python/...``) is refused."""
MAX_NODES = 100_000
"""Bounds the walk of aliased YAML (a "billion laughs" file must not hang the checker)."""
MAX_DEPTH = 64
"""Deeper than any mission key; a collection below it reads as empty."""


BAD: Any = object()
"""A value already reported as a problem: one mistake gives one message, not a cascade."""

Loc = tuple[str | int, ...]
"""A key path: ``("steps", 1, "hover", "duration_s")`` is ``steps[1].hover.duration_s``."""


def path_text(loc: Loc) -> str:
    """``steps[1].hover.duration_s`` for a key path."""
    out = ""
    for part in loc:
        out += f"[{part}]" if isinstance(part, int) else (f".{part}" if out else str(part))
    return out


@dataclass(frozen=True)
class Problem:
    """One thing wrong with a mission file, where it is."""

    pos: SourcePos
    message: str

    def __str__(self) -> str:
        return f"{self.pos.file}:{self.pos.line}:{self.pos.col}: {self.message}"


def position(file: str, node: Node | None) -> SourcePos:
    """1-based line and column of a node (the file's start for None)."""
    if node is None:
        return SourcePos(file=file, line=1, col=1)
    return SourcePos(file=file, line=node.start_mark.line + 1, col=node.start_mark.column + 1)


def _offset_pos(file: str, text: str, offset: int) -> SourcePos:
    before = text[:offset]
    return SourcePos(file=file, line=before.count("\n") + 1,
                     col=offset - (before.rfind("\n") + 1) + 1)


def compose(data: str | bytes, file: str) -> tuple[str, Node | None, list[Problem]]:
    """Decode (UTF-8, BOM allowed) and compose one YAML document: (text, root, problems).

    A syntax error is the only problem then, and the root is None.
    """
    if isinstance(data, bytes):
        try:
            data = data.decode("utf-8-sig")
        except UnicodeDecodeError as exc:
            good = data[: exc.start].decode("utf-8", "replace")
            return "", None, [Problem(_offset_pos(file, good, len(good)),
                                      f"the file is not UTF-8 text (byte "
                                      f"0x{data[exc.start]:02x})")]
    text = data
    try:
        root = yaml.compose(text, Loader=yaml.SafeLoader)
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        pos = (SourcePos(file=file, line=mark.line + 1, col=mark.column + 1) if mark
               else SourcePos(file=file, line=1, col=1))
        message = f"YAML syntax error: {exc.problem or exc.context}"
        if exc.problem and exc.context and exc.context_mark:
            message += f" ({exc.context} at line {exc.context_mark.line + 1})"
        return text, None, [Problem(pos, message)]
    except yaml.reader.ReaderError as exc:
        return text, None, [Problem(_offset_pos(file, text, exc.position),
                                    f"YAML syntax error: {exc.reason}")]
    except yaml.YAMLError as exc:
        return text, None, [Problem(SourcePos(file=file, line=1, col=1),
                                    f"YAML syntax error: {exc}")]
    except RecursionError:
        return text, None, [Problem(SourcePos(file=file, line=1, col=1),
                                    "the YAML nests too deeply")]
    return text, root, []


def is_empty(root: Node | None) -> bool:
    """No document, or a document that is only null."""
    return root is None or (isinstance(root, ScalarNode) and root.tag == _YAML + "null"
                            and root.value in ("", "~", "null", "Null", "NULL"))


@dataclass
class Source:
    """One composed document and the problems found in it so far.

    ``bad_nodes`` are nodes already reported (a refused tag, a duplicate key): whatever holds
    them reads as :data:`BAD`.
    """

    file: str
    root: Node
    problems: list[Problem] = field(default_factory=list)
    bad_nodes: set[int] = field(default_factory=set)
    deferred: list[tuple[Loc, Node, str]] = field(default_factory=list)
    """Problems :meth:`data` found, kept until it is known whether their key is one of the
    file's (see :meth:`flush`)."""

    def __post_init__(self) -> None:
        self._constructor = yaml.constructor.SafeConstructor()

    def report(self, node: Node | None, message: str) -> None:
        self.problems.append(Problem(position(self.file, node), message))

    # ------------------------------------------------------------------- the pre-pass

    def scan(self) -> None:
        """One pass over every distinct node: refused tags and duplicate keys.

        Iterative and memoised by identity, so aliases (even recursive ones) cost one visit.
        """
        seen: set[int] = set()
        stack = [self.root]
        while stack:
            node = stack.pop()
            if id(node) in seen:
                continue
            seen.add(id(node))
            if len(seen) > MAX_NODES:
                self.report(self.root, "the YAML is too large to check (too many nodes)")
                return
            if node.tag not in _STANDARD_TAGS:
                self.bad_nodes.add(id(node))
                self.report(node, f"YAML tag '{node.tag}' is not allowed (only plain YAML)")
                continue
            if isinstance(node, MappingNode):
                first: dict[tuple[str, str], Node] = {}
                for key, value in node.value:
                    if isinstance(key, ScalarNode):
                        ident = (key.tag, key.value)
                        if ident in first:
                            line = first[ident].start_mark.line + 1
                            self.report(key, f"duplicate key '{key.value}' (first at line {line})")
                            self.bad_nodes.add(id(key))
                        else:
                            first[ident] = key
                    stack.extend((value, key))
            elif isinstance(node, SequenceNode):
                stack.extend(node.value)

    # -------------------------------------------------------------------------- values

    def scalar(self, node: ScalarNode, loc: Loc | None = None) -> Any:
        """The value ``safe_load`` would give this scalar, or :data:`BAD` (reported, or
        deferred at ``loc`` when given)."""
        try:
            return self._constructor.construct_object(node, deep=True)
        except Exception as exc:  # a tagged scalar whose text does not parse (e.g. !!int x)
            self._report(loc, node, f"cannot read this value: {getattr(exc, 'problem', exc)}")
            return BAD

    def _report(self, loc: Loc | None, node: Node, message: str) -> None:
        if loc is None:
            self.report(node, message)
        else:
            self.deferred.append((loc, node, message))

    def flush(self, refused: set[Loc]) -> None:
        """Report the deferred problems, but none inside a key the file should not have or
        a value of the wrong shape (that message says enough)."""
        for loc, node, message in self.deferred:
            if not any(loc[: len(u)] == u for u in refused):
                self.report(node, message)
        self.deferred.clear()

    def key(self, node: Node, where: str, loc: Loc | None = None) -> Any:
        """A mapping key: must be a plain string (else reported, :data:`BAD`)."""
        if id(node) in self.bad_nodes:
            return BAD
        value = self.scalar(node, loc) if isinstance(node, ScalarNode) else BAD
        if value is BAD or not isinstance(value, str):
            shown = describe(value) if value is not BAD else "a " + type(node).__name__
            self._report(loc, node, f"keys in {where} must be strings, got {shown}")
            return BAD
        return value

    def entries(self, node: MappingNode, where: str,
                loc: Loc | None = None) -> list[tuple[str, Node, Node]]:
        """(key, key node, value node) of a mapping; bad keys (reported) are left out."""
        out = []
        for k_node, v_node in node.value:
            k = self.key(k_node, where, loc)
            if k is not BAD:
                out.append((k, k_node, v_node))
        return out

    def data(self, node: Node, loc: Loc) -> Any:
        """A node as plain data: dicts, lists, scalars, :data:`BAD` where a problem was.

        Its problems are deferred (:meth:`flush`). Shared (aliased) nodes are converted
        once; a tree deeper than :data:`MAX_DEPTH`, an alias that refers to itself, or more
        than :data:`MAX_NODES` nodes read as empty collections there (no mission key is that
        deep, so that changes no outcome).
        """
        memo: dict[int, Any] = {}
        active: set[int] = set()
        budget = [MAX_NODES]

        def walk(n: Node, here: Loc, depth: int) -> Any:
            if id(n) in self.bad_nodes:
                return BAD
            if isinstance(n, ScalarNode):
                return self.scalar(n, here)
            if id(n) in memo:
                return memo[id(n)]
            budget[0] -= 1
            if id(n) in active or depth > MAX_DEPTH or budget[0] < 0:
                return [] if isinstance(n, SequenceNode) else {}
            active.add(id(n))
            try:
                if isinstance(n, SequenceNode):
                    out: Any = [walk(c, (*here, i), depth + 1) for i, c in enumerate(n.value)]
                else:
                    out = {}
                    for k, _, v_node in self.entries(n, path_text(here) or "the mission", here):
                        if k not in out:  # a duplicate (reported) keeps the first
                            out[k] = walk(v_node, (*here, k), depth + 1)
            finally:
                active.discard(id(n))
            memo[id(n)] = out
            return out

        return walk(node, loc, 0)

    def plain(self, node: Node, path: str) -> Any:
        """A section validated elsewhere (the controller's) as plain data, or :data:`BAD`.

        All or nothing, and bounded, because aliases can make a small file a huge or cyclic
        tree: a cycle or a tree past :data:`MAX_DEPTH` / :data:`MAX_NODES` is one problem, at
        the section.
        """
        state = {"count": 0, "failed": False}
        active: set[int] = set()

        def walk(n: Node, depth: int) -> Any:
            state["count"] += 1
            if state["failed"] or id(n) in self.bad_nodes:
                return BAD
            if id(n) in active:
                self.report(node, f"{path} refers to itself through a YAML alias")
                state["failed"] = True
                return BAD
            if depth > MAX_DEPTH or state["count"] > MAX_NODES:
                self.report(node, f"{path} nests too deeply or repeats an alias too often")
                state["failed"] = True
                return BAD
            if isinstance(n, ScalarNode):
                return self.scalar(n)
            active.add(id(n))
            try:
                if isinstance(n, SequenceNode):
                    items = [walk(c, depth + 1) for c in n.value]
                    return BAD if any(v is BAD for v in items) else items
                out: dict[Any, Any] = {}
                for k_node, v_node in n.value:
                    k = self.key(k_node, path)
                    v = walk(v_node, depth + 1)
                    if k is BAD or v is BAD:
                        return BAD
                    out[k] = v
                return out
            finally:
                active.discard(id(n))

        return walk(node, 0)

    # ---------------------------------------------------------------------- positions

    def nodes_at(self, loc: Loc) -> tuple[Node | None, Node | None]:
        """(key node, value node) at a key path, as deep as the file has it; a missing
        step is (None, None)."""
        key: Node | None = None
        node: Node | None = self.root
        for part in loc:
            if isinstance(part, int) and isinstance(node, SequenceNode) and \
                    0 <= part < len(node.value):
                key, node = None, node.value[part]
            elif isinstance(part, str) and isinstance(node, MappingNode):
                found = next(((k, v) for k, v in node.value
                              if isinstance(k, ScalarNode) and k.value == part), None)
                if found is None:
                    return None, None
                key, node = found
            else:
                return None, None
        return key, node
