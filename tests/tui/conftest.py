"""The console under test: the real App, driven by key presses, on either the real flight
process (sim://) or a stepped, deterministic source (snapshots: no live feed, no clock)."""

from __future__ import annotations

import math
import time
from dataclasses import replace
from pathlib import Path
from typing import Any

import pytest

from groundstation.flight.status import FlightResult, FlightStatus
from groundstation.mission import loader
from groundstation.tui.app import GroundStationApp
from groundstation.tui.priority import start_fork_server
from tests.conftest import with_link_margin

ROOT = Path(__file__).resolve().parents[2]
HOVER = ROOT / "missions" / "hover.yaml"
SIZE = (140, 44)
FLIGHT_TIMEOUT_S = 45.0


@pytest.fixture(scope="session", autouse=True)
def fork_server() -> None:
    """The console's flights are forked from the fork server that has the flight stack
    imported, as under ``groundstation tui`` (groundstation.tui.priority); this process keeps
    its own scheduling policy."""
    start_fork_server()


class SteppedSource:
    """A flight that moves only when the test says ``step()``: a synthetic hover (take off
    to 0.5 m in 2 s, hover, land), 20 frames a second of mission time, 5 loop ticks a frame.
    It records what the console sends, as the real flight process would receive it."""

    FRAME_S = 0.05
    FIRMWARE = "2025.02 on Crazyflie 2.1, CRTP protocol 12"
    """What the fake's platform port says (groundstation/sim/crtp/ports.py), as the flight
    process's ``firmware`` answer has it."""

    def __init__(self) -> None:
        self.frame = 0
        self.commands: list[str] = []
        self.estops: list[tuple[str, str]] = []
        self.requests: list[tuple[str, tuple[Any, ...]]] = []
        self._replies: list[dict[str, Any]] = []
        self.result: FlightResult | None = None
        self.closed = False
        self._status = FlightStatus(state="ready", message="ready: waiting for start",
                                    battery_v=4.05, battery_pct=82.0, supervisor_bits=0x000D,
                                    link_quality_pct=100.0, link_latency_ms=0.4,
                                    link_rssi=41.0, flow_squal=98.0, front_range_m=1.035)

    def now(self) -> float:
        return self.frame * self.FRAME_S

    def step(self, n: int = 1) -> None:
        for _ in range(n):
            self.frame += 1
            self._status = self._next(self._status)

    def _next(self, st: FlightStatus) -> FlightStatus:
        if st.state == "ready":
            return replace(st, ticks=st.ticks + 5)
        t = st.t_s + self.FRAME_S
        if t < 2.0:
            ref_z, step_i, step, act = 0.5 * t / 2.0, 0, "1:takeoff", "takeoff"
        elif t < 7.0:
            ref_z, step_i, step, act = 0.5, 1, "2:hover", "hover"
        else:
            ref_z, step_i, step, act = max(0.0, 0.5 * (1 - (t - 7.0) / 3.0)), 2, "3:land", "land"
        z = st.pos_m[2] + (ref_z - st.pos_m[2]) * 0.3
        x = 0.02 * math.sin(1.3 * t)
        pitch = math.radians(1.5 * math.sin(2.1 * t))
        msg = st.message if st.step_name == step else f"{step}: start ({act})"
        return replace(
            st, state="flying", t_s=t, phase="free", step_index=step_i, step_name=step,
            activity=act, pos_m=(x, -0.01, z), vel_mps=(0.03, 0.0, (z - st.pos_m[2]) / 0.05),
            rpy_rad=(0.0, pitch, 0.0), ref_m=(0.0, 0.0, ref_z), setpoint=(0.4, 1.2, 0.0, 43000),
            lateness_p99_ms=0.31, lateness_max_ms=0.9, ticks=st.ticks + 5, message=msg,
            ctl_e=(-0.001, 0.006, ref_z - z), ctl_big_e=(0.05, -0.02, 0.02),
            ctl_w_norm=(0.11, 0.06, 1.5), ctl_flags=0b1000, battery_v=3.95,
            supervisor_bits=0x001B)

    # -- the FlightHandle the App expects ------------------------------------------------
    def status(self) -> tuple[int, FlightStatus | None]:
        return self.frame + 1, self._status

    def command(self, name: str) -> None:
        if name == "heartbeat":
            return
        self.commands.append(name)
        if name == "start" and self._status.state == "ready":
            self._status = replace(self._status, state="flying", message="taking off")

    def key(self, key: str, action: str) -> None:
        self.commands.append(f"key {key} {action}")

    def estop(self, reason: str = "operator", source: str = "ui") -> None:
        self.estops.append((reason, source))

    def poll_result(self, timeout_s: float = 0.0) -> FlightResult | None:
        return self.result

    def request_info(self, what: str, *args: Any) -> int:
        self.requests.append((what, args))
        if what == "firmware":
            self._replies.append({"id": len(self.requests), "what": what, "ok": True,
                                  "data": self.FIRMWARE})
        return len(self.requests)

    def info_replies(self) -> list[dict[str, Any]]:
        out, self._replies = self._replies, []
        return out

    def close(self) -> None:
        self.closed = True

    @property
    def alive(self) -> bool:
        return self.result is None


def stepped_app(source: SteppedSource, **kw: Any) -> GroundStationApp:
    return GroundStationApp(str(HOVER.relative_to(ROOT)), "sim://", frame_hz=0,
                            clock=source.now, flight_factory=lambda _p, _o: source,
                            cursor_blink=False, **kw)


def begin_stepped_flight(app: GroundStationApp, source: SteppedSource) -> None:
    mission = loader.load(HOVER)
    app.begin_flight(str(HOVER), mission, {"uri": "sim://", "speed": "1"})


def live_app(log_dir: Path, **kw: Any) -> GroundStationApp:
    """The real thing: the flight process on sim://, in real time unless ``speed`` says
    otherwise, flying missions/hover.yaml with the loaded-machine link margin
    (:func:`tests.conftest.with_link_margin`)."""
    return GroundStationApp(str(with_link_margin(HOVER, log_dir)), "sim://", log_dir=log_dir,
                            **kw)


async def wait_until(pilot: Any, cond: Any, timeout_s: float = FLIGHT_TIMEOUT_S,
                     what: str = "") -> None:
    deadline = time.monotonic() + timeout_s
    while not cond():
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out waiting for {what or cond}")
        await pilot.pause(0.05)


async def connect_and_take_off(pilot: Any, app: GroundStationApp, fly: bool = True,
                               airborne: bool = True) -> None:
    """ctrl+g (connect and preflight), then s + y (arm and start), by key presses only; then
    wait until the status shows the vehicle above 0.1 m (unless ``airborne`` is False: a
    lockstep flight may be over before the console samples it in the air)."""
    await pilot.pause()
    await pilot.press("ctrl+g")
    await _wait_seeing(pilot, app, lambda: app.flight_state() == "ready", "ready")
    if not fly:
        return
    await pilot.press("s")
    await pilot.pause()
    await pilot.press("y")
    if not airborne:
        return
    await _wait_seeing(pilot, app, lambda: app.monitor is not None
                       and app.monitor.status is not None
                       and app.monitor.status.state == "flying"
                       and app.monitor.status.pos_m[2] > 0.1, "airborne")


async def _wait_seeing(pilot: Any, app: GroundStationApp, cond: Any, what: str) -> None:
    """:func:`wait_until`, whose timeout says what the console last saw of the flight."""
    try:
        await wait_until(pilot, cond, what=what)
    except AssertionError as exc:
        st = app.monitor.status if app.monitor is not None else None
        seen = f"{st.state} at z {st.pos_m[2]:.2f} m: {st.message}" if st else "no status"
        ended = f"; ended: {app.result.reason}" if app.result is not None else ""
        raise AssertionError(f"{exc} ({seen}{ended})") from None
