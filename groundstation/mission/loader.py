"""Load a mission YAML into :class:`~groundstation.mission.model.Mission`, or report every
problem in it as ``file:line:col: message``.

Why not ``yaml.safe_load``: it loses positions and keeps the last of duplicate keys silently.
The loader composes the YAML into SafeLoader nodes (``yaml.compose``; nothing is ever
constructed from a tag), walks them against the key tables of
:mod:`groundstation.mission.schema`, and collects all problems instead of stopping at the
first, so one ``groundstation check`` run shows everything to fix. Then it checks what a
table cannot: targets inside the geofence, a perch the thrust cap and the wall friction can
hold, the tumble limit, and the order of phases.
"""

from __future__ import annotations

import difflib
import math
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml
from yaml.nodes import MappingNode, Node, ScalarNode, SequenceNode

from groundstation.mission.model import (
    GUARD_KEYS,
    STEP_KINDS,
    Geofence,
    Guard,
    Mission,
    PoseTarget,
    Safety,
    SourcePos,
    Step,
    Transmission,
    VehicleSection,
    World,
)
from groundstation.mission.schema import (
    COMMON,
    FRICTION_PROFILES,
    MISSION,
    THRUST_CAP_N,
    TUMBLE_LIMIT_RAD,
    Bool,
    Choice,
    Friction,
    G,
    Interval,
    ListOf,
    Num,
    Obj,
    Opaque,
    Steps,
    Text,
    Vec,
)

_YAML = "tag:yaml.org,2002:"
_STANDARD_TAGS = {
    _YAML + t
    for t in ("null", "bool", "int", "float", "str", "seq", "map", "binary", "timestamp",
              "set", "omap", "pairs", "merge", "value")
}
"""Tags ``yaml.safe_load`` understands; anything else (``!foo``, ``!!python/...``) is refused."""
_MAX_NODES = 100_000
"""Bounds the walk of aliased YAML (a "billion laughs" file must not hang the checker)."""
_MAX_DEPTH = 64


@dataclass(frozen=True)
class Problem:
    """One thing wrong with a mission file, where it is."""

    pos: SourcePos
    message: str

    def __str__(self) -> str:
        return f"{self.pos.file}:{self.pos.line}:{self.pos.col}: {self.message}"


class MissionError(ValueError):
    """A mission file that cannot be flown; ``problems`` lists every reason."""

    def __init__(self, problems: list[Problem]) -> None:
        self.problems = problems
        super().__init__("\n".join(str(p) for p in problems))


_BAD = object()
"""Marks a value already reported as a problem: callers skip it, so one mistake gives one
message, not a cascade."""


def _kind_of(value: Any) -> str:
    """How a wrongly typed value is named in a message."""
    if value is None:
        return "null"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return f"'{value}'" if len(value) <= 40 else f"'{value[:37]}...'"
    if isinstance(value, int | float):
        return f"{value:g}" if not isinstance(value, int) or abs(value) < 10**15 else "a huge int"
    if isinstance(value, dict):
        return "a mapping"
    if isinstance(value, list):
        return "a list"
    return f"a {type(value).__name__}"


def _suggest(word: str, options: tuple[str, ...] | list[str]) -> str:
    close = difflib.get_close_matches(word, options, n=1, cutoff=0.6)
    if close:
        return f" (did you mean '{close[0]}'?)"
    return f" (expected one of: {', '.join(options)})"


class _Checker:
    """Walks one composed document against the schema, collecting problems."""

    def __init__(self, file: str) -> None:
        self.file = file
        self.problems: list[Problem] = []
        self.bad_nodes: set[int] = set()
        self._constructor = yaml.constructor.SafeConstructor()

    # ---------------------------------------------------------------- positions and messages

    def pos(self, node: Node | None) -> SourcePos:
        if node is None:
            return SourcePos(self.file, 1, 1)
        return SourcePos(self.file, node.start_mark.line + 1, node.start_mark.column + 1)

    def report(self, node: Node | None, message: str) -> None:
        self.problems.append(Problem(self.pos(node), message))

    # ------------------------------------------------------------------------- tree pass

    def scan(self, root: Node) -> None:
        """One pass over every distinct node: refused tags and duplicate keys.

        Iterative and memoised by identity, so aliases (even recursive ones) cost one visit.
        """
        seen: set[int] = set()
        stack = [root]
        while stack:
            node = stack.pop()
            if id(node) in seen:
                continue
            seen.add(id(node))
            if len(seen) > _MAX_NODES:
                self.report(root, "the YAML is too large to check (too many nodes)")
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

    # ---------------------------------------------------------------------------- values

    def scalar(self, node: ScalarNode) -> Any:
        """The value ``safe_load`` would give this scalar, or ``_BAD`` (reported)."""
        try:
            return self._constructor.construct_object(node, deep=True)
        except Exception as exc:  # a tagged scalar whose text does not parse (e.g. !!int x)
            self.report(node, f"cannot read this value: {getattr(exc, 'problem', exc)}")
            return _BAD

    def plain(self, node: Node, path: str) -> Any:
        """Node → plain Python data (for ``controllers.load_config``).

        Bounded, because aliases can make a small file a huge or cyclic tree: a cycle or a
        tree past ``_MAX_DEPTH`` / ``_MAX_NODES`` is one problem, at the section.
        """
        state = {"count": 0, "failed": False}
        active: set[int] = set()

        def walk(n: Node, depth: int) -> Any:
            state["count"] += 1
            if state["failed"] or id(n) in self.bad_nodes:
                return _BAD
            if id(n) in active:
                self.report(node, f"{path} refers to itself through a YAML alias")
                state["failed"] = True
                return _BAD
            if depth > _MAX_DEPTH or state["count"] > _MAX_NODES:
                self.report(node, f"{path} nests too deeply or repeats an alias too often")
                state["failed"] = True
                return _BAD
            if isinstance(n, ScalarNode):
                return self.scalar(n)
            active.add(id(n))
            try:
                if isinstance(n, SequenceNode):
                    items = [walk(c, depth + 1) for c in n.value]
                    return _BAD if any(v is _BAD for v in items) else items
                out: dict[Any, Any] = {}
                for k_node, v_node in n.value:
                    k = self.key(k_node, path)
                    v = walk(v_node, depth + 1)
                    if k is _BAD or v is _BAD:
                        return _BAD
                    out[k] = v
                return out
            finally:
                active.discard(id(n))

        return walk(node, 0)

    def key(self, node: Node, where: str) -> Any:
        """A mapping key: must be a plain string."""
        if id(node) in self.bad_nodes:
            return _BAD
        value = self.scalar(node) if isinstance(node, ScalarNode) else _BAD
        if value is _BAD or not isinstance(value, str):
            shown = _kind_of(value) if value is not _BAD else "a " + type(node).__name__
            self.report(node, f"keys in {where} must be strings, got {shown}")
            return _BAD
        return value

    def mapping(self, node: Node, path: str, nullable: bool) -> list[tuple[str, Node, Node]] | Any:
        """The (key, key node, value node) entries of a mapping node, or ``_BAD``."""
        if id(node) in self.bad_nodes:
            return _BAD
        if isinstance(node, ScalarNode):
            value = self.scalar(node)
            if value is None and nullable:
                return []
            if value is not _BAD:
                self.report(node, f"{_name(path)} must be a mapping, got {_kind_of(value)}")
            return _BAD
        if not isinstance(node, MappingNode):
            self.report(node, f"{_name(path)} must be a mapping, got a list")
            return _BAD
        entries = []
        for k_node, v_node in node.value:
            k = self.key(k_node, _name(path))
            if k is not _BAD:
                entries.append((k, k_node, v_node))
        return entries

    def number(self, spec: Num, node: Node, path: str) -> Any:
        value = self.scalar(node) if isinstance(node, ScalarNode) else _describe_node(node)
        if value is _BAD:
            return _BAD
        if value is None and spec.nullable:
            return None
        want = "an integer" if spec.integer else "a number"
        if isinstance(value, bool) or not isinstance(value, int | float) or (
            spec.integer and not isinstance(value, int)
        ):
            self.report(node, f"{path} must be {want}, got {_kind_of(value)}")
            return _BAD
        try:
            as_float = float(value)
        except OverflowError:
            as_float = math.inf
        if not math.isfinite(as_float):
            self.report(node, f"{path} must be a finite number, got {_kind_of(as_float)}")
            return _BAD
        for rule, op, text in (
            ("gt", lambda a, b: a > b, ">"),
            ("ge", lambda a, b: a >= b, ">="),
            ("lt", lambda a, b: a < b, "<"),
            ("le", lambda a, b: a <= b, "<="),
        ):
            bound = getattr(spec, rule)
            if bound is not None and not op(as_float, bound):
                shown = f"{value}" if spec.integer and len(str(value)) < 16 else f"{as_float:.4g}"
                limit = f"{bound}" if spec.integer else f"{bound:.4g}"
                self.report(node, f"{path} must be {text} {limit}, got {shown}")
                return _BAD
        return value if spec.integer else as_float

    def value(self, spec: Any, node: Node, path: str, owner: Node | None = None) -> Any:
        """Validate one node against one spec; returns the plain value or ``_BAD``.

        ``owner`` is the key node the value belongs to: a missing key is reported there,
        because a block mapping's own position is its first key, which reads wrong.
        """
        if id(node) in self.bad_nodes:
            return _BAD
        if isinstance(spec, Obj):
            return self.obj(spec, node, path, owner)
        if isinstance(spec, Num):
            return self.number(spec, node, path)
        if isinstance(spec, Vec | Interval):
            n = spec.n if isinstance(spec, Vec) else 2
            item = spec.item if isinstance(spec, Vec) else Num("")
            if not isinstance(node, SequenceNode) or len(node.value) != n:
                got = f"{len(node.value)} items" if isinstance(node, SequenceNode) else (
                    _kind_of(self.scalar(node)) if isinstance(node, ScalarNode) else "a mapping")
                self.report(node, f"{path} must be a list of {n} numbers, got {got}")
                return _BAD
            items = [self.value(item, n_, f"{path}[{i}]") for i, n_ in enumerate(node.value)]
            if any(v is _BAD for v in items):
                return _BAD
            if isinstance(spec, Interval) and not items[0] < items[1]:
                self.report(node, f"{path} must be [min, max] with min < max, got "
                                  f"[{items[0]:g}, {items[1]:g}]")
                return _BAD
            return tuple(items)
        if isinstance(spec, ListOf):
            if not isinstance(node, SequenceNode):
                got = _kind_of(self.scalar(node)) if isinstance(node, ScalarNode) else "a mapping"
                self.report(node, f"{path} must be a list, got {got}")
                return _BAD
            if len(node.value) < spec.min_items:
                self.report(node, f"{path} must have at least {spec.min_items} item(s)")
                return _BAD
            items = [self.value(spec.item, n_, f"{path}[{i}]") for i, n_ in enumerate(node.value)]
            return _BAD if any(v is _BAD for v in items) else [
                (n_, v) for n_, v in zip(node.value, items, strict=True)]
        if isinstance(spec, Opaque):
            return self.plain(node, path)
        if isinstance(spec, Steps):
            return node  # checked item by item in _steps, which needs the mission context
        # scalar kinds: Bool, Text, Choice, Friction
        if not isinstance(node, ScalarNode):
            got = "a list" if isinstance(node, SequenceNode) else "a mapping"
            self.report(node, f"{path} must be {_expected(spec)}, got {got}")
            return _BAD
        value = self.scalar(node)
        if value is _BAD:
            return _BAD
        if isinstance(spec, Bool) and isinstance(value, bool):
            return value
        if isinstance(spec, Text) and isinstance(value, str):
            return value
        if isinstance(spec, Choice) and isinstance(value, str):
            if value in spec.choices:
                return value
            self.report(node, f"{path} must be one of {', '.join(spec.choices)}, got "
                              f"'{value}'{_maybe(value, spec.choices)}")
            return _BAD
        if isinstance(spec, Friction):
            if isinstance(value, str):
                if value in FRICTION_PROFILES:
                    return value
                names = tuple(FRICTION_PROFILES)
                self.report(node, f"{path}: unknown friction '{value}' (expected "
                                  f"{', '.join(names)} or a number μ_s){_maybe(value, names)}")
                return _BAD
            return self.number(Num("", ge=0.0), node, path)
        self.report(node, f"{path} must be {_expected(spec)}, got {_kind_of(value)}")
        return _BAD

    def obj(self, spec: Obj, node: Node, path: str, owner: Node | None = None) -> Any:
        """A mapping: unknown keys (did you mean), missing keys, and each field's value.

        ``key:`` with no value (null) counts as an empty mapping, so ``- land:`` takes the
        defaults and ``- hover:`` says what is missing rather than "got null".
        """
        entries = self.mapping(node, path, nullable=True)
        if entries is _BAD:
            return _BAD
        out: dict[str, Any] = {}
        nodes: dict[str, Node] = {}
        names = tuple(spec.fields)
        suggested: set[str] = set()
        for key, k_node, v_node in entries:
            if id(k_node) in self.bad_nodes:  # a duplicate, already reported
                continue
            sub = spec.fields.get(key)
            if sub is None:
                self.report(k_node, f"unknown key '{key}' {_in(path)}{_suggest(key, names)}")
                suggested.update(difflib.get_close_matches(key, names, n=1, cutoff=0.6))
                out[key] = _BAD
                continue
            out[key] = self.value(sub, v_node, _join(path, key), owner=k_node)
            nodes[key] = v_node
        for req in spec.required:
            if req not in out:
                if req not in suggested:  # a misspelling of it is already reported
                    self.report(owner or node, f"missing required key '{req}' {_in(path)}")
                out[req] = _BAD
        out["__nodes__"] = nodes
        return out


def _join(path: str, key: str) -> str:
    return f"{path}.{key}" if path else key


def _in(path: str) -> str:
    return f"in {path}" if path else "at the top level"


def _name(path: str) -> str:
    return path or "the mission"


def _describe_node(node: Node) -> Any:
    """A placeholder value for a collection where a scalar was expected."""
    return [] if isinstance(node, SequenceNode) else {}


def _expected(spec: Any) -> str:
    if isinstance(spec, Bool):
        return "true or false"
    if isinstance(spec, Choice):
        return f"one of {', '.join(spec.choices)}"
    if isinstance(spec, Friction):
        return f"{', '.join(FRICTION_PROFILES)} or a number"
    return "a string"


def _maybe(word: str, options: tuple[str, ...]) -> str:
    close = difflib.get_close_matches(word, options, n=1, cutoff=0.6)
    return f" (did you mean '{close[0]}'?)" if close else ""


def _deep_ok(value: Any) -> bool:
    """No ``_BAD`` anywhere inside a validated value."""
    if value is _BAD:
        return False
    if isinstance(value, dict):
        return all(_deep_ok(v) for k, v in value.items() if not k.startswith("__"))
    if isinstance(value, list | tuple):
        return all(_deep_ok(v) for v in value if not isinstance(v, Node))
    return True


def _get(section: Any, key: str, default: Any) -> Any:
    """A field of a (possibly bad) section, the default when absent or bad."""
    if section is _BAD or not isinstance(section, dict):
        return default
    value = section.get(key, _BAD)
    return default if value is _BAD else value


def friction_mu(friction: str | float) -> float:
    """μ_s of a world friction setting (a profile name or a number)."""
    return FRICTION_PROFILES[friction] if isinstance(friction, str) else float(friction)


def perch_thrust_min_n(mass_kg: float, theta_rad: float, mu: float) -> float:
    """Least thrust that keeps a perch from sliding down (physics doc §4.2)."""
    return mass_kg * G / (math.cos(theta_rad) + mu * math.sin(theta_rad))


# --------------------------------------------------------------------------- the mission


def _build(ck: _Checker, root: Node | None, file: str, text: str) -> Mission | None:
    """Validate the document and, if nothing is wrong, build the Mission."""
    if root is None or (isinstance(root, ScalarNode) and root.tag == _YAML + "null"
                        and root.value in ("", "~", "null", "Null", "NULL")):
        ck.report(root, "the mission file is empty (expected a mapping with 'steps')")
        return None
    ck.scan(root)
    if id(root) in ck.bad_nodes:
        return None
    top = ck.obj(MISSION, root, "")
    if top is _BAD:
        return None
    nodes = top["__nodes__"]

    def section(key: str, default: Any) -> Any:
        """A validated section (a dict), its default when absent, or ``_BAD``."""
        return top.get(key, default)

    vehicle_d = section("vehicle", {})
    safety_d = section("safety", {})
    fence_d = _get(safety_d, "geofence", {})
    world_d = section("world", {})
    transmission_d = section("transmission", {})
    loop_d = section("loop", {})

    base_v, base_s, base_g, base_w, base_t = (VehicleSection(), Safety(), Geofence(), World(),
                                              Transmission())
    fence = Geofence(
        x_m=_get(fence_d, "x_m", base_g.x_m), y_m=_get(fence_d, "y_m", base_g.y_m),
        z_m=_get(fence_d, "z_m", base_g.z_m),
    )
    link_loss_d = _get(safety_d, "link_loss", {})
    link_loss = dict(base_s.link_loss)
    if isinstance(link_loss_d, dict):
        link_loss.update({k: v for k, v in link_loss_d.items()
                          if k != "__nodes__" and v is not _BAD})
    safety = Safety(
        geofence=fence,
        max_speed_mps=_get(safety_d, "max_speed_mps", base_s.max_speed_mps),
        max_tilt_deg=_get(safety_d, "max_tilt_deg", base_s.max_tilt_deg),
        min_battery_v=_get(safety_d, "min_battery_v", base_s.min_battery_v),
        link_timeout_s=_get(safety_d, "link_timeout_s", base_s.link_timeout_s),
        link_loss=link_loss,
    )
    vehicle = VehicleSection(**{
        k: _get(vehicle_d, k, getattr(base_v, k))
        for k in ("mass_kg", "inertia_kgm2", "arm_m", "thrust_max_per_motor_n", "thrust_cap_cmd")
    })
    world = World(**{
        k: _get(world_d, k, getattr(base_w, k))
        for k in ("profile", "seed", "wall_x_m", "friction", "wind_mps", "gust_mps")
    })
    transmission = Transmission(**{
        k: _get(transmission_d, k, getattr(base_t, k))
        for k in ("mode", "threshold", "max_interval_s")
    })
    loop_rate = float(_get(loop_d, "rate_hz", 100.0))

    controller = section("controller", None)
    if controller is not _BAD:
        controller = _controller(ck, controller, nodes.get("controller"), root)

    steps = _steps(ck, nodes.get("steps"), top.get("steps", _BAD), vehicle, safety, world,
                   world_d if world_d is not _BAD else {})

    if ck.problems:
        return None
    assert controller is not _BAD and steps is not None
    return Mission(
        name=top.get("name") or Path(file).stem,
        source=file,
        text=text,
        description=top.get("description") or "",
        vehicle=vehicle,
        controller=controller or {},
        shadow_controller=top.get("shadow_controller"),
        loop_rate_hz=loop_rate,
        transmission=transmission,
        safety=safety,
        world=world,
        steps=steps,
    )


_PATH = re.compile(r"^controller((?:\.[^\s.]+)*)")


def _controller(ck: _Checker, data: Any, node: Node | None, root: Node) -> Any:
    """Run ``controllers.load_config`` and place its message at the key path it names."""
    import controllers  # the package of pure control laws: numpy only

    if data is None:
        data = {}
    try:
        controllers.load_config(data)
    except (ValueError, TypeError) as exc:
        message = str(exc)
        ck.report(_locate(node, message) if node is not None else root, message)
        return _BAD
    return data


def _locate(section: Node, message: str) -> Node:
    """The node a ``controller.a.b must ...`` message is about, as deep as the file has it."""
    match = _PATH.match(message)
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


def _steps(
    ck: _Checker,
    node: Node | None,
    raw: Any,
    vehicle: VehicleSection,
    safety: Safety,
    world: World,
    world_d: Any,
) -> tuple[Step, ...] | None:
    """The step list: one-kind items, their parameters, then the checks across steps."""
    if node is None or raw is _BAD:
        return None
    if not isinstance(node, SequenceNode):
        got = "a mapping" if isinstance(node, MappingNode) else _kind_of(ck.scalar(node))
        ck.report(node, f"steps must be a list of steps (e.g. '- hover: {{duration_s: 2}}'), "
                        f"got {got}")
        return None
    if not node.value:
        ck.report(node, "steps must not be empty")
        return None
    mu = friction_mu(world.friction) if _get(world_d, "friction", "rubber") is not _BAD else None
    steps: list[Step] = []
    phase: str | None = "ground"
    here = (0.0, 0.0, 0.0)
    good = True
    for i, item in enumerate(node.value):
        path = f"steps[{i}]"
        parsed = _step(ck, item, path)
        if parsed is None:
            good = False
            phase = None  # unknown from here on: no phase-order messages that only cascade
            continue
        kind, k_node, params = parsed
        fields = params["__nodes__"]
        # phases: takeoff from the ground, perch from free flight, pose_change while perched
        need = {"takeoff": ("ground",), "hover": ("free",), "approach": ("free",),
                "perch": ("free",), "pose_change": ("perch",), "release": ("perch",),
                "land": ("free",)}.get(kind)
        if need and phase is not None and phase not in need:
            hint = {"ground": "take off first", "perch": "release first",
                    "free": "perch first" if kind in ("pose_change", "release") else "land first"}
            ck.report(k_node, f"{path}: {kind} cannot follow the {phase} phase "
                              f"({hint[phase]})")
        if phase is not None:
            phase = {"takeoff": "free", "perch": "perch", "release": "free",
                     "land": "ground"}.get(kind, phase)
        step_kwargs = _semantics(ck, kind, path, params, fields, vehicle, safety, world, mu,
                                 here)
        if step_kwargs is None or not _deep_ok(params):
            good = False
            continue
        here = step_kwargs.pop("_here", here)
        guard_d = params.get("until") or {}
        guard = Guard(**{k: v for k, v in guard_d.items() if k != "__nodes__"})
        steps.append(Step(
            kind=kind,
            name=params.get("name") or f"{i + 1}:{kind}",
            pos=ck.pos(item),
            until=guard,
            timeout_s=params.get("timeout_s"),
            on_failure=params.get("on_failure", "abort"),
            **step_kwargs,
        ))
    if good and phase != "ground":
        ck.report(node, f"the mission ends in the {phase} phase: end it with a land step")
    return tuple(steps) if good else None


def _step(ck: _Checker, item: Node, path: str) -> tuple[str, Node, dict[str, Any]] | None:
    """One list item ``{kind: {params}}``: exactly one known kind, then its parameters."""
    if id(item) in ck.bad_nodes:
        return None
    if not isinstance(item, MappingNode):
        got = "a list" if isinstance(item, SequenceNode) else _kind_of(ck.scalar(item))
        ck.report(item, f"{path} must be a mapping with one step kind "
                        f"(e.g. '- hover: {{duration_s: 2}}'), got {got}")
        return None
    entries = ck.mapping(item, path, nullable=False)
    if entries is _BAD:
        return None
    kinds = []
    for key, k_node, v_node in entries:
        if id(k_node) in ck.bad_nodes:
            continue
        if key in STEP_KINDS:
            kinds.append((key, k_node, v_node))
        elif key in COMMON or key in ("duration_s", "height_m", "theta_d_rad"):
            ck.report(k_node, f"'{key}' in {path} belongs inside the step kind's mapping "
                              f"(e.g. '- hover: {{{key}: ...}}')")
        else:
            ck.report(k_node, f"unknown step kind '{key}' in {path}{_suggest(key, STEP_KINDS)}")
    if not kinds:
        if not item.value:
            ck.report(item, f"{path} is empty: expected one of {', '.join(STEP_KINDS)}")
        return None
    for extra in kinds[1:]:
        ck.report(extra[1], f"{path} has two step kinds ('{kinds[0][0]}' and '{extra[0]}'): "
                            "give each its own list item")
    if len(kinds) > 1:
        return None
    kind, k_node, v_node = kinds[0]
    params = ck.obj(MISSION.fields["steps"].kinds[kind], v_node, f"{path}.{kind}")
    if params is _BAD:
        return None
    if "__nodes__" not in params:
        params["__nodes__"] = {}
    params["__node__"] = v_node if isinstance(v_node, MappingNode) else k_node
    return kind, k_node, params


def _semantics(
    ck: _Checker,
    kind: str,
    path: str,
    p: dict[str, Any],
    nodes: dict[str, Node],
    vehicle: VehicleSection,
    safety: Safety,
    world: World,
    mu: float | None,
    here: tuple[float, float, float],
) -> dict[str, Any] | None:
    """Kind-specific defaults and the checks a key table cannot express."""
    spec = MISSION.fields["steps"].kinds[kind]
    where = p["__node__"]

    def val(key: str) -> Any:
        if key in p:
            return p[key]
        sub = spec.fields.get(key)
        return getattr(sub, "default", None)

    fence = safety.geofence
    out: dict[str, Any] = {}
    bad = any(v is _BAD for k, v in p.items() if not k.startswith("__"))
    guard = p.get("until")
    if guard is not None and guard is not _BAD:
        lo, hi = guard.get("front_range_above_m"), guard.get("front_range_below_m")
        if lo not in (None, _BAD) and hi not in (None, _BAD) and lo >= hi:
            ck.report(guard["__nodes__"]["front_range_above_m"],
                      f"{path}.{kind}.until can never hold: front_range_above_m {lo:g} >= "
                      f"front_range_below_m {hi:g}")
            bad = True
    if kind == "takeoff":
        h = val("height_m")
        if h is not _BAD and not fence.z_m[0] <= h <= fence.z_m[1]:
            ck.report(nodes["height_m"], f"{path}.takeoff.height_m {h:g} m is outside the "
                                         f"geofence z {list(fence.z_m)}")
            bad = True
        out.update(height_m=h, duration_s=val("duration_s"))
        if h is not _BAD:
            out["_here"] = (here[0], here[1], h)
    elif kind in ("hover", "wait", "release", "land"):
        out["duration_s"] = val("duration_s")
        if kind == "land":
            out["_here"] = (here[0], here[1], 0.0)
    elif kind == "approach":
        target, standoff, speed = p.get("target_m"), p.get("standoff_m"), val("speed_mps")
        if (target is None) == (standoff is None):
            which = "both" if target is not None else "neither"
            ck.report(where, f"{path}.approach needs exactly one of target_m or standoff_m "
                             f"(got {which})")
            bad = True
        if target not in (None, _BAD):
            if not fence.contains(target):
                ck.report(nodes["target_m"], f"{path}.approach.target_m "
                          f"[{', '.join(f'{v:g}' for v in target)}] is outside the geofence "
                          f"x {list(fence.x_m)} y {list(fence.y_m)} z {list(fence.z_m)}")
                bad = True
            elif world.wall_x_m is not None and target[0] >= world.wall_x_m:
                ck.report(nodes["target_m"], f"{path}.approach.target_m x {target[0]:g} m is "
                                             f"at or behind the wall (world.wall_x_m "
                                             f"{world.wall_x_m:g})")
                bad = True
        if speed is not _BAD and speed > safety.max_speed_mps:
            ck.report(nodes["speed_mps"], f"{path}.approach.speed_mps {speed:g} exceeds "
                                          f"safety.max_speed_mps {safety.max_speed_mps:g}")
            bad = True
        out.update(target_m=target if target is not _BAD else None,
                   standoff_m=standoff if standoff is not _BAD else None, speed_mps=speed)
        if not bad and speed is not _BAD:
            goal = target
            if goal is None and world.wall_x_m is not None and standoff is not None:
                goal = (world.wall_x_m - standoff, here[1], here[2])
            if goal is not None:
                out["duration_s"] = math.dist(here, goal) / speed
                out["_here"] = tuple(float(v) for v in goal)
    elif kind == "perch":
        theta = val("theta_d_rad")
        if theta is not _BAD:
            bad |= not _pitch_ok(ck, nodes["theta_d_rad"], f"{path}.perch.theta_d_rad", theta,
                                 vehicle, world, mu)
        out.update(theta_d_rad=theta, ramp_s=val("ramp_s"), hold_s=val("hold_s"))
    elif kind == "pose_change":
        targets = []
        for j, (t_node, t) in enumerate(p.get("targets") if p.get("targets") is not _BAD else []):
            tpath = f"{path}.pose_change.targets[{j}]"
            th, z, dur = t.get("theta_d_rad"), t.get("z_m"), t.get("duration_s")
            if th is None and z is None:
                ck.report(t_node, f"{tpath} needs theta_d_rad and/or z_m")
                bad = True
            if th not in (None, _BAD):
                bad |= not _pitch_ok(ck, t["__nodes__"]["theta_d_rad"], f"{tpath}.theta_d_rad",
                                     th, vehicle, world, mu)
            if z not in (None, _BAD) and not fence.z_m[0] <= z <= fence.z_m[1]:
                ck.report(t["__nodes__"]["z_m"], f"{tpath}.z_m {z:g} m is outside the geofence "
                                                 f"z {list(fence.z_m)}")
                bad = True
            if not any(v is _BAD for v in (th, z, dur)):
                targets.append(PoseTarget(theta_d_rad=th, z_m=z, duration_s=dur))
        out["targets"] = tuple(targets)
    timeout = p.get("timeout_s")
    planned = None if bad else _planned_s(kind, out)
    unguarded = not isinstance(guard, dict) or all(
        v is None for k, v in guard.items() if k != "__nodes__")
    if (not bad and unguarded and timeout is not None and planned is not None
            and timeout < planned):  # with an until: guard the guard may end it in time
        ck.report(nodes["timeout_s"], f"{path}.{kind}.timeout_s {timeout:g} s is shorter than "
                                      f"the step's planned {planned:g} s: it would always fail")
        bad = True
    if bad:
        return None
    return out


def _planned_s(kind: str, fields: dict[str, Any]) -> float | None:
    """The time a step takes by its own parameters (before telemetry can shorten it)."""
    if kind == "perch":
        return fields["ramp_s"] + fields["hold_s"]
    if kind == "pose_change":
        return sum(t.duration_s for t in fields["targets"])
    if kind == "approach":
        return None  # guards or the wall end it; its derived duration is only a plan
    return fields.get("duration_s")


def _pitch_ok(
    ck: _Checker, node: Node, path: str, theta: float, vehicle: VehicleSection, world: World,
    mu: float | None,
) -> bool:
    """A perched pitch: below the tumble limit, and holdable by the capped thrust."""
    if theta >= TUMBLE_LIMIT_RAD:
        ck.report(node, f"{path} {theta:g} rad reaches the firmware tumble limit "
                        f"(must stay < 60° = {TUMBLE_LIMIT_RAD:.3f} rad)")
        return False
    if mu is None:
        return True
    t_min = perch_thrust_min_n(vehicle.mass_kg, theta, mu)
    if t_min > THRUST_CAP_N:
        surface = world.friction if isinstance(world.friction, str) else "the wall"
        ck.report(node, f"{path} {theta:g} rad cannot be held on {surface} (μ {mu:g}) at "
                        f"{vehicle.mass_kg:g} kg: needs T_min {t_min:.3f} N > the "
                        f"{THRUST_CAP_N:g} N thrust cap")
        return False
    return True


# --------------------------------------------------------------------------------- API


def _offset_pos(file: str, text: str, offset: int) -> SourcePos:
    before = text[:offset]
    return SourcePos(file, before.count("\n") + 1, offset - (before.rfind("\n") + 1) + 1)


def check_text(text: str | bytes, source: str = "<mission>") -> tuple[Mission | None,
                                                                     list[Problem]]:
    """:func:`check` on text already read (``source`` names it in messages)."""
    try:
        return _check_text(text, source)
    except Exception as exc:  # a bug in the checker must still come out as a message
        return None, [Problem(SourcePos(source, 1, 1),
                              f"internal error while checking: {type(exc).__name__}: {exc}")]


def _check_text(text: str | bytes, source: str) -> tuple[Mission | None, list[Problem]]:
    if isinstance(text, bytes):
        try:
            text = text.decode("utf-8-sig")
        except UnicodeDecodeError as exc:
            pos = _offset_pos(source, text[: exc.start].decode("utf-8", "replace"),
                              len(text[: exc.start].decode("utf-8", "replace")))
            return None, [Problem(pos, f"the file is not UTF-8 text (byte "
                                       f"0x{text[exc.start]:02x})")]
    ck = _Checker(source)
    try:
        root = yaml.compose(text, Loader=yaml.SafeLoader)
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        pos = (SourcePos(source, mark.line + 1, mark.column + 1) if mark
               else SourcePos(source, 1, 1))
        message = f"YAML syntax error: {exc.problem or exc.context}"
        if exc.problem and exc.context and exc.context_mark:
            message += f" ({exc.context} at line {exc.context_mark.line + 1})"
        return None, [Problem(pos, message)]
    except yaml.reader.ReaderError as exc:
        return None, [Problem(_offset_pos(source, text, exc.position),
                              f"YAML syntax error: {exc.reason}")]
    except yaml.YAMLError as exc:
        return None, [Problem(SourcePos(source, 1, 1), f"YAML syntax error: {exc}")]
    except RecursionError:
        return None, [Problem(SourcePos(source, 1, 1), "the YAML nests too deeply")]
    mission = _build(ck, root, source, text)
    problems = sorted(set(ck.problems), key=lambda p: (p.pos.line, p.pos.col, p.message))
    return (mission if not problems else None), problems


def check(path: str | Path) -> tuple[Mission | None, list[Problem]]:
    """Validate a mission file: the Mission if it is flyable, and every problem found.

    Never raises for a bad file: an unreadable file is a problem at line 1 too.
    """
    source = str(path)
    try:
        data = Path(path).read_bytes()
    except OSError as exc:
        return None, [Problem(SourcePos(source, 1, 1), f"cannot read the file: {exc.strerror}")]
    return check_text(data, source)


def load(path: str | Path) -> Mission:
    """The validated Mission, or :class:`MissionError` listing every problem."""
    mission, problems = check(path)
    if mission is None:
        raise MissionError(problems)
    return mission


# ------------------------------------------------------------------------------ summary


def _fmt_guard(guard: Guard) -> str:
    parts = [f"{k} {str(v).lower() if isinstance(v, bool) else f'{v:g}'}"
             for k in GUARD_KEYS if (v := getattr(guard, k)) is not None]
    return ", ".join(parts)


def step_time_s(step: Step) -> float | None:
    """Planned duration of one step (None if it depends on telemetry)."""
    if step.kind == "perch":
        return (step.ramp_s or 0.0) + (step.hold_s or 0.0)
    if step.kind == "pose_change":
        return sum(t.duration_s for t in step.targets)
    return step.duration_s


def summary(mission: Mission) -> str:
    """A one-screen plan: each step with its time and distance, the expected flight time."""
    w, t = mission.world, mission.transmission
    ctype = mission.controller.get("type", "default") if mission.controller else "default"
    lines = [f"mission {mission.name} ({mission.source})"]
    if mission.description:
        lines.append("  " + mission.description.strip().splitlines()[0])
    mode = (f"event (threshold {t.threshold:g}, at least every {t.max_interval_s:g} s)"
            if t.mode == "event" else "periodic")
    lines.append(f"controller {ctype}, loop {mission.loop_rate_hz:g} Hz, transmission {mode}")
    mu = friction_mu(w.friction)
    wall = f"wall at x = {w.wall_x_m:g} m" if w.wall_x_m is not None else "no wall"
    lines.append(f"world (sim only): {w.profile}, {wall}, friction {w.friction} (μ {mu:g}), "
                 f"seed {w.seed}; vehicle {mission.vehicle.mass_kg:g} kg")
    lines.append(f"{'#':>2}  {'step':<14}{'plan':<46}{'time':>8}{'dist':>8}")
    total, dist, unknown = 0.0, 0.0, False
    here = (0.0, 0.0, 0.0)
    for i, s in enumerate(mission.steps, 1):
        d = 0.0
        if s.kind == "takeoff":
            plan = f"climb to z {s.height_m:g} m"
            d = abs((s.height_m or 0.0) - here[2])
            here = (here[0], here[1], s.height_m or 0.0)
        elif s.kind == "approach":
            if s.target_m is not None:
                plan = f"to ({', '.join(f'{v:g}' for v in s.target_m)}) m at {s.speed_mps:g} m/s"
                d = math.dist(here, s.target_m)
                here = s.target_m
            else:
                plan = f"to {s.standoff_m:g} m off the wall at {s.speed_mps:g} m/s"
                if s.duration_s is not None and s.speed_mps:
                    d = s.duration_s * s.speed_mps
                    here = (here[0] + d, here[1], here[2])
        elif s.kind == "perch":
            plan = f"pitch to {s.theta_d_rad:g} rad in {s.ramp_s:g} s, hold {s.hold_s:g} s"
            t_min = perch_thrust_min_n(mission.vehicle.mass_kg, s.theta_d_rad or 0.0, mu)
            perch_note = f"T_min {t_min:.2f} N of {THRUST_CAP_N:g} N"
        elif s.kind == "pose_change":
            plan = " → ".join(
                "/".join(x for x in (
                    f"θ {p.theta_d_rad:g}" if p.theta_d_rad is not None else "",
                    f"z {p.z_m:g}" if p.z_m is not None else "") if x)
                for p in s.targets)
        elif s.kind == "land":
            plan = f"descend from z {here[2]:g} m"
            d = here[2]
            here = (here[0], here[1], 0.0)
        else:
            plan = {"hover": "hold position", "release": "leave the wall, back to hover",
                    "wait": "keep the reference"}[s.kind]
        extra = [perch_note] if s.kind == "perch" else []
        if not s.until.is_empty():
            extra.append(f"until {_fmt_guard(s.until)}")
        if s.timeout_s is not None:
            extra.append(f"timeout {s.timeout_s:g} s → {s.on_failure}")
        secs = step_time_s(s)
        if secs is None:
            unknown = True
        else:
            total += secs
        dist += d
        shown = f"{secs:.1f} s" if secs is not None else "?"
        name = s.name if s.name != f"{i}:{s.kind}" else s.kind
        lines.append(f"{i:>2}  {name:<14}{plan:<46}{shown:>8}{d:>6.2f} m")
        if extra:
            lines.append(f"{'':18}{'; '.join(extra)}")
    approx = " (plus telemetry-dependent steps)" if unknown else ""
    lines.append(f"expected flight time {total:.1f} s{approx}, distance {dist:.2f} m")
    return "\n".join(lines)
