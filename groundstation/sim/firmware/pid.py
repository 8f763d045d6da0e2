"""The firmware's ``pidUpdate`` (src/utils/src/pid.c): P on the error, D on the measurement
(no derivative kick), I clamped to ``i_limit``, optional output limit."""

from __future__ import annotations


class Pid:
    __slots__ = ("desired", "i_limit", "integ", "kd", "ki", "kp", "output_limit", "prev")

    def __init__(
        self, kp: float, ki: float, kd: float, i_limit: float = 5000.0, output_limit: float = 0.0
    ) -> None:
        self.kp, self.ki, self.kd = kp, ki, kd
        self.i_limit = i_limit
        self.output_limit = output_limit
        self.integ = 0.0
        self.prev = 0.0
        self.desired = 0.0

    def reset(self) -> None:
        self.integ = 0.0
        self.prev = 0.0

    def update(self, desired: float, measured: float, dt: float, wrap_deg: bool = False) -> float:
        error = desired - measured
        if wrap_deg:
            if error > 180.0:
                error -= 360.0
            elif error < -180.0:
                error += 360.0
        out = self.kp * error
        if self.kd:
            out -= self.kd * (measured - self.prev) / dt
        self.prev = measured
        integ = self.integ + error * dt
        lim = self.i_limit
        if lim:
            integ = lim if integ > lim else (-lim if integ < -lim else integ)
        self.integ = integ
        out += self.ki * integ
        ol = self.output_limit
        if ol:
            out = ol if out > ol else (-ol if out < -ol else out)
        return out
