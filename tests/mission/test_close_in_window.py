"""The close-in's closing-speed slopes, computed once per new front reading, are at every
tick what the readings in its window give (the ranger is 10 Hz: most ticks repeat the last
reading, and the window changes only when a new one arrives)."""

from __future__ import annotations

import pytest

from groundstation.mission.executor.close_in import CloseIn
from tests.mission.test_executor import APPROACH, PERCH, TAKEOFF, fly, mission, ray_cast


def test_the_kept_closing_bias_is_the_window_s_at_every_tick(monkeypatch: pytest.MonkeyPatch):
    held: dict[str, float | None] = {}

    def ranger_10hz(t, pos, theta):
        slot = f"{round(t / 0.01) // 10}"
        if slot not in held:
            held.clear()
            held[slot] = ray_cast(t, pos, theta)
        return held[slot]

    computed = []
    compute = CloseIn._closing_bias
    servo = CloseIn._servo_speed
    checked = []

    def counting(hist):
        computed.append(len(hist))
        return compute(hist)

    def checking(self, t, s):
        servo(self, t, s)
        if self._bias is not None:
            assert self._bias[1] == compute(self._range_hist)
            checked.append(t)

    monkeypatch.setattr(CloseIn, "_closing_bias", staticmethod(counting))
    monkeypatch.setattr(CloseIn, "_servo_speed", checking)
    fly(mission(TAKEOFF, APPROACH, PERCH), t_end_s=25.0, front_range=ranger_10hz)
    assert len(checked) > 50
    assert len(computed) < len(checked) / 5  # once per reading, not once per tick
