"""The recording's telemetry topics, named by what they carry, not by how the log plan packs it.

The log plan (``groundstation.link.log_plan``) packs the flight's variables into whatever log
blocks fit the firmware (``p10_0``, ``p100_0`` …): a change of needs, rates or packing renames
and regroups the blocks. The recording does not follow them: each variable goes to the topic
of its *content* (the estimate, the IMU, the flow deck, the rangers, the battery …), decided by
its firmware name alone, so a Foxglove layout, a PlotJuggler session or a script keeps working
whatever the plan. A block's sample is split into one message per content topic it carries;
a content topic whose variables travel in two blocks gets a message as each block arrives,
with the variables of that block.

A message is ``{"t_cf_ms": …, "<group>": {"<name>": …}}``: the Crazyflie's time of the sample
and the variables nested by firmware group (no key holds a ``.``), in the firmware's units and
signs as the plan decodes them (docs/frames.md): ``/cf/estimate.stateEstimate.x`` is the
estimate's x in metres. A variable of a group not listed here goes to ``/cf/group/<group>``.
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any

ESTIMATE = "/cf/estimate"
IMU = "/cf/imu"
FLOW = "/cf/flow"
RANGERS = "/cf/rangers"
BATTERY = "/cf/battery"
SUPERVISOR = "/cf/supervisor"
RADIO = "/cf/radio"
KALMAN = "/cf/kalman"
CONTROLLER = "/cf/controller"
MOTORS = "/cf/motors"
OTHER_PREFIX = "/cf/group/"
"""Variables of any other firmware group: ``/cf/group/<group>``."""

# the ground station's own channels that readers name (schemas.TOPICS has them all)
POSE = "/cf/pose"
SETPOINT = "/cf/setpoint"
SETPOINT_POSE = "/cf/setpoint_pose"
REFERENCE = "/reference"
SCENE = "/scene"
TRUTH = "/sim/truth"
TRUTH_POSE = "/sim/truth_pose"

BY_NAME: dict[str, str] = {
    "range.zrange": FLOW,  # the flow deck's downward ToF
    **{f"range.{d}": RANGERS for d in ("front", "back", "up", "left", "right")},
}
"""Variables whose firmware group holds more than one content (``range``: two decks)."""

BY_GROUP: dict[str, str] = {
    "stateEstimate": ESTIMATE, "stateEstimateZ": ESTIMATE,
    "gyro": IMU, "acc": IMU, "mag": IMU,
    "motion": FLOW,
    "pm": BATTERY,
    "supervisor": SUPERVISOR,
    "radio": RADIO,
    "kalman": KALMAN,
    "controller": CONTROLLER, "pid_rate": CONTROLLER, "pid_attitude": CONTROLLER,
    "ctrltarget": CONTROLLER,
    "motor": MOTORS, "pwm": MOTORS,
}
"""Firmware log group → content topic."""

TITLES: dict[str, str] = {
    ESTIMATE: "cf.Estimate", IMU: "cf.Imu", FLOW: "cf.Flow", RANGERS: "cf.Rangers",
    BATTERY: "cf.Battery", SUPERVISOR: "cf.Supervisor", RADIO: "cf.Radio",
    KALMAN: "cf.Kalman", CONTROLLER: "cf.Controller", MOTORS: "cf.Motors",
}
"""Each content topic's schema name."""

DESCRIPTIONS: dict[str, str] = {
    ESTIMATE: "the on-board state estimate: stateEstimate.x/y/z (m), vx/vy/vz (m/s), "
              "roll/pitch/yaw (deg, legacy pitch sign)",
    IMU: "the IMU: gyro.x/y/z (deg/s), acc.x/y/z (g)",
    FLOW: "the Flow deck: range.zrange (mm), motion.deltaX/deltaY (px), motion.squal",
    RANGERS: "the Multi-ranger: range.front/back/up/left/right (mm)",
    BATTERY: "the battery: pm.vbat (V), pm.state, pm.batteryLevel (%)",
    SUPERVISOR: "the supervisor: supervisor.info (bit field)",
    RADIO: "the radio: radio.rssi (-dBm)",
    KALMAN: "the estimator's health: kalman.varPX/varPY/varPZ (m²)",
    CONTROLLER: "the firmware's controller: pid_rate.roll_outI/pitch_outI, controller.yaw",
    MOTORS: "the motors: motor.m1..m4 (PWM)",
}

CONTENT_TOPICS: tuple[str, ...] = tuple(TITLES)


def topic_of(variable: str) -> str:
    """The content topic of a firmware log variable ``group.name``."""
    topic = BY_NAME.get(variable)
    if topic is not None:
        return topic
    group = variable.partition(".")[0]
    return BY_GROUP.get(group) or f"{OTHER_PREFIX}{group}"


def schema_name(topic: str) -> str:
    """A content topic's schema name (``cf.Estimate``; ``cf.group.<group>`` for the others)."""
    title = TITLES.get(topic)
    if title is not None:
        return title
    return "cf.group." + topic.removeprefix(OTHER_PREFIX)


def topics_of(variables: Iterable[str]) -> list[str]:
    """The content topics of ``variables`` (firmware names), in first-seen order."""
    return list(dict.fromkeys(topic_of(v) for v in variables))


def content_schema(topic: str, variables: Iterable[tuple[str, str]]) -> dict[str, Any]:
    """The JSON Schema of a content topic: ``t_cf_ms`` (required) and each group an object of
    numbers, listing ``variables`` ((``group.name``, cflib C type) pairs; integer types as
    integers); the group may carry more variables (another plan's), always numbers."""
    groups: dict[str, dict[str, Any]] = {}
    for full_name, ctype in variables:
        group, _, name = full_name.partition(".")
        if not group or not name or "." in name:
            raise ValueError(f"log variable {full_name!r} is not group.name")
        kind = "number" if ctype in ("float", "FP16") else "integer"
        groups.setdefault(group, {})[name] = {"type": kind}
    props: dict[str, Any] = {"t_cf_ms": {"type": "integer", "minimum": 0}}
    for group, fields in groups.items():
        props[group] = {"type": "object", "properties": fields,
                        "additionalProperties": {"type": "number"}}
    schema: dict[str, Any] = {"type": "object", "title": schema_name(topic),
                              "properties": props, "required": ["t_cf_ms"]}
    if topic in DESCRIPTIONS:
        schema["description"] = DESCRIPTIONS[topic]
    return schema


Route = tuple[tuple[str, tuple[tuple[str, tuple[tuple[str, str], ...]], ...]], ...]
"""A block's routing: per content topic, per group, the (``group.name``, ``name``) pairs."""


def route(variables: Iterable[str]) -> Route:
    """How a block of ``variables`` (firmware names, packet order) splits into topics."""
    topics: dict[str, dict[str, list[tuple[str, str]]]] = {}
    for full_name in variables:
        group, _, name = full_name.partition(".")
        topics.setdefault(topic_of(full_name), {}).setdefault(group, []).append(
            (full_name, name))
    return tuple((topic, tuple((g, tuple(pairs)) for g, pairs in groups.items()))
                 for topic, groups in topics.items())


def split_routed(r: Route, t_cf_ms: int, values: Any) -> list[tuple[str, dict[str, Any]]]:
    """:meth:`Splitter.split` of a sample of a block routed by :func:`route` (a third of the
    cost: no lookup per name); a variable missing from ``values`` is left out."""
    out = []
    for topic, groups in r:
        payload: dict[str, Any] = {"t_cf_ms": t_cf_ms}
        for group, pairs in groups:
            payload[group] = {name: values[full] for full, name in pairs if full in values}
        out.append((topic, payload))
    return out


class Splitter:
    """A decoded block sample ``{"stateEstimate.x": …}`` → one payload per content topic
    (each name's topic and split remembered: a flight has a few dozen variables and splits
    every sample of them, on the recorder's thread)."""

    def __init__(self) -> None:
        self._route: dict[str, tuple[str, str, str]] = {}

    def split(self, t_cf_ms: int, values: Any) -> list[tuple[str, dict[str, Any]]]:
        out: dict[str, dict[str, Any]] = {}
        route = self._route
        for full_name, value in values.items():
            r = route.get(full_name)
            if r is None:
                group, _, name = full_name.partition(".")
                r = route[full_name] = (topic_of(full_name), group, name)
            payload = out.get(r[0])
            if payload is None:
                payload = out[r[0]] = {"t_cf_ms": t_cf_ms}
            group_values = payload.get(r[1])
            if group_values is None:
                group_values = payload[r[1]] = {}
            group_values[r[2]] = value
        return list(out.items())
