"""Off the wall (groundstation.flight.estimation.reanchor): x range-aided from the pin, y
dead-reckoned from the pin, neither stepping at the switch; pure, no simulator."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from controllers.stages import Stage
from groundstation.flight.estimation import Reanchoring
from tests.flight.test_state_corrections import _ctx, _measured

DT_S = 0.01
WALL_X = 1.06
TOUCH = (1.0, 0.5, 1.5)


def _run(raw_jump_y: float = 0.3):
    """Before the wall (ranger readings fix the wall), on it (the onboard x, y run away),
    level beside it, then free flight backing away at 0.2 m/s in x and drifting 0.05 m/s in
    y; the onboard y jumps by ``raw_jump_y`` 0.2 s into free flight (its wall-drifted
    position corrected by the returning flow) while its velocity is right."""
    notes: list[dict] = []
    r = Reanchoring(notes.append)
    rows = []
    for k in range(600):
        t = k * DT_S
        if t < 1.0:  # hovering 0.3 m off the wall
            stage, touch, free = Stage.NONE, None, True
            x, vx, y, vy, raw_x, raw_y = 0.7, 0.0, 0.5, 0.0, 0.7, 0.5
        elif t < 3.0:  # perched: the onboard estimate drifts by metres
            stage, touch, free = Stage.CONTACT_HOLD, TOUCH, False
            x, vx, y, vy = 1.0, 0.0, 0.5, 0.0
            raw_x, raw_y = 0.7 + 1.2 * (t - 1.0), 0.5 - 0.4 * (t - 1.0)
        elif t < 3.5:
            stage, touch, free = Stage.WALL_SETTLE, TOUCH, False
            x, vx, y, vy = 1.0, 0.0, 0.5, 0.0
            raw_x, raw_y = 3.1, -0.3
        else:  # free: backing off
            stage, touch, free = Stage.NONE, TOUCH, True
            s = t - 3.5
            x, vx, y, vy = 1.0 - 0.2 * s, -0.2, 0.5 + 0.05 * s, 0.05
            raw_x = 3.1 - 0.2 * s
            raw_y = -0.3 + 0.05 * s + (raw_jump_y if s >= 0.2 else 0.0)
        ranger = round(WALL_X - x, 3) if k % 10 == 0 else round(WALL_X - x + 0.0, 3)
        front = ranger if (x < 0.99 or t < 1.0) or stage is Stage.WALL_SETTLE else None
        m = _measured(t, (raw_x, raw_y, 1.5), vx, 0.0, front)
        m.vel_mps[1] = vy
        m.telemetry.vel_mps[1] = vy
        r.update(m, _ctx(stage, free, touch))
        rows.append((t, raw_x + r.dx_m, raw_y + r.dy_m, x, y, r.on_wall))
    return rows, notes


def test_the_touch_pins_and_the_release_re_anchors_without_a_step():
    rows, notes = _run()
    on = [row for row in rows if 1.0 <= row[0] < 3.0]
    assert all(row[5] for row in on)
    assert all(row[1] == pytest.approx(TOUCH[0]) and row[2] == pytest.approx(TOUCH[1])
               for row in on)
    after = [row for row in rows if row[0] >= 2.9]
    # neither x nor y steps at the switch, and the onboard y's jump is not followed
    assert max(abs(b[1] - a[1]) for a, b in itertools.pairwise(after)) < 0.02
    assert max(abs(b[2] - a[2]) for a, b in itertools.pairwise(after)) < 0.002
    assert [n["event"] for n in notes].count("reanchor") == 1


def test_off_the_wall_x_follows_the_ranger_and_y_the_velocity():
    rows, _ = _run()
    t, x, y, x_true, y_true, _ = rows[-1]
    assert t > 5.5
    assert x == pytest.approx(x_true, abs=0.01)  # the wall, fixed before the touch
    assert y == pytest.approx(y_true, abs=0.005)  # the pin plus ∫ vy: no jump of 0.3 m
    errs = np.array([abs(r[2] - r[4]) for r in rows if r[0] >= 3.5])
    assert errs.max() < 0.005
