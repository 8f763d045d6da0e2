"""The flight's small parts on their own: the pacer's deadlines and overruns, the blind
policy, the estimation's context and fence view, the geometry, the exit codes."""

from __future__ import annotations

import math
import threading

import numpy as np
import pytest

from controllers import VehicleModel
from controllers.stages import Phase, Stage
from groundstation import errors
from groundstation.flight.blind import BlindPolicy
from groundstation.flight.clock import VirtualClock
from groundstation.flight.estimation import CorrectionContext, FenceView
from groundstation.flight.pacing import Pacer, wait_for
from groundstation.flight.safety import Failsafe, Setpoint
from groundstation.flight.state import Measured
from groundstation.geometry import (
    euler_from_quaternion,
    quaternion_from_euler,
    quaternion_xyzw_from_euler,
    rotation_from_euler,
)

PERIOD_NS = 10_000_000


class _Store:
    def __init__(self) -> None:
        self.fresh = threading.Event()
        self.trigger_rx_ns = 0


def _lockstep_pacer() -> tuple[Pacer, VirtualClock, list[float]]:
    advanced: list[float] = []
    clock = VirtualClock(advanced.append)
    return Pacer(clock, PERIOD_NS, _Store(), phase_locked=False), clock, advanced


def test_lockstep_ticks_fall_on_the_grid():
    pacer, _clock, _ = _lockstep_pacer()
    beats = []
    for _ in range(3):
        beats.append(pacer.wait())
        pacer.advance()
    assert [b.deadline_ns for b in beats] == [PERIOD_NS, 2 * PERIOD_NS, 3 * PERIOD_NS]
    assert all(b.start_ns == b.due_ns == b.deadline_ns and not b.overrun for b in beats)
    assert pacer.overruns == 0


def test_a_late_tick_skips_the_ticks_it_covered_and_counts_an_overrun():
    pacer, clock, _ = _lockstep_pacer()
    pacer.wait()
    pacer.advance()
    clock.sleep_until_ns(int(3.5 * PERIOD_NS))  # the tick took two and a half periods
    beat = pacer.wait()
    assert beat.overrun and beat.k == 2 and beat.deadline_ns == 3 * PERIOD_NS
    assert (pacer.overruns, pacer.skipped_ticks) == (1, 1)


def test_wait_for_advances_a_lockstep_clock_in_10_ms_steps():
    _, clock, advanced = _lockstep_pacer()
    assert not wait_for(clock, lambda: False, 0.05)
    assert advanced == pytest.approx([0.01] * 5)
    assert wait_for(clock, lambda: True, 1.0) and len(advanced) == 5


def _blind(cause: str, policy: str) -> dict[str, Failsafe]:
    return {cause: Failsafe(cause, policy, "free", "", 0.0)}


def test_blind_landing_starts_below_hover_and_sinks_slowly():
    model = VehicleModel()
    hover = model.thrust_cmd(model.hover_thrust_n)
    blind = BlindPolicy(model)
    last = Setpoint(3.0, -2.0, 0.0, 60000)
    first = blind.command("free", 10.0, last, False, _blind("link_loss", "land"))
    later = blind.command("free", 12.0, last, False, _blind("link_loss", "land"))
    assert (first.roll_deg, first.pitch_deg) == (0.0, 0.0)
    assert first.thrust == int(min(60000, hover) * 0.9)
    assert later.thrust == int(min(60000, hover) * (0.9 - 0.1 * 2.0))


def test_blind_hold_keeps_the_last_setpoint_and_rate_mode_holds_still():
    blind = BlindPolicy(VehicleModel())
    last = Setpoint(3.0, -2.0, 5.0, 40000)
    held = blind.command("free", 1.0, last, False, _blind("nan", "hold"))
    assert (held.roll_deg, held.pitch_deg, held.yawrate_dps, held.thrust) == (3.0, -2.0, 0.0,
                                                                              40000)
    perched = blind.command("perch", 1.0, last, False, _blind("link_loss", "land"))
    assert perched.thrust == 40000  # pressed on the wall, that is the perch
    rates = blind.command("perch", 1.0, last, True, _blind("link_loss", "land"))
    assert rates.rate_mode and (rates.roll_deg, rates.pitch_deg) == (0.0, 0.0)
    assert BlindPolicy.is_blind(_blind("nan", "hold"))
    assert not BlindPolicy.is_blind(_blind("geofence", "land"))


class _Ref:
    def __init__(self, stage: Stage) -> None:
        self.stage, self.phase = stage, Phase.PERCH
        self.pos_m, self.vel_mps = np.array([1.0, 0.0, 1.2]), np.array([0.0, 0.0, 0.1])


class _Out:
    def __init__(self, stage: Stage) -> None:
        self.reference = _Ref(stage)


class _Executor:
    phase = "perch"
    touch_x_m, touch_y_m, touch_z_m = 1.0, 0.1, 1.25


def _measured(z_m: float) -> Measured:
    v = np.array([0.0, 0.0, 0.0])
    return Measured(None, np.array([0.9, 0.1, z_m]), v, v, v, True, True)


def test_the_context_reads_the_last_reference_and_the_touch():
    ctx = CorrectionContext.of(_Executor(), _Out(Stage.CONTACT_PITCH))
    assert ctx.has_reference and ctx.stage is Stage.CONTACT_PITCH and not ctx.free_flight
    assert (ctx.touch_z_m, ctx.reference_z_m, ctx.reference_vz_mps) == (1.25, 1.2, 0.1)
    empty = CorrectionContext.of(_Executor(), None)
    assert not empty.has_reference and empty.stage is Stage.NONE and empty.phase == ""


def test_the_fence_sees_the_touch_height_while_pitching_on_the_wall():
    fence = FenceView()
    m = _measured(0.4)  # the down ranger's ray on the wall: the estimate reads low
    pitching = fence.correct(m, CorrectionContext.of(_Executor(), _Out(Stage.CONTACT_PITCH)))
    assert pitching.pos_m[2] == pytest.approx(1.25)
    holding = fence.correct(m, CorrectionContext.of(_Executor(), _Out(Stage.CONTACT_HOLD)))
    assert holding is m


@pytest.mark.parametrize("rpy", [(0.0, 0.0, 0.0), (0.3, -0.7, 2.0), (-1.2, 0.4, -3.0)])
def test_euler_and_quaternion_round_trip(rpy):
    q = quaternion_from_euler(*rpy)
    assert math.isclose(sum(c * c for c in q), 1.0)
    assert euler_from_quaternion(*q) == pytest.approx(rpy)
    w, x, y, z = q
    assert quaternion_xyzw_from_euler(*rpy) == (x, y, z, w)


@pytest.mark.parametrize("rpy", [(0.0, 0.0, 0.0), (0.3, -0.7, 2.0), (-1.2, 0.4, -3.0)])
def test_the_rotation_matrix_is_the_quaternions(rpy):
    """R of the Euler angles equals the rotation matrix of their quaternion, row by row."""
    w, x, y, z = quaternion_from_euler(*rpy)
    from_q = (1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y),
              2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x),
              2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y))
    assert rotation_from_euler(*rpy) == pytest.approx(from_q, abs=1e-12)


def test_one_set_of_exit_codes():
    from groundstation import cli
    from groundstation.flight import session

    assert (errors.EXIT_OK, errors.EXIT_FAILED, errors.EXIT_BAD_INPUT) == (0, 1, 2)
    assert cli.EXIT_BAD_INPUT is session.EXIT_BAD_INPUT is errors.EXIT_BAD_INPUT
    assert errors.FlightError("x").exit_code == errors.EXIT_FAILED


def test_drain_looks_once_at_an_empty_queue_and_applies_what_comes_next_in_order():
    from types import SimpleNamespace

    from groundstation.flight.commands import FlightCommands
    from groundstation.flight.safety import SafetyEnvelope

    records: list[tuple[str, dict]] = []
    recording = SimpleNamespace(record=lambda topic, payload: records.append((topic, payload)))
    commands = FlightCommands(now_ns=lambda: 0, cf=lambda: None, envelope=SafetyEnvelope(),
                              reporter=SimpleNamespace(recording=recording),
                              estop=lambda reason, source: None, watch_heartbeat=False)
    commands.drain()
    assert records == []
    commands.put("key", "a\tpress")
    commands.put("key", "b\trelease")
    commands.drain()
    assert [(p["key"], p["action"]) for _, p in records] == [("a", "press"), ("b", "release")]
    commands.drain()
    assert len(records) == 2
