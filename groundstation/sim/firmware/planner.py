"""The high-level commander's planner (planner.c): takeoff, land, go_to, stop.

Segments follow the firmware's smooth 7th-order polynomial, which starts and ends at rest with
zero acceleration and jerk, or a straight line at constant speed when ``linear`` is asked for.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import IntEnum


class PlannerState(IntEnum):
    """planner.c's TRAJECTORY_STATE_* (its integer values)."""

    IDLE = 0
    FLYING = 1
    LANDING = 2
    DISABLED = 3


IDLE, FLYING, LANDING, DISABLED = (
    PlannerState.IDLE, PlannerState.FLYING, PlannerState.LANDING, PlannerState.DISABLED
)


def _septic(s: float) -> tuple[float, float, float]:
    """Position, velocity, acceleration of 35s⁴ − 84s⁵ + 70s⁶ − 20s⁷ in s ∈ [0, 1]."""
    s2 = s * s
    s3 = s2 * s
    s4 = s3 * s
    p = s4 * (35.0 - 84.0 * s + 70.0 * s2 - 20.0 * s3)
    v = s3 * (140.0 - 420.0 * s + 420.0 * s2 - 140.0 * s3)
    a = s2 * (420.0 - 1680.0 * s + 2100.0 * s2 - 840.0 * s3)
    return p, v, a


@dataclass
class Segment:
    start: tuple[float, float, float, float]
    end: tuple[float, float, float, float]
    t0_s: float
    duration_s: float
    linear: bool = False

    def evaluate(
        self, t_s: float
    ) -> tuple[tuple[float, ...], tuple[float, ...], tuple[float, ...], bool]:
        """Position (x, y, z, yaw), velocity, acceleration at ``t_s``, and whether it is over."""
        T = max(self.duration_s, 1e-3)
        s = (t_s - self.t0_s) / T
        done = s >= 1.0
        s = 0.0 if s < 0.0 else (1.0 if s > 1.0 else s)
        if self.linear:
            p, v, a = s, (0.0 if done else 1.0), 0.0
        else:
            p, v, a = _septic(s)
        s0, s1 = self.start, self.end
        d0, d1, d2, d3 = s1[0] - s0[0], s1[1] - s0[1], s1[2] - s0[2], s1[3] - s0[3]
        kv = v / T
        ka = a / (T * T)
        pos = (s0[0] + d0 * p, s0[1] + d1 * p, s0[2] + d2 * p, s0[3] + d3 * p)
        vel = (d0 * kv, d1 * kv, d2 * kv, d3 * kv)
        acc = (d0 * ka, d1 * ka, d2 * ka, d3 * ka)
        return pos, vel, acc, done


def _shortest_yaw(start: float, end: float) -> float:
    d = (end - start + math.pi) % (2 * math.pi) - math.pi
    return start + d


class Planner:
    def __init__(self) -> None:
        self.state: PlannerState = IDLE
        self.segment: Segment | None = None
        self.last = (0.0, 0.0, 0.0, 0.0)

    @property
    def finished(self) -> bool:
        return self.segment is None or self._done

    _done: bool = True

    def takeoff(
        self,
        pos: tuple[float, float, float],
        yaw: float,
        height_m: float,
        target_yaw: float,
        duration_s: float,
        t_s: float,
    ) -> int:
        if self.state != IDLE:
            return 1
        start = (pos[0], pos[1], pos[2], yaw)
        self.segment = Segment(
            start, (pos[0], pos[1], height_m, _shortest_yaw(yaw, target_yaw)), t_s, duration_s
        )
        self.state = FLYING
        self._done = False
        return 0

    def land(self, height_m: float, target_yaw: float, duration_s: float, t_s: float) -> int:
        if self.state == IDLE:
            return 1
        x, y, z, yaw = self.last
        self.segment = Segment(
            (x, y, z, yaw), (x, y, height_m, _shortest_yaw(yaw, target_yaw)), t_s, duration_s
        )
        self.state = LANDING
        self._done = False
        return 0

    def go_to(
        self,
        target: tuple[float, float, float],
        yaw: float,
        duration_s: float,
        t_s: float,
        relative: bool,
        linear: bool,
    ) -> int:
        if self.state == IDLE:
            return 1
        x, y, z, cyaw = self.last
        if relative:
            end = (x + target[0], y + target[1], z + target[2], cyaw + yaw)
        else:
            end = (target[0], target[1], target[2], _shortest_yaw(cyaw, yaw))
        self.segment = Segment((x, y, z, cyaw), end, t_s, duration_s, linear)
        self.state = FLYING
        self._done = False
        return 0

    def stop(self) -> None:
        self.state = IDLE
        self.segment = None
        self._done = True

    def evaluate(
        self, t_s: float
    ) -> tuple[tuple[float, ...], tuple[float, ...], tuple[float, ...]] | None:
        """The current goal, or None when idle (the caller then feeds a null setpoint)."""
        if self.state == IDLE or self.segment is None:
            return None
        pos, vel, acc, done = self.segment.evaluate(t_s)
        self.last = (pos[0], pos[1], pos[2], pos[3])
        self._done = done
        if done and self.state == LANDING:
            self.stop()
            return None
        return pos, vel, acc
