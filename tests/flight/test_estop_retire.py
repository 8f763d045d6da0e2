"""The e-stop's end of watch: the end of a flight does not wait for the e-stop thread, and
after :meth:`EmergencyStop.retire` nothing more is sent."""

from __future__ import annotations

import threading
import time
from typing import Any

from groundstation.flight.estop import ESTOP_POLL_S, EmergencyStop


class FakeSupervisor:
    def __init__(self, hold_s: float = 0.0) -> None:
        self.sent = 0
        self.hold_s = hold_s
        self.sending = threading.Event()

    def send_emergency_stop(self) -> None:
        self.sending.set()
        time.sleep(self.hold_s)
        self.sent += 1


class FakeCf:
    def __init__(self, hold_s: float = 0.0) -> None:
        self.supervisor = FakeSupervisor(hold_s)


def _estop(cf: Any) -> EmergencyStop:
    return EmergencyStop(None, cf=lambda: cf, mission_t_s=lambda: 0.0, recorder=lambda: None,
                         on_message=lambda _m: None)


def test_retire_returns_at_once_and_nothing_is_sent_after_it() -> None:
    cf = FakeCf()
    estop, done = _estop(cf), threading.Event()
    estop.start(done)
    done.set()
    t0 = time.perf_counter()
    estop.retire()
    assert time.perf_counter() - t0 < ESTOP_POLL_S / 2
    estop.request("late", "test")  # the thread may still be waiting on the event
    estop.trigger("late", "test")
    time.sleep(2 * ESTOP_POLL_S)
    assert cf.supervisor.sent == 0 and not estop.fired


def test_a_stop_being_sent_is_sent_in_full_before_retire_returns() -> None:
    cf = FakeCf(hold_s=0.1)
    estop, done = _estop(cf), threading.Event()
    estop.start(done)
    estop.request("operator", "test")
    assert cf.supervisor.sending.wait(5.0)  # the thread is inside the send
    estop.retire()
    assert cf.supervisor.sent == 1 and estop.fired
