"""The telemetry log blocks the ground station asks the Crazyflie for, by group.

Each block fits the firmware's 26-byte limit and the whole set stays within its 16 blocks and
128 variables; the rate is what the source produces (the Multi-ranger updates at 10 Hz, the
battery is slow). The recorder writes each block to ``/cf/log/<name>``.

These are the hand-written, mostly-float blocks (6 blocks, 272 packets/s). A flight uses the
automatic, compressed plan of :mod:`groundstation.link.log_plan` instead (``plan_for(cf)``:
3 blocks, 210 packets/s), whose ``LogPlan.telemetry_blocks()`` gives the same records.
"""

from __future__ import annotations

from dataclasses import dataclass

LOG_TYPE_SIZES = {"uint8_t": 1, "int8_t": 1, "uint16_t": 2, "int16_t": 2, "uint32_t": 4,
                  "int32_t": 4, "float": 4, "FP16": 2}


@dataclass(frozen=True)
class TelemetryBlock:
    name: str
    period_ms: int
    variables: tuple[tuple[str, str], ...]
    """(``group.name``, cflib C type) in the order of the packet."""

    @property
    def size_bytes(self) -> int:
        return sum(LOG_TYPE_SIZES[t] for _, t in self.variables)


def _f(*names: str) -> tuple[tuple[str, str], ...]:
    return tuple((n, "float") for n in names)


TELEMETRY_BLOCKS: tuple[TelemetryBlock, ...] = (
    TelemetryBlock("state", 10, _f(
        "stateEstimate.x", "stateEstimate.y", "stateEstimate.z",
        "stateEstimate.vx", "stateEstimate.vy", "stateEstimate.vz")),
    TelemetryBlock("attitude", 10, _f(
        "stateEstimate.roll", "stateEstimate.pitch", "stateEstimate.yaw",
        "gyro.x", "gyro.y", "gyro.z")),
    TelemetryBlock("flow", 20, (
        ("motion.deltaX", "int16_t"), ("motion.deltaY", "int16_t"), ("motion.squal", "uint8_t"),
        ("motion.motion", "uint8_t"), ("range.zrange", "uint16_t"),
        ("acc.x", "float"), ("acc.y", "float"), ("acc.z", "float"))),
    TelemetryBlock("ranges", 100, tuple(
        (f"range.{n}", "uint16_t") for n in ("front", "back", "up", "left", "right"))),
    TelemetryBlock("battery", 500, (
        ("pm.vbat", "float"), ("pm.state", "int8_t"), ("pm.batteryLevel", "uint8_t"))),
    TelemetryBlock("supervisor", 100, (
        ("supervisor.info", "uint16_t"), ("radio.rssi", "uint8_t"),
        ("kalman.varPX", "float"), ("kalman.varPY", "float"), ("kalman.varPZ", "float"))),
)
