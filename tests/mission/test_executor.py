"""The mission executor, flown against a kinematic vehicle that follows the reference exactly
(one tick late) and a front ranger ray-cast against a wall, or scripted."""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
import pytest

from controllers import Reference
from controllers.config import PerchConfig
from controllers.perch.model import com_rise_m
from controllers.stages import Stage
from groundstation.mission.detection import Telemetry
from groundstation.mission.executor import (
    EVENT_KINDS,
    ExecutorConfig,
    ExecutorOutput,
    MissionExecutor,
    RetryConfig,
)
from groundstation.mission.executor.align import ALIGN_BUDGET_S, ALIGN_MAX_S, ALIGN_RANGE_M
from groundstation.mission.executor.approach import ARRIVE_MAX_S
from groundstation.mission.executor.close_in import (
    CLOSE_IN_SPEED_MPS,
    TOUCH_ACC_MARGIN_M,
    TOUCH_PRESS_S,
    TOUCH_REACH_M,
    TOUCH_TOLERANCE_M,
    touch_drop_m,
)
from groundstation.mission.executor.landing import LEAVE_SETTLE_S
from groundstation.mission.executor.retry import WALL_PRESS_RAD
from groundstation.mission.executor.states import (
    ALIGN_TRANSITIONS,
    APPROACH_TRANSITIONS,
    MODE_TRANSITIONS,
    PERCH_TRANSITIONS,
    WALL_STAGE_TRANSITIONS,
    AlignState,
    ApproachState,
    IllegalTransition,
    Mode,
    PerchState,
    StateMachine,
)
from groundstation.mission.model import Guard, Mission, PoseTarget, SourcePos, Step, new_step

DT_S = 0.01
WALL_X_M = 1.05
POS = SourcePos("test.yaml", 1, 1)


def step(kind: str, name: str | None = None, **kw) -> Step:
    return new_step(kind, name=name or kind, pos=POS, **kw)


def mission(*steps: Step) -> Mission:
    return Mission(name="t", source="test.yaml", text="", steps=tuple(steps))


TAKEOFF = step("takeoff", height_m=1.5, duration_s=2.0)
HOVER = step("hover", duration_s=1.0)
APPROACH = step("approach", standoff_m=0.2, speed_mps=0.3, timeout_s=10.0)
PERCH = step("perch", theta_d_rad=1.0, ramp_s=0.4, hold_s=1.0, timeout_s=8.0)
POSES = step("pose_change", targets=(PoseTarget(theta_d_rad=0.8, z_m=None, duration_s=1.0),
                                     PoseTarget(theta_d_rad=1.0, z_m=1.45, duration_s=1.0)))
RELEASE = step("release", duration_s=2.0)
LAND = step("land", duration_s=2.0)


RangeFn = Callable[[float, np.ndarray, float], float | None]


def ray_cast(t: float, pos: np.ndarray, theta: float) -> float | None:
    """Front ray (cos θ, 0, −sin θ) against the wall plane x = WALL_X_M."""
    c = math.cos(theta)
    if c < 0.05:
        return None
    r = (WALL_X_M - pos[0]) / c
    return r if 0.0 < r < 4.0 else None


def no_wall(t: float, pos: np.ndarray, theta: float) -> float | None:
    return None


def fly(
    m: Mission,
    t_end_s: float = 40.0,
    front_range: RangeFn = ray_cast,
    config: ExecutorConfig | None = None,
    stop_when_done: bool = True,
) -> tuple[MissionExecutor, list[ExecutorOutput]]:
    ex = MissionExecutor(m, (0.0, 0.5, 0.0), 0.0, config)
    outs: list[ExecutorOutput] = []
    ref: Reference | None = None
    theta = 0.0
    for k in range(round(t_end_s / DT_S) + 1):
        t = k * DT_S
        tel = None
        if ref is not None:
            tel = Telemetry(t_s=t, pos_m=tuple(ref.pos_m), vel_mps=tuple(ref.vel_mps),
                            rpy_rad=(0.0, theta, 0.0),
                            front_range_m=front_range(t, ref.pos_m, theta),
                            acc_g=None, battery_v=4.0)
        out = ex.update(t, tel)
        outs.append(out)
        ref = out.reference
        theta = out.sample.theta_rad if out.sample is not None else ref.theta_d_rad
        if stop_when_done and out.done:
            break
    return ex, outs


def events(outs: list[ExecutorOutput], kinds: tuple[str, ...] | None = None) -> list[tuple]:
    return [(e.step_name, e.event) for o in outs for e in o.events
            if kinds is None or e.event in kinds]


def assert_continuous(outs: list[ExecutorOutput]) -> None:
    """Consecutive 100 Hz samples may differ by at most 1.5× the largest rate × dt."""
    live = [o for o in outs if not (o.done and o.action is None and o.activity == "cut")]
    pos = np.array([o.reference.pos_m for o in live])
    vel = np.array([o.reference.vel_mps for o in live])
    acc = np.array([o.reference.acc_mps2 for o in live])
    th = np.array([o.sample.theta_rad for o in live])
    thd = np.array([o.sample.theta_rate_radps for o in live])
    v_max = np.linalg.norm(vel, axis=1).max()
    a_max = np.linalg.norm(acc, axis=1).max()
    dpos = np.linalg.norm(np.diff(pos, axis=0), axis=1)
    dvel = np.linalg.norm(np.diff(vel, axis=0), axis=1)
    assert dpos.max() < v_max * DT_S * 1.5 + 1e-9, (dpos.argmax(), dpos.max())
    assert dvel.max() < a_max * DT_S * 1.5 + 1e-9, (dvel.argmax(), dvel.max())
    assert np.abs(np.diff(th)).max() < np.abs(thd).max() * DT_S * 1.5 + 1e-9


FULL = mission(TAKEOFF, HOVER, APPROACH, PERCH, POSES, RELEASE, LAND)
PERCH_LONG = step("perch", theta_d_rad=1.0, ramp_s=0.4, hold_s=1.0, timeout_s=24.0)
FULL_LONG = mission(TAKEOFF, HOVER, APPROACH, PERCH_LONG, POSES, RELEASE, LAND)
"""With a perch timeout that leaves the y pauses their whole budget (as perch_fixed's)."""


@pytest.fixture(scope="module")
def full_flight():
    """The whole mission against the kinematic vehicle (no accelerometer: the touch is the
    front range at the level reach). One attempt: the kinematic vehicle does not rise as it
    pivots, so it perches where it touched, below the perch height, and a retry would follow."""
    return fly(FULL, config=ExecutorConfig(retry=RetryConfig(attempts=1)))


def test_the_steps_run_in_order(full_flight):
    _, outs = full_flight
    lifecycle = events(outs, ("start", "complete", "done", "timeout", "guard"))
    names = ["takeoff", "hover", "approach", "perch", "pose_change", "release", "land"]
    expected = [(n, e) for n in names for e in ("start", "complete")] + [("land", "done")]
    assert lifecycle == expected
    assert outs[-1].done and not outs[-1].failed
    assert all(e[1] in EVENT_KINDS for e in events(outs))


def test_the_perch_is_detected_and_phases_change(full_flight):
    _, outs = full_flight
    evs = events(outs, ("contact", "contact_lost", "perched", "phase", "touch"))
    # touch, then pitch: the close-in (free phase) sees the contact, judges the touch, and
    # only then does the perch phase (the pitch-up) begin
    assert evs[:4] == [("perch", "contact"), ("perch", "touch"), ("perch", "phase"),
                       ("perch", "perched")]
    assert ("release", "phase") in evs and ("release", "contact_lost") in evs
    phases = [o.phase for o in outs]
    assert phases[0] == "free" and phases[-1] == "ground"
    perch_refs = [o for o in outs if o.step_name == "perch"]
    touch_i = next(i for i, o in enumerate(perch_refs) if any(e.event == "touch" for e in o.events))
    assert all(o.reference.phase == "free" for o in perch_refs[:touch_i])
    assert all(o.reference.theta_d_rad == 0.0 for o in perch_refs[:touch_i])
    assert all(o.reference.phase == "perch" for o in perch_refs[touch_i:])
    # perched: held at θ_d = 1 near the wall, for hold_s after the detector said perched
    perched_t = next(e.t_s for o in outs for e in o.events if e.event == "perched")
    complete_t = next(e.t_s for o in outs for e in o.events
                      if e.event == "complete" and e.step_name == "perch")
    assert complete_t - perched_t == pytest.approx(1.0, abs=DT_S)
    last = perch_refs[-1]
    assert last.reference.theta_d_rad == pytest.approx(1.0)
    # the wall holds x: the reference stops where the bumper touched (within its stop)
    touch_x = perch_refs[touch_i].reference.pos_m[0]
    assert last.reference.pos_m[0] == pytest.approx(touch_x, abs=0.015)


def test_the_approach_stops_at_the_standoff_at_the_speed_limit(full_flight):
    _, outs = full_flight
    app = [o for o in outs if o.step_name == "approach"]
    speeds = [np.linalg.norm(o.reference.vel_mps) for o in app]
    assert max(speeds) <= 0.3 + 1e-9
    x_end = app[-1].reference.pos_m[0]
    assert WALL_X_M - x_end == pytest.approx(0.2, abs=0.01)


def test_pose_change_and_release_reach_their_targets(full_flight):
    _, outs = full_flight
    poses = [o for o in outs if o.step_name == "pose_change"]
    # the tick that completes a step already belongs to the next one: compare with tolerance
    assert poses[-1].reference.theta_d_rad == pytest.approx(1.0, abs=1e-4)
    assert poses[-1].reference.pos_m[2] == pytest.approx(1.45, abs=1e-4)
    assert min(o.reference.theta_d_rad for o in poses) == pytest.approx(0.8, abs=1e-3)
    rel = [o for o in outs if o.step_name == "release"]
    assert rel[-1].reference.phase == "free" and rel[-1].reference.theta_d_rad == pytest.approx(0)
    perch_x = poses[-1].reference.pos_m[0]
    assert rel[-1].reference.pos_m[0] == pytest.approx(perch_x - 0.3, abs=1e-3)
    assert outs[-1].reference.pos_m[2] == pytest.approx(0.0, abs=1e-9)


def test_references_are_continuous_across_every_change(full_flight):
    _, outs = full_flight
    assert_continuous(outs)


def test_an_approach_guard_ends_it_early_and_smoothly():
    app = step("approach", target_m=(1.2, 0.5, 1.5), speed_mps=0.4,
               until=Guard(front_range_below_m=0.3))
    _, outs = fly(mission(TAKEOFF, app, HOVER, LAND))
    evs = events(outs, ("start", "complete", "guard", "done"))
    assert evs[:5] == [("takeoff", "start"), ("takeoff", "complete"), ("approach", "start"),
                       ("approach", "guard"), ("approach", "complete")]
    guard_out = next(o for o in outs if any(e.event == "guard" for e in o.events))
    assert WALL_X_M - guard_out.reference.pos_m[0] < 0.3 + 0.4 * 2 * DT_S
    assert np.linalg.norm(guard_out.reference.vel_mps) > 0.05  # it was moving ...
    hover = [o for o in outs if o.step_name == "hover"]
    assert np.linalg.norm(hover[-1].reference.vel_mps) < 1e-9  # ... and stopped in the hover
    assert hover[-1].reference.pos_m[0] < WALL_X_M - 0.15  # a 0.6 s stop from 0.4 m/s
    assert_continuous(outs)


def test_a_guard_on_missing_telemetry_never_holds():
    hover = step("hover", duration_s=1.0, until=Guard(front_range_below_m=5.0))
    _, outs = fly(mission(TAKEOFF, hover, LAND), front_range=no_wall)
    assert ("hover", "guard") not in events(outs)


def test_the_approach_toward_no_wall_stops_at_the_geofence_and_fails():
    app = step("approach", standoff_m=0.2, speed_mps=0.5, on_failure="land")
    _, outs = fly(mission(TAKEOFF, app, PERCH, LAND), front_range=no_wall)
    evs = events(outs, ("timeout", "done"))
    assert evs == [("approach", "timeout"), ("approach", "done")]
    assert max(o.reference.pos_m[0] for o in outs) <= 1.5 - 0.1 + 1e-9  # geofence − margin
    assert outs[-1].done and not outs[-1].failed


def _timeout_flight(policy: str, t_end_s: float = 30.0):
    perch = step("perch", theta_d_rad=1.0, ramp_s=0.4, hold_s=1.0, timeout_s=3.0,
                 on_failure=policy)
    app = step("approach", target_m=(0.85, 0.5, 1.5), speed_mps=0.3)
    return fly(mission(TAKEOFF, app, perch, RELEASE, LAND), t_end_s, front_range=no_wall)


def _timeout_tick(outs):
    return next(i for i, o in enumerate(outs) if any(e.event == "timeout" for e in o.events))


def test_a_perch_without_contact_times_out_and_holds():
    _, outs = _timeout_flight("hold", t_end_s=20.0)
    i = _timeout_tick(outs)
    perch_start = next(e.t_s for o in outs for e in o.events
                       if e.event == "start" and e.step_name == "perch")
    assert outs[i].events[0].t_s - perch_start == pytest.approx(3.0, abs=DT_S)
    assert outs[i].action == "hold"
    assert [o.action for o in outs if o.action] == ["hold"]  # only on the tick it is decided
    assert not outs[-1].done and not outs[-1].failed
    # it never touched, so it is still in free flight (the close-in stage) when it holds
    assert outs[-1].step_name == "perch" and outs[-1].phase == "free"
    assert outs[-1].activity == "held"
    np.testing.assert_allclose(outs[-1].reference.pos_m, outs[i].reference.pos_m, atol=0.1)
    assert np.linalg.norm(outs[-1].reference.vel_mps) < 1e-9
    assert "release" not in {o.step_name for o in outs}
    assert_continuous(outs)


def test_a_perch_timeout_with_land_lands_from_where_it_is():
    _, outs = _timeout_flight("land")
    i = _timeout_tick(outs)
    assert outs[i].action == "land"
    # never touched: no perch phase to leave, so no phase change on the way down
    assert events(outs[i:], ("timeout", "abort", "phase", "done")) == [
        ("perch", "timeout"), ("perch", "done")]
    assert outs[-1].done and not outs[-1].failed
    # it ends at the touchdown (the height below 5 cm for 0.3 s), a little before the
    # reference itself reaches the floor
    assert events(outs[i:], ("touchdown",)) == [("perch", "touchdown")]
    assert 0.0 <= outs[-1].reference.pos_m[2] < 0.05
    assert outs[-1].reference.pos_m[0] == pytest.approx(outs[i].reference.pos_m[0] - 0.3,
                                                        abs=0.05)
    assert outs[-1].phase == "ground"
    assert "release" not in {o.step_name for o in outs}
    assert_continuous(outs)


def test_a_perch_timeout_with_cut_cuts_at_once():
    _, outs = _timeout_flight("cut")
    i = _timeout_tick(outs)
    assert i == len(outs) - 1
    assert outs[i].action == "cut"
    assert outs[i].done and outs[i].failed and outs[i].phase == "ground"
    assert events(outs[i:]) == [("perch", "timeout"), ("perch", "done")]


def test_a_perch_timeout_with_abort_lands_then_fails():
    _, outs = _timeout_flight("abort")
    i = _timeout_tick(outs)
    assert outs[i].action == "abort"
    assert [e.event for e in outs[i].events][:2] == ["timeout", "abort"]
    assert not any(o.failed for o in outs[:-1])  # it keeps flying the landing ...
    assert outs[-1].done and outs[-1].failed  # ... and fails once down
    assert 0.0 <= outs[-1].reference.pos_m[2] < 0.05  # (at the touchdown)
    assert_continuous(outs)


def test_a_timeout_on_the_ground_lands_at_once():
    wait = step("wait", duration_s=5.0, timeout_s=1.0, on_failure="abort")
    _, outs = fly(mission(wait, TAKEOFF))
    assert outs[0].phase == "ground"
    assert events(outs, ("timeout", "abort", "done")) == [
        ("wait", "timeout"), ("wait", "abort"), ("wait", "done")]
    assert outs[-1].failed and max(o.reference.pos_m[2] for o in outs) == 0.0


def test_an_empty_mission_is_done_at_once():
    _, outs = fly(mission())
    assert outs[0].done and not outs[0].failed and events(outs) == [("", "done")]


def test_an_approach_to_a_target_is_speed_limited_and_arrives():
    app = step("approach", target_m=(0.6, 0.2, 1.2), speed_mps=0.25)
    _, outs = fly(mission(TAKEOFF, app, LAND))
    seg = [o for o in outs if o.step_name == "approach"]
    assert max(np.linalg.norm(o.reference.vel_mps) for o in seg) <= 0.25 + 1e-9
    done = next(o for o in outs if any(e.event == "complete" and e.step_name == "approach"
                                       for e in o.events))
    np.testing.assert_allclose(done.reference.pos_m, (0.6, 0.2, 1.2), atol=1e-9)
    assert_continuous(outs)


def _fly_scripted(m: Mission, telemetry: Callable[[float, Reference], Telemetry],
                  t_end_s: float = 20.0, start_m: tuple[float, float, float] = (0.0, 0.5, 0.0),
                  ) -> list[ExecutorOutput]:
    """Fly with the telemetry a function of the time and the last reference."""
    ex = MissionExecutor(m, start_m, 0.0)
    outs: list[ExecutorOutput] = []
    ref: Reference | None = None
    for k in range(round(t_end_s / DT_S) + 1):
        t = k * DT_S
        out = ex.update(t, telemetry(t, ref) if ref is not None else None)
        outs.append(out)
        ref = out.reference
        if out.done:
            break
    return outs


def _fly_offset(m: Mission, offset_of_t: Callable[[float], float]) -> list[ExecutorOutput]:
    """Fly with the estimate ``offset_of_t(t)`` metres off the reference in y (a vehicle that
    lags, or an estimate that swings)."""
    def telemetry(t: float, ref: Reference) -> Telemetry:
        pos = np.asarray(ref.pos_m, dtype=float) + np.array([0.0, offset_of_t(t), 0.0])
        return Telemetry(t_s=t, pos_m=tuple(pos), vel_mps=tuple(ref.vel_mps),
                         rpy_rad=(0.0, 0.0, 0.0), front_range_m=None, acc_g=None,
                         battery_v=4.0)
    return _fly_scripted(m, telemetry)


def _approach_done_s(outs: list[ExecutorOutput]) -> tuple[float, float]:
    """(when the approach's reference arrived, when the step completed)."""
    arrived = next(k for k, o in enumerate(outs) if o.step_name == "approach"
                   and np.allclose(o.reference.pos_m, (0.6, 0.5, 1.5), atol=1e-6))
    done = next(k for k, o in enumerate(outs)
                if any(e.event == "complete" and e.step_name == "approach" for e in o.events))
    return arrived * DT_S, done * DT_S


def test_an_approach_waits_for_the_vehicle_not_just_the_reference():
    """A waypoint is reached when the vehicle is within ``ARRIVE_TOL_M`` of it: an estimate
    8 cm off for 1 s after the reference arrived holds the step at the target until then."""
    app = step("approach", target_m=(0.6, 0.5, 1.5), speed_mps=0.3, timeout_s=12.0)
    outs = _fly_offset(mission(TAKEOFF, app, LAND), lambda t: 0.0)
    arrived, done = _approach_done_s(outs)
    assert done == pytest.approx(arrived, abs=5 * DT_S)
    late = arrived + 1.0
    outs = _fly_offset(mission(TAKEOFF, app, LAND), lambda t: 0.08 if t < late else 0.0)
    assert _approach_done_s(outs) == pytest.approx((arrived, late), abs=5 * DT_S)
    # an estimate that never comes within the tolerance: the step ends ARRIVE_MAX_S later
    outs = _fly_offset(mission(TAKEOFF, app, LAND), lambda t: 0.08)
    arrived, done = _approach_done_s(outs)
    assert done == pytest.approx(arrived + ARRIVE_MAX_S, abs=5 * DT_S)
    # and one within it ends with the reference
    outs = _fly_offset(mission(TAKEOFF, app, LAND), lambda t: 0.04)
    arrived, done = _approach_done_s(outs)
    assert done == pytest.approx(arrived, abs=5 * DT_S)


def test_the_land_step_takes_its_duration_and_a_failure_landing_its_speed():
    _, outs = fly(mission(TAKEOFF, LAND))
    land = [e.t_s for o in outs for e in o.events if e.step_name == "land"
            and e.event in ("start", "complete")]
    assert land[1] - land[0] == pytest.approx(2.0, abs=DT_S)
    _, outs = _timeout_flight("land")
    i = _timeout_tick(outs)
    assert max(abs(o.reference.vel_mps[2]) for o in outs[i:]) <= 0.3 + 1e-9


def test_a_timeout_mid_move_holds_by_stopping_smoothly():
    app = step("approach", target_m=(0.8, 0.5, 1.5), speed_mps=0.3, timeout_s=1.0,
               on_failure="hold")
    _, outs = fly(mission(TAKEOFF, app, LAND), t_end_s=8.0)
    i = _timeout_tick(outs)
    assert np.linalg.norm(outs[i].reference.vel_mps) > 0.1  # moving when it timed out
    assert np.linalg.norm(outs[-1].reference.vel_mps) < 1e-9
    assert outs[-1].reference.pos_m[0] < 0.8 and not outs[-1].done
    assert_continuous(outs)


def test_a_contact_guard_ends_the_perch_at_first_touch():
    perch = step("perch", theta_d_rad=1.0, ramp_s=0.4, hold_s=1.0, until=Guard(contact=True))
    _, outs = fly(mission(TAKEOFF, APPROACH, perch, RELEASE, LAND))
    evs = events(outs, ("contact", "guard", "complete"))
    assert evs[2:5] == [("perch", "contact"), ("perch", "guard"), ("perch", "complete")]
    assert "perched" not in [e for _, e in events(outs)]
    assert outs[-1].done and not outs[-1].failed
    assert_continuous(outs)


def test_the_perch_closes_in_level_and_slowly_and_pitches_only_after_the_touch(full_flight):
    _, outs = full_flight
    perch = [o for o in outs if o.step_name == "perch"]
    touch_i = next(i for i, o in enumerate(perch) if any(e.event == "touch" for e in o.events))
    close_in = perch[:touch_i]
    assert close_in and all(o.reference.phase == "free" for o in close_in)
    assert all(o.sample.theta_rad == 0.0 for o in close_in)  # level until the touch
    # the closing speed is bounded (≲ 0.3 m/s at contact)
    assert max(o.reference.vel_mps[0] for o in close_in) <= 2.0 * CLOSE_IN_SPEED_MPS + 1e-9
    # the touch was judged on a front reading at the level bumper reach (+ tolerance)
    touch = next(e for e in perch[touch_i].events if e.event == "touch")
    assert touch.detail.startswith("range")
    x = perch[touch_i].reference.pos_m[0]
    assert WALL_X_M - x <= TOUCH_REACH_M + TOUCH_TOLERANCE_M + 1e-6
    # the pitch-up starts at the touch and θ_d ramps over the step's ramp time
    th = [o.sample.theta_rad for o in perch[touch_i:]]
    t_up = next(i for i, v in enumerate(th) if v >= 1.0 - 1e-6) * DT_S
    assert t_up >= PERCH.ramp_s - DT_S


def _at_the_wall(t: float, ref: Reference | None, stop_x: float, theta: float,
                 noise_y: float) -> Telemetry | None:
    """A kinematic vehicle on the reference that stops at ``stop_x`` (the wall) and reads
    acc.x < 0 there, pitched ``theta``, its y estimate off by ``noise_y``; None before the
    first reference."""
    if ref is None:
        return None
    x = min(float(ref.pos_m[0]), stop_x)
    pos = (x, float(ref.pos_m[1]) + noise_y, float(ref.pos_m[2]))
    at_wall = x >= stop_x - 1e-9 and ref.vel_mps[0] > 0.0
    return Telemetry(t_s=t, pos_m=pos, vel_mps=(0.0, 0.0, 0.0) if at_wall else
                     tuple(ref.vel_mps), rpy_rad=(0.0, theta, 0.0),
                     front_range_m=ray_cast(t, np.array(pos), theta),
                     acc_g=(-0.05 if at_wall else 0.0, 0.0, 1.0), battery_v=4.0)


def test_the_rate_entry_touches_on_the_accelerometer_and_names_the_wall_stages():
    # kinematic vehicle that stops at the wall (CoM 0.056 m off it) and reads acc.x < 0 there
    # (one attempt: the kinematic perch ends wherever the reference put it)
    ex = MissionExecutor(FULL, (0.0, 0.5, 0.0), 0.0,
                         ExecutorConfig(retry=RetryConfig(attempts=1)))
    stop_x = WALL_X_M - 0.056
    ref = None
    theta = 0.0
    outs = []
    for k in range(4000):
        t = k * DT_S
        noise_y = 0.03 if k % 2 else -0.03  # one estimate sample is ±3 cm of flow noise
        tel = _at_the_wall(t, ref, stop_x, theta, noise_y)
        out = ex.update(t, tel)
        outs.append(out)
        ref = out.reference
        if ref.stage == "contact-hold":
            theta = min(1.0, theta + 0.02)
        elif ref.stage == "contact-pitch":
            theta = min(1.0, theta + 0.01)
        elif ref.stage in ("wall-leave", "wall-settle") or ref.phase == "free":
            theta = max(0.0, theta - 0.05)
        if out.done:
            break
    touch = [e for o in outs for e in o.events if e.event == "touch"]
    assert touch and touch[0].detail.startswith("acc.x")
    stages = [o.reference.stage for o in outs]
    first = {s: stages.index(s)
             for s in ("contact-pitch", "contact-hold", "wall-leave", "wall-settle")}
    assert first["contact-pitch"] < first["contact-hold"] < first["wall-leave"] \
        < first["wall-settle"]
    settle = [o for o in outs if o.reference.stage == "wall-settle"]
    assert len(settle) * DT_S == pytest.approx(LEAVE_SETTLE_S, abs=0.03)
    assert {o.reference.phase for o in settle} == {"perch"}
    assert max(abs(o.reference.theta_d_rad) for o in settle) < 1e-6
    assert ex.touch_y_m == pytest.approx(0.5, abs=0.002)  # the mean, not the last sample
    assert all(o.reference.stage in ("", "close-in", "back-off") for o in outs
               if o.reference.phase == "free")
    backing = [k for k, o in enumerate(outs) if o.reference.stage == "back-off"]
    assert backing and min(backing) > first["wall-settle"]  # the release's, after the wall
    close_in = [k for k, o in enumerate(outs) if o.reference.stage == "close-in"]
    assert close_in and max(close_in) < first["contact-pitch"]  # free flight before the touch
    # planned from the pivot model: the CoM's rise to 1 rad plus the tip's slide
    drop = touch_drop_m(1.0, PerchConfig().touch_offset_m)
    assert drop == pytest.approx(com_rise_m(0.0, 1.0) + PerchConfig().touch_offset_m)
    assert 0.03 < drop < 0.1
    assert ex.touch_z_m == pytest.approx(1.5 - drop, abs=0.01)
    assert outs[-1].done and not outs[-1].failed


def _fly_rate_entry(y_offset: Callable[[float], float], config: ExecutorConfig | None = None,
                    t_end_s: float = 40.0, until_touch: bool = True, plan: Mission = FULL_LONG,
                    acc_at_wall_g: float = -0.05, sticks: bool = False,
                    acc_off_wall_g: float = 0.0,
                    ) -> tuple[MissionExecutor, list[ExecutorOutput]]:
    """The rate entry against a kinematic vehicle that stops at the wall, reads acc.x =
    ``acc_at_wall_g`` there and never pitches; the estimate's y is the reference's plus
    ``y_offset(t)``. It stops at the first touch (``until_touch``), else when the mission is
    done. ``sticks``: once at the wall it stays pressed there, wherever the reference goes
    (an x loop wound up against the wall holds it there). ``acc_off_wall_g``: acc.x away
    from the wall (a gust, noise)."""
    ex = MissionExecutor(plan, (0.0, 0.5, 0.0), 0.0, config)
    stop_x = WALL_X_M - 0.056
    ref = None
    outs = []
    stuck = False
    for k in range(round(t_end_s / DT_S)):
        t = k * DT_S
        tel = None
        if ref is not None:
            x = min(float(ref.pos_m[0]), stop_x)
            stuck = sticks and (stuck or x >= stop_x - 1e-9)
            x = stop_x if stuck else x
            pos = (x, float(ref.pos_m[1]) + y_offset(t), float(ref.pos_m[2]))
            at_wall = x >= stop_x - 1e-9 and ref.vel_mps[0] > 0.0
            tel = Telemetry(t_s=t, pos_m=pos, vel_mps=(0.0, 0.0, 0.0) if at_wall else
                            tuple(ref.vel_mps), rpy_rad=(0.0, 0.0, 0.0),
                            front_range_m=ray_cast(t, np.array(pos), 0.0),
                            acc_g=(acc_at_wall_g if at_wall else acc_off_wall_g, 0.0, 1.0),
                            battery_v=4.0)
        out = ex.update(t, tel)
        outs.append(out)
        ref = out.reference
        if out.done or (until_touch and any(e.event == "touch" for e in out.events)):
            break
    return ex, outs



def test_resting_against_the_wall_is_a_touch_even_without_an_impact():
    """A vehicle already on the wall when it closes in gives the accelerometer no impact:
    the front range at the level reach for ``TOUCH_PRESS_S`` is the touch then, instead of
    the reference running on to the geofence while the vehicle presses into the wall."""
    _, outs = _fly_rate_entry(lambda t: 0.0, acc_at_wall_g=0.0)
    touch = next(e for o in outs for e in o.events if e.event == "touch")
    assert "at the reach for 0.30 s" in touch.detail
    reach_x = WALL_X_M - TOUCH_REACH_M - TOUCH_TOLERANCE_M
    at_reach = next(k for k, o in enumerate(outs) if o.step_name == "perch"
                    and o.reference.pos_m[0] >= reach_x)
    assert touch.t_s - at_reach * DT_S == pytest.approx(TOUCH_PRESS_S, abs=2 * DT_S)


def test_a_failed_perch_attempt_stays_on_the_wall_climbs_and_pitches_up_again():
    """``retry.attempts`` > 1 (the default, 3): a pitch-up that has not perched ``attempt_s``
    after the touch pitches back to a light press on the wall, settles, climbs along it to
    the pivot's CoM rise from the press to θ_d below the perch height and pitches up again
    from there, without free flight (the x estimate after the wall is dead reckoning; the
    wall is not)."""
    cfg = ExecutorConfig(retry=RetryConfig(attempt_s=1.0))
    assert cfg.retry.attempts == 3
    ex, outs = _fly_rate_entry(lambda t: 0.0, cfg, t_end_s=60.0, until_touch=False)
    events_ = [e for o in outs for e in o.events]
    touches = [e for e in events_ if e.event == "touch"]
    retries = [e for e in events_ if e.event == "retry"]
    assert len(touches) == 3 and len(retries) == 2
    assert all(e.detail.startswith("still on the wall after the retry's climb") for e in
               touches[1:])
    k_touch = next(k for k, o in enumerate(outs) if any(e.event == "touch" for e in o.events))
    k_end = next(k for k, o in enumerate(outs) if any(e.event == "timeout" for e in o.events))
    after = outs[k_touch:k_end]
    assert {o.reference.phase for o in after} == {"perch"}  # it never left the wall
    stages = [o.reference.stage for o in after]
    assert "close-in" not in stages
    k_retry = next(k for k, o in enumerate(after) if any(e.event == "retry" for e in o.events))
    seq = [st for k, st in enumerate(stages[k_retry:]) if k == 0 or st != stages[k_retry + k - 1]]
    assert seq[:4] == ["wall-leave", "wall-settle", "wall-climb", "contact-pitch"]
    climb = [o for o in after if o.reference.stage == "wall-climb"]
    assert all(o.reference.theta_d_rad == pytest.approx(WALL_PRESS_RAD, abs=1e-3)
               for o in climb[-10:])
    # the climb ends at the quiet-press touch height below the perch's 1.5 m
    assert float(climb[-1].reference.pos_m[2]) == pytest.approx(
        1.5 - com_rise_m(WALL_PRESS_RAD, 1.0), abs=0.005)
    assert ex.perch_attempt == 3
    assert outs[-1].failed  # the vehicle never pitches: the step's timeout


def _align_events(outs: list[ExecutorOutput]) -> list[tuple[float, str]]:
    return [(e.t_s, e.detail) for o in outs for e in o.events if e.event == "align"]


def test_the_close_in_pauses_off_the_wall_until_the_estimated_y_settles():
    release_s: list[float] = []

    def offset(t: float) -> float:  # 5 cm off until 1.5 s into the pause, then on target
        return 0.05 if not release_s or t < release_s[0] + 1.5 else 0.0

    # find when the pause starts with a first flight, then release y 1.5 s after it
    _, outs = _fly_rate_entry(lambda t: 0.05)
    (t_pause, _), *_ = _align_events(outs)
    release_s.append(t_pause)
    _, outs = _fly_rate_entry(offset)
    events_ = _align_events(outs)
    assert events_[0][0] == pytest.approx(t_pause)
    assert "pausing at range" in events_[0][1]
    r = float(events_[0][1].split("range ")[1].split(" m")[0])
    assert ALIGN_RANGE_M - 0.01 <= r <= ALIGN_RANGE_M
    t_go, detail = events_[1]
    assert "y settled" in detail
    # settled once the window's mean is within align_tol_m: the 5 cm samples must have
    # left all but 1/5 of the 0.3 s window
    assert t_pause + 1.5 + 0.2 <= t_go <= t_pause + 1.5 + 0.4
    touch = next(e.t_s for o in outs for e in o.events if e.event == "touch")
    assert touch > t_go
    paused = [o for k, o in enumerate(outs) if t_pause + 0.5 < k * DT_S < t_go]
    assert paused and all(o.activity == "close-in align" for o in paused)
    assert max(abs(float(o.reference.vel_mps[0])) for o in paused) < 0.02  # holding the range


def test_the_close_in_pause_gives_up_after_the_longest_pause():
    _, outs = _fly_rate_entry(lambda t: 0.05)
    (t_pause, _), (t_go, detail) = _align_events(outs)[:2]
    assert "not settled" in detail
    assert t_go - t_pause == pytest.approx(ALIGN_MAX_S, abs=DT_S)
    assert any(e.event == "touch" for o in outs for e in o.events)


def test_an_acc_dip_off_the_wall_is_no_touch():
    """A gust or accelerometer noise reads like the wall pushing back; a pitch-up started on
    it, centimetres off the wall, falls. The acc evidence counts only with the horizontal front
    range within ``TOUCH_ACC_MARGIN_M`` of the level reach: with acc.x at −0.05 g all the way
    in, the touch still comes at the wall."""
    _, outs = _fly_rate_entry(lambda t: 0.0, acc_off_wall_g=-0.05)
    touch = next(e for o in outs for e in o.events if e.event == "touch")
    r = float(touch.detail.split("range ")[1].split(" m")[0])
    assert r <= TOUCH_REACH_M + TOUCH_ACC_MARGIN_M + 1e-9
    assert r > TOUCH_REACH_M - 0.01  # not a touch judged at the wall only by the press rule


def _paused_s(events_: list[tuple[float, str]]) -> float:
    """The pauses' lengths added up, from the ``closing in (…, after X s)`` events."""
    return sum(float(d.split("after ")[1].split(" s")[0]) for _, d in events_
               if d.startswith("closing in"))


def test_a_touch_off_in_y_is_turned_down_within_the_pause_budget():
    """The estimate's y settles in the pause, then swings 20 cm off once the closing is too
    near the wall to go back: the touch is turned down (back to the pause), one verdict per
    contact, while the pauses together are within ``ALIGN_BUDGET_S``; then, y still off, it
    touches for good and pitches up, with the touch's y the estimate's mean."""
    _, outs = _fly_rate_entry(lambda t: 0.0)
    t_close = next(t for t, d in _align_events(outs) if d.startswith("closing in"))
    t_touch = next(e.t_s for o in outs for e in o.events if e.event == "touch")
    t_near = t_touch - 0.2  # nearer than ALIGN_ABORT_RANGE_M: no going back while closing
    assert t_near > t_close

    def offset(t: float) -> float:
        return 0.2 if t >= t_near else 0.0

    ex, outs = _fly_rate_entry(offset)
    events_ = _align_events(outs)
    turned = [d for _, d in events_ if d.startswith("touched")]
    again = [d for _, d in events_ if d.startswith("pausing again")]
    assert turned and "back to the pause" in turned[0]
    assert len(turned) + len(again) >= 2
    assert _paused_s(events_) <= ALIGN_BUDGET_S + 0.02
    touch = [e for o in outs for e in o.events if e.event == "touch"]
    assert len(touch) == 1
    assert ex.touch_y_m is not None and ex.touch_y_m > 0.5 + 0.02  # off, but no pause left


def test_a_y_off_while_closing_goes_back_to_the_pause_within_the_budget():
    """Closing after the pause, the touch's y (the window's mean) off by more than
    ``ALIGN_ABORT_M`` farther than ``ALIGN_ABORT_RANGE_M`` from the wall sends the vehicle back
    to the pause while the pauses together are within ``ALIGN_BUDGET_S``; then it touches
    wherever y is."""
    _, outs = _fly_rate_entry(lambda t: 0.0)
    t_close = next(t for t, d in _align_events(outs) if d.startswith("closing in"))
    _, outs = _fly_rate_entry(lambda t: 0.15 if t >= t_close else 0.0)
    events_ = _align_events(outs)
    kinds = [d.split(" ")[0] + (" again" if "again" in d else "") for _, d in events_]
    returns = (len(kinds) - 2) // 2
    assert returns >= 2
    assert kinds == ["pausing", "closing"] + ["pausing again", "closing"] * returns
    assert _paused_s(events_) <= ALIGN_BUDGET_S + 0.02
    assert _paused_s(events_) > ALIGN_BUDGET_S - ALIGN_MAX_S  # it was the budget that ended them
    touch = [e for o in outs for e in o.events if e.event == "touch"]
    assert len(touch) == 1


def test_a_touch_on_target_in_y_pitches_at_once():
    _, outs = _fly_rate_entry(lambda t: 0.01)
    assert [d.split(" ")[0] for _, d in _align_events(outs)] == ["pausing", "closing"]
    assert any(e.event == "touch" for o in outs for e in o.events)


def _fly_landing(z_bias_m: float) -> list[ExecutorOutput]:
    """Take off and land a kinematic vehicle whose height estimate is the reference's plus
    ``z_bias_m``, floored at 0 (on the floor the ranger reads the floor)."""
    def telemetry(t: float, ref: Reference) -> Telemetry:
        z = max(0.0, float(ref.pos_m[2]) + z_bias_m)
        vz = 0.0 if z == 0.0 else float(ref.vel_mps[2])
        return Telemetry(t_s=t, pos_m=(0.0, 0.0, z), vel_mps=(0.0, 0.0, vz),
                         rpy_rad=(0.0, 0.0, 0.0), battery_v=4.0)
    return _fly_scripted(mission(TAKEOFF, LAND), telemetry, start_m=(0.0, 0.0, 0.0))


def test_a_landing_that_meets_the_floor_early_ends_there():
    """The estimate reads 20 cm below the reference: on the floor while the reference is still
    descending; the landing ends at the touchdown (and the flight stops the motors) instead
    of holding thrust near the weight on the floor until the reference gets there."""
    outs = _fly_landing(-0.20)
    down = [(k, e) for k, o in enumerate(outs) for e in o.events if e.event == "touchdown"]
    assert len(down) == 1
    k, _ = down[0]
    assert outs[-1].done and not outs[-1].failed and k == len(outs) - 1
    assert float(outs[k].reference.pos_m[2]) > 0.01  # the reference was still coming down
    land_start = next(e.t_s for o in outs for e in o.events
                      if e.event == "start" and e.step_name == "land")
    assert outs[k].events[0].t_s - land_start < 2.0 - DT_S  # before its 2 s descent ended


def test_a_landing_that_never_reads_the_floor_ends_with_its_reference():
    outs = _fly_landing(+0.10)
    assert not any(e.event == "touchdown" for o in outs for e in o.events)
    assert outs[-1].done and outs[-1].reference.pos_m[2] == pytest.approx(0.0, abs=1e-9)


# -- the sub-state machines ------------------------------------------------------------------

@pytest.mark.parametrize("enum, table", [
    (Mode, MODE_TRANSITIONS), (ApproachState, APPROACH_TRANSITIONS),
    (PerchState, PERCH_TRANSITIONS), (AlignState, ALIGN_TRANSITIONS),
    (Stage, WALL_STAGE_TRANSITIONS),
])
def test_every_state_has_a_row_in_its_transition_table(enum, table):
    assert set(table) == set(enum)
    assert all(set(targets) <= set(enum) for targets in table.values())


def test_an_illegal_transition_raises():
    perch = StateMachine("perch", PerchState.CLOSE_IN, PERCH_TRANSITIONS)
    with pytest.raises(IllegalTransition, match=r"close-in.*retry"):
        perch.to(PerchState.RETRY)  # a retry needs a touch first
    perch.to(PerchState.PITCH)
    perch.to(PerchState.RETRY)
    assert perch.state is PerchState.RETRY
    done = StateMachine("executor", Mode.FINISHED, MODE_TRANSITIONS)
    for mode in Mode:
        with pytest.raises(IllegalTransition):
            done.to(mode)


def test_a_finished_mission_ignores_the_commands():
    ex, outs = fly(mission(TAKEOFF, LAND))
    assert outs[-1].done and ex.mode is Mode.FINISHED
    t = len(outs) * DT_S
    assert ex.hold(t) == [] and ex.resume(t) == [] and ex.land(t, "operator") == []
    assert ex.mode is Mode.FINISHED


def test_a_hold_stops_the_step_and_a_resume_starts_it_again():
    ex = MissionExecutor(mission(TAKEOFF, HOVER, LAND), (0.0, 0.5, 0.0), 0.0)
    outs = [ex.update(k * DT_S, None) for k in range(100)]
    assert outs[-1].step_name == "takeoff"
    evs = ex.hold(1.0)
    assert [e.event for e in evs] == ["hold"] and ex.mode is Mode.HELD
    assert ex.hold(1.1) == []  # already held
    held = [ex.update(1.0 + k * DT_S, None) for k in range(1, 300)]
    assert all(o.activity == "held" and not o.done for o in held)
    assert np.linalg.norm(held[-1].reference.vel_mps) < 1e-9
    evs = ex.resume(4.0)
    assert [(e.event, e.detail) for e in evs] == [("resume", ""), ("start", "takeoff")]
    assert ex.mode is Mode.STEPS
    evs = ex.land(4.5, "operator", fail=False)
    assert [(e.event, e.detail) for e in evs] == [("land", "operator")]
    assert ex.mode is Mode.LANDING
    outs = [ex.update(4.5 + k * DT_S, None) for k in range(1, 1500)]
    assert outs[-1].done and not outs[-1].failed


@pytest.mark.parametrize("seed", range(6))
def test_commands_at_any_moment_keep_every_state_machine_legal(seed):
    """Holds, resumes and landings at random moments of a perch with retries (the vehicle
    never perches: attempts fail after 1 s): no state machine is asked for an illegal
    transition, and the reference stays continuous."""
    import random

    rng = random.Random(seed)
    cfg = ExecutorConfig(retry=RetryConfig(attempt_s=1.0))
    ex = MissionExecutor(FULL_LONG, (0.0, 0.5, 0.0), 0.0, cfg)
    stop_x = WALL_X_M - 0.056
    commands = sorted(rng.uniform(5.0, 40.0) for _ in range(rng.randint(2, 6)))
    ref: Reference | None = None
    theta = 0.0
    outs: list[ExecutorOutput] = []
    for k in range(round(60.0 / DT_S)):
        t = k * DT_S
        while commands and t >= commands[0]:
            commands.pop(0)
            kind = rng.choice(["hold", "resume", "resume", "abort", "land"])
            if kind == "hold":
                ex.hold(t)
            elif kind == "resume":
                ex.resume(t)
            else:
                ex.land(t, "test", fail=kind == "abort")
        tel = _at_the_wall(t, ref, stop_x, theta, rng.uniform(-0.02, 0.02)) if ref else None
        out = ex.update(t, tel)
        outs.append(out)
        ref = out.reference
        if ref.stage.rate_mode:
            theta = min(1.0, theta + 0.02)
        elif ref.stage.angle_on_wall or ref.phase == "free":
            theta = max(0.0, theta - 0.05)
        if out.done:
            break
    assert_continuous(outs)
