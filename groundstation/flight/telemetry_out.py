"""What leaves the flight besides setpoints: the recording's payloads and the published status.

:class:`FlightRecording` turns one tick (the state, the reference, the setpoint sent, the
controller's internals, the simulator's ground truth, the link statistics) and the loop's
timing into the MCAP topics of docs/recording.md; the :class:`Recorder` queues them for its
own thread and is never waited on. In rate mode a setpoint's ``roll_deg``/``pitch_deg`` carry
deg/s (``rate_mode`` says so).

:class:`StatusPublisher` fills :class:`FlightStatus` every tick and hands it to the sink (the
flight process's shared memory, docs/architecture.md); a failing sink never stops a flight.
"""

from __future__ import annotations

import logging
import math
from collections import deque
from collections.abc import Callable, Sequence
from operator import attrgetter
from typing import Any, NamedTuple

import numpy as np

from controllers import Controller
from groundstation.flight.clock import ClockTimeBase
from groundstation.flight.safety import Setpoint
from groundstation.flight.state import Measured, measure
from groundstation.flight.status import FlightState, FlightStatus
from groundstation.flight.telemetry_store import TelemetryStore
from groundstation.geometry import quaternion_xyzw_from_euler
from groundstation.link.log_plan import LogPlan
from groundstation.mission.executor import EventKind, ExecutorOutput
from groundstation.recording import Recorder
from groundstation.recording import scene as scenes
from groundstation.recording.foxglove_messages import BODY, WORLD

log = logging.getLogger("groundstation.flight")

LINK_STATS_PERIOD_S = 1.0
"""Mission time between ``/link/quality`` records (cflib updates them about that often)."""
SCENE_PERIOD_S = 1.0
"""Mission time between repeats of ``/scene`` (Foxglove shows the last scene before the
playback position, so a seek or a clip keeps the wall); it is rebuilt when the step changes."""
STATUS_EVERY = 10
"""Ticks between refreshes of the published status (10 Hz at 100 Hz): a person reads numbers
no faster, and the console reads the status at 15 Hz. A change of the flight's state, step,
message or failsafe is published on the tick it happens. Nothing else reads the status: the
e-stop and the commands travel their own ways (``groundstation.flight.process_event``,
the command queue)."""
LATENESS_STATS_EVERY = 20
"""Ticks between refreshes of the published lateness percentiles (a fifth of a second at
100 Hz; a multiple of :data:`STATUS_EVERY`: sorting the window at every refresh would cost
more than the UI can show)."""
LATENESS_WINDOW = 100
"""Ticks the published lateness percentiles are taken over (the last second at 100 Hz)."""
LATENESS_QUANTILE = 0.99
"""The published lateness percentile."""


class TickTiming(NamedTuple):
    """One tick's timing (clock nanoseconds; ``telemetry_age_ms`` inf without a sample).

    A named tuple, not a frozen dataclass: one is made every tick, and a tuple costs a
    quarter as much to build; it is as immutable, and read by name the same way."""

    tick: int
    scheduled_ns: int
    start_ns: int
    compute_ns: int
    send_ns: int
    telemetry_age_ms: float
    overrun: bool


class FlightRecording:
    """The flight's side of the :class:`Recorder` (None: not recording, every call a no-op)."""

    def __init__(self, controller_kind: str) -> None:
        self.recorder: Recorder | None = None
        self.controller_kind = controller_kind
        self._last_link_record_s = -1e9
        self._mission: Any = None
        self._scene_start: tuple[float, float, float] | None = None
        self._scene_step = -2
        self._scene_bytes = b""
        self._last_scene_s = -1e9

    def start_recorder(self, rec: Recorder, plan: LogPlan, store: TelemetryStore,
                       params: dict[str, Any], cf: Any, mission: Any = None) -> str:
        """Start ``rec`` and record into it from now on: the log plan (its content topics,
        :mod:`~groundstation.recording.topics`), the telemetry (the store's listener), the
        parameters' values, the Crazyflie's console text line by line on ``/cf/console``, and
        ``mission``'s scene on ``/scene`` (a ``groundstation.mission.model.Mission``; None:
        no scene). Returns the ``.part`` path being written."""
        self.recorder = rec
        self._mission = mission
        rec.start()
        rec.add_log_plan([(b.name, b.period_ms, b.record_variables()) for b in plan.blocks])
        store.add_listener(self.sample)
        rec.param_snapshot(params)
        cf.console.receivedChar.add_callback(self.console)
        if mission is not None:
            self._scene(None, -1, rec.timebase.now_ns())
        return str(rec.part_path)

    def firmware(self, info: Any) -> None:
        """The firmware the preflight read (a ``groundstation.link.firmware.FirmwareInfo``) as
        the metadata ``firmware``: its release, platform and CRTP protocol as text."""
        if self.recorder is not None and info is not None:
            self.recorder.add_metadata("firmware", firmware_metadata(info))

    def _scene(self, t_s: float | None, step_index: int, now: int) -> None:
        """Write ``/scene``: rebuilt when the step or the known start changed, else the last
        one again (at most every :data:`SCENE_PERIOD_S` of mission time)."""
        rec = self.recorder
        if rec is None or self._mission is None:
            return
        if step_index != self._scene_step or not self._scene_bytes:
            self._scene_step = step_index
            spec = scenes.scene_spec(self._mission, self._scene_start, _wall_x_m(rec,
                                                                                 self._mission))
            self._scene_bytes = scenes.encode_scene(spec, now, step_index)
        elif t_s is not None and t_s - self._last_scene_s < SCENE_PERIOD_S:
            return
        if t_s is not None:
            self._last_scene_s = t_s
        rec.record_encoded("/scene", self._scene_bytes, now)

    def record(self, topic: str, payload: dict[str, Any]) -> None:
        if self.recorder is not None:
            self.recorder.record(topic, payload)

    def event(self, payload: dict[str, Any]) -> None:
        """A ``/mission/event``."""
        self.record("/mission/event", payload)

    def log(self, level: str, message: str) -> None:
        if self.recorder is not None:
            self.recorder.log("/log", level, message)

    def critical(self) -> None:
        if self.recorder is not None:
            self.recorder.critical()

    def setpoint(self, sp: Setpoint, kind_source: str) -> None:
        """A setpoint that went out outside a tick (the unlock, the stop tail)."""
        kind = "stop" if kind_source == "stop" else "rpyt"
        self.record("/cf/setpoint", setpoint_payload(sp, kind_source, kind))

    def sample(self, block: str, cf_ms: int, rx_ns: int, values: Any) -> None:
        """The telemetry store's listener (cflib's thread): a queue append, stamped at
        arrival."""
        rec = self.recorder
        if rec is not None:
            tb = rec.timebase
            at = tb.log_ns(rx_ns) if isinstance(tb, ClockTimeBase) else None
            rec.record_log_block(block, cf_ms, values, at)  # a fresh dict per sample

    def console(self, text: str) -> None:
        """cflib's incoming thread: hand the text to the recorder's queue, nothing more."""
        rec = self.recorder
        if rec is not None:
            rec.console_text(text)

    def shadow(self, sp: Setpoint, internals: dict[str, Any]) -> None:
        self.record("/shadow/setpoint", setpoint_payload(sp, "shadow"))
        self.record("/shadow/state", internals)

    def timing(self, t: TickTiming, overruns: int) -> None:
        """A ``/loop/timing``: the record (immutable) queued, its payload made when written."""
        rec = self.recorder
        if rec is not None:
            rec.record_rows(rec.timebase.now_ns(), _timing_messages, (t, overruns))

    def tick(self, t_s: float, m: Measured, out: ExecutorOutput, sp: Setpoint, sent: bool,
             controller: Controller, truth: Any,
             link_stats: dict[str, float]) -> None:
        """One tick's records, stamped with one instant and queued as one tuple of the tick's
        values (:func:`tick_messages` makes the payloads from it on the recorder's thread,
        when they are written); ``truth`` is this tick's ground truth from the simulator
        (None on hardware)."""
        rec = self.recorder
        if rec is None:
            return
        now = rec.timebase.now_ns()
        ref = out.reference
        pose = None
        if m.finite and m.complete:
            pose = (m.rpy_rad.tolist(), m.pos_m.tolist())
            if self._scene_start is None and self._mission is not None:
                self._scene_start = tuple(pose[1])  # type: ignore[assignment]
                self._scene_step = -2  # rebuild: the take-off point is known now
        link = None
        if t_s - self._last_link_record_s >= LINK_STATS_PERIOD_S:
            self._last_link_record_s = t_s
            link = {k: float(v) for k, v in link_stats.items()}
            link["connected"] = bool(link_stats.get("connected", 1.0))
        rec.record_rows(now, tick_messages, (
            now, self.controller_kind, _SETPOINT(sp) if sent else None,
            ref.phase, float(ref.theta_d_rad), float(ref.yaw_rad), ref.pos_m.tolist(),
            ref.vel_mps.tolist(), ref.acc_mps2.tolist(), out.step_name, out.activity,
            0.0 if out.sample is None else float(out.sample.theta_rate_radps),
            controller.internals(),
            pose, None if truth is None else _TRUTH(truth), link))
        if self._mission is not None:
            self._scene(t_s, out.step_index, now)


def tick_messages(values: tuple) -> list[tuple[str, dict[str, Any]]]:
    """A tick's ``(topic, payload)`` pairs from the values :meth:`FlightRecording.tick`
    queued: ``/cf/setpoint`` (if one was sent), ``/reference``, ``/controller/state``,
    ``/cf/setpoint_pose``, ``/cf/pose`` and ``/tf`` (with a measured pose), ``/sim/truth`` and
    ``/sim/truth_pose`` (on ``sim://``), ``/link/quality`` (every
    :data:`LINK_STATS_PERIOD_S`). Records of one tick share their time, and the pose and the
    transform their position and orientation (encoded at once, never changed)."""
    (now, source, sp, phase, theta_d, yaw_d, (rx, ry, rz), (vx, vy, vz), (ax, ay, az), step,
     activity, theta_dot, internals, pose, truth, link) = values
    sec, nsec = divmod(now, 1_000_000_000)
    stamp = {"sec": sec, "nsec": nsec}
    qx, qy, qz, qw = quaternion_xyzw_from_euler(0.0, theta_d, yaw_d)
    out: list[tuple[str, dict[str, Any]]] = []
    if sp is not None:
        out.append(("/cf/setpoint", _setpoint_dict(sp, source, "rpyt")))
    out.append(("/reference", {
        "phase": phase, "theta_d_rad": theta_d, "r": {"x": rx, "y": ry, "z": rz, "yaw": yaw_d},
        "r_dot": {"x": vx, "y": vy, "z": vz}, "r_ddot": {"x": ax, "y": ay, "z": az},
        "step": step, "activity": activity, "theta_dot_rad": theta_dot}))
    out.append(("/controller/state", internals))
    out.append(("/cf/setpoint_pose", {
        "timestamp": stamp, "frame_id": WORLD,
        "pose": {"position": {"x": rx, "y": ry, "z": rz},
                 "orientation": {"x": qx, "y": qy, "z": qz, "w": qw}}}))
    if pose is not None:
        (roll, pitch, yaw), (x, y, z) = pose
        qx, qy, qz, qw = quaternion_xyzw_from_euler(roll, pitch, yaw)
        position = {"x": x, "y": y, "z": z}
        orientation = {"x": qx, "y": qy, "z": qz, "w": qw}
        out.append(("/cf/pose", {"timestamp": stamp, "frame_id": WORLD,
                                 "pose": {"position": position, "orientation": orientation}}))
        out.append(("/tf", {"timestamp": stamp, "parent_frame_id": WORLD,
                            "child_frame_id": BODY, "translation": position,
                            "rotation": orientation}))
    if truth is not None:
        out.append(("/sim/truth", _truth_dict(truth)))
        out.append(("/sim/truth_pose", {
            "timestamp": stamp, "frame_id": WORLD,
            "pose": {"position": {"x": truth[0], "y": truth[1], "z": truth[2]},
                     "orientation": {"x": truth[15], "y": truth[16], "z": truth[17],
                                     "w": truth[18]}}}))
    if link is not None:
        out.append(("/link/quality", link))
    return out


def _timing_messages(values: tuple) -> list[tuple[str, dict[str, Any]]]:
    t, overruns = values
    return [("/loop/timing", {
        "tick": t.tick, "lateness_ms": (t.start_ns - t.scheduled_ns) / 1e6,
        "compute_ms": t.compute_ns / 1e6, "send_ms": t.send_ns / 1e6,
        "telemetry_age_ms": t.telemetry_age_ms if math.isfinite(t.telemetry_age_ms)
        else -1.0, "overrun": t.overrun, "overruns": overruns})]


def _wall_x_m(rec: Recorder, mission: Any) -> float | None:
    """The wall the flight flies to: a ``sim://`` URI's ``wall_x`` (what the simulator has),
    else the mission's ``world.wall_x_m``."""
    uri = rec.flight_info.get("uri", "")
    if uri.startswith("sim://"):
        from urllib.parse import parse_qsl, urlsplit

        wall = dict(parse_qsl(urlsplit(uri).query)).get("wall_x")
        if wall is not None:
            try:
                return None if wall == "none" else float(wall)
            except ValueError:
                pass
    w = mission.world.wall_x_m
    return None if w is None else float(w)


def firmware_metadata(info: Any) -> dict[str, str]:
    """The metadata ``firmware`` of a ``FirmwareInfo``: every value text ("unknown" where the
    Crazyflie did not say)."""
    return {"release": info.release or "unknown", "platform": info.device or "unknown",
            "protocol": str(info.protocol) if info.protocol >= 0 else "unknown",
            "rate_mode": "yes" if info.rate_mode else "no",
            "tumble_switch": "yes" if info.tumble_switch else "no", "text": info.text()}


class StatusPublisher:
    """Fills :attr:`status` and pushes it to the sink (None: nobody reads it)."""

    def __init__(self, sink: Callable[[FlightStatus], None] | None) -> None:
        self.status = FlightStatus()
        self._sink = sink
        self._pushed: tuple[str, str] = ("", "")
        """The message and the failsafe last pushed."""
        self._lateness: deque[float] = deque(maxlen=LATENESS_WINDOW)
        """The last ticks' lateness (ms), read from the timings as they grew."""
        self._lateness_n = 0
        """How many timings :attr:`_lateness` has read."""

    def push(self) -> None:
        st = self.status
        self._pushed = (st.message, st.failsafe)
        if self._sink is not None:
            try:
                self._sink(self.status)
            except Exception as exc:  # a face's failure (a closed pipe, a full buffer, a
                # bug in a script's callback) must never stop the flight that feeds it
                log.debug("status sink: %r", exc)

    def set_state(self, state: str, message: str) -> None:
        self.status.state = state
        self.status.message = message
        self.push()

    def _recent_lateness(self, timings: Sequence[TickTiming]) -> deque[float]:
        """The last :data:`LATENESS_WINDOW` ticks' lateness (ms), reading only the timings
        added since the last call (a new flight's, shorter: from scratch)."""
        n, window = len(timings), self._lateness
        if n < self._lateness_n:
            window.clear()
            self._lateness_n = 0
        new = min(n - self._lateness_n, LATENESS_WINDOW)
        if new:
            window.extend((t.start_ns - t.scheduled_ns) / 1e6 for t in timings[-new:])
        self._lateness_n = n
        return window

    def idle(self, snap: Any, link_stats: dict[str, float], ctl: Controller) -> None:
        """Before take-off: where the vehicle is, the battery, the console fields."""
        st = self.status
        m = measure(snap, 0.0)
        if m.finite and m.complete:
            st.pos_m = tuple(m.pos_m.tolist())  # type: ignore[assignment]
            st.rpy_rad = tuple(m.rpy_rad.tolist())  # type: ignore[assignment]
        vb = snap.get("pm.vbat")
        if vb is not None:
            st.battery_v = float(vb)
        console_fields(st, snap, link_stats, ctl)
        self.push()

    def tick(self, t_s: float, m: Measured, out: ExecutorOutput, sp: Setpoint, snap: Any,
             age_ms: float, *, executor: Any, held: bool, timings: Sequence[TickTiming],
             overruns: int, recorder: Recorder | None, link_stats: dict[str, float],
             ctl: Controller) -> None:
        """One tick's status: refreshed and pushed every :data:`STATUS_EVERY` ticks, or now
        when the state (held, done), the step, the message or the failsafe changed."""
        st = self.status
        n = len(timings)
        state = (FlightState.HELD if held else
                 (FlightState.FAILED if executor.failed else FlightState.DONE)
                 if executor.done else st.state)
        if (n % STATUS_EVERY and state == st.state and out.step_index == st.step_index
                and self._pushed == (st.message, st.failsafe)):
            return
        st.state = state
        st.t_s = t_s
        st.phase = out.phase
        st.step_index = out.step_index
        st.step_name = out.step_name
        st.activity = out.activity
        if m.finite and m.complete:
            st.pos_m = tuple(m.pos_m.tolist())  # type: ignore[assignment]
            st.vel_mps = tuple(m.vel_mps.tolist())  # type: ignore[assignment]
            st.rpy_rad = tuple(m.rpy_rad.tolist())  # type: ignore[assignment]
        st.ref_m = tuple(out.reference.pos_m.tolist())  # type: ignore[assignment]
        st.theta_d_rad = float(out.reference.theta_d_rad)
        fr = m.telemetry.front_range_m if m.telemetry is not None else None
        st.front_range_m = -1.0 if fr is None else float(fr)
        vb = snap.get("pm.vbat")
        if vb is not None and math.isfinite(vb):
            st.battery_v = float(vb)
        st.contact = bool(executor.detector.contact)
        st.perched = bool(executor.detector.perched)
        st.setpoint = sp.as_tuple()  # type: ignore[assignment]
        st.overruns = overruns
        st.telemetry_age_ms = age_ms if math.isfinite(age_ms) else -1.0
        st.link_quality_pct = float(link_stats.get("link_quality_pct", 0.0))
        if n and n % LATENESS_STATS_EVERY == 0:
            recent = sorted(self._recent_lateness(timings))
            st.lateness_p99_ms = recent[int(LATENESS_QUANTILE * (len(recent) - 1))]
            st.lateness_max_ms = recent[-1]
        if recorder is not None:
            st.recorder_dropped = recorder.stats.dropped
        st.ticks = n
        console_fields(st, snap, link_stats, ctl)
        self.push()


def lateness_ms(timings: Sequence[TickTiming]) -> np.ndarray:
    """Each tick's lateness (ms); a single zero without ticks."""
    if not timings:
        return np.zeros(1)
    return np.array([(t.start_ns - t.scheduled_ns) / 1e6 for t in timings])


def _reading(snap: Any, name: str) -> float:
    v = snap.get(name)
    return float(v) if v is not None and math.isfinite(v) else -1.0


def console_fields(st: FlightStatus, snap: Any, link: dict[str, float], ctl: Controller) -> None:
    """The status fields only an operator's console reads: battery %, supervisor, flow
    quality, link, and the controller's per-channel internals (x, y, z)."""
    st.battery_pct = _reading(snap, "pm.batteryLevel")
    st.supervisor_bits = int(_reading(snap, "supervisor.info"))
    st.flow_squal = _reading(snap, "motion.squal")
    st.link_latency_ms = float(link.get("latency_ms", -1.0))
    st.link_rssi = float(link.get("uplink_rssi", 0.0))
    st.link_up_pps = float(link.get("uplink_rate_pps", -1.0))
    st.link_down_pps = float(link.get("downlink_rate_pps", -1.0))
    try:
        channels = ctl.internals().get("channels", {})
        rows = [channels.get(c, {}) for c in ("x", "y", "z")]
        st.ctl_e = tuple(float(r.get("e", 0.0)) for r in rows)  # type: ignore[assignment]
        st.ctl_big_e = tuple(float(r.get("E", 0.0)) for r in rows)  # type: ignore[assignment]
        st.ctl_w_norm = tuple(float(r.get("w_norm", 0.0)) for r in rows)  # type: ignore[assignment]
        st.ctl_flags = sum((1 << i) * bool(r.get("saturated")) + (8 << i) * bool(r.get("frozen"))
                           for i, r in enumerate(rows))
    except (AttributeError, TypeError, ValueError) as exc:  # internals without channels
        log.debug("console fields: %r", exc)


_SETPOINT = attrgetter("roll_deg", "pitch_deg", "yawrate_dps", "thrust", "flags", "rate_mode")
"""A :class:`Setpoint`'s values, in :func:`_setpoint_dict`'s order."""
_TRUTH = attrgetter("x_m", "y_m", "z_m", "vx_mps", "vy_mps", "vz_mps", "roll_rad", "pitch_rad",
                    "yaw_rad", "wall_normal_n", "wall_friction_n", "wall_contact",
                    "wall_sliding", "on_floor", "motor_thrust_n", "qx", "qy", "qz", "qw")
"""The simulator's ground truth's values, in :func:`_truth_dict`'s order (then the
orientation quaternion x, y, z, w)."""


def setpoint_payload(sp: Setpoint, source: str, kind: str = "rpyt") -> dict[str, Any]:
    """A ``/cf/setpoint`` (or ``/shadow/setpoint``) payload."""
    return _setpoint_dict(_SETPOINT(sp), source, kind)


def _setpoint_dict(v: tuple, source: str, kind: str) -> dict[str, Any]:
    roll, pitch, yawrate, thrust, flags, rate_mode = v
    return {"kind": kind, "roll_deg": roll, "pitch_deg": pitch, "yawrate_dps": yawrate,
            "thrust": int(thrust), "source": source, "flags": sorted(flags),
            "rate_mode": bool(rate_mode)}


def truth_payload(tr: Any) -> dict[str, Any]:
    """A ``/sim/truth`` payload of the simulator's ground truth."""
    return _truth_dict(_TRUTH(tr))


def _truth_dict(v: tuple) -> dict[str, Any]:
    return {"x_m": v[0], "y_m": v[1], "z_m": v[2], "vx_mps": v[3], "vy_mps": v[4],
            "vz_mps": v[5], "roll_rad": v[6], "pitch_rad": v[7], "yaw_rad": v[8],
            "wall_normal_n": v[9], "wall_friction_n": v[10], "wall_contact": bool(v[11]),
            "wall_sliding": bool(v[12]), "on_floor": bool(v[13]),
            "motor_thrust_n": [float(f) for f in v[14]]}


NOTED_EVENTS = (EventKind.TIMEOUT, EventKind.ABORT, EventKind.PERCHED, EventKind.CONTACT,
                EventKind.DONE, EventKind.START)
"""Mission events that also go to the log and the status message."""
WARNING_EVENTS = (EventKind.TIMEOUT, EventKind.ABORT)


class FlightReporter:
    """What the flight says as it goes: log lines (Python's log, the status message and
    ``/log``), the executor's events (recorded, kept for the summary in :attr:`events`, the
    notable ones logged) and the state changes (published)."""

    def __init__(self, recording: FlightRecording, publisher: StatusPublisher,
                 phase: Callable[[], str]) -> None:
        self.recording = recording
        self.publisher = publisher
        self._phase = phase
        self.events: list[dict[str, Any]] = []

    def log(self, level: str, message: str) -> None:
        getattr(log, "warning" if level == "warning" else
                ("error" if level in ("error", "fatal") else "info"))(message)
        self.publisher.status.message = message
        self.recording.log(level, message)

    def emit(self, events: list[Any], phase: str | None = None) -> None:
        """The executor's events (``phase``: the one to record, default the executor's)."""
        for ev in events:
            payload = {"step_index": int(ev.step_index), "step_name": ev.step_name,
                       "event": ev.event, "detail": ev.detail,
                       "phase": phase or self._phase()}
            self.recording.event(payload)
            self.events.append({"t_s": round(float(ev.t_s), 3), **payload})
            if ev.event in NOTED_EVENTS:
                text = f"{ev.step_name}: {ev.event}" + (f" ({ev.detail})" if ev.detail else "")
                self.log("warning" if ev.event in WARNING_EVENTS else "info", text)

    def set_state(self, state: str, message: str) -> None:
        self.publisher.set_state(state, message)
