"""The fake's real-time clock: a thread that runs the vehicle's 1 kHz ticks paced to wall
time × ``speed`` (a lockstep vehicle has none; its caller advances it).

It never bursts: when it falls more than :data:`MAX_BEHIND_MS` behind (a starved process), it
re-anchors the pace at the present, counts an overrun, and runs :data:`CATCH_UP_MS` ticks,
like a firmware that misses deadlines rather than replaying them. After a reboot the
vehicle's clock starts again from zero, and the pace re-anchors with it.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from typing import Any

MAX_BEHIND_MS = 100
"""Further behind wall time than this: re-anchor instead of catching up."""
CATCH_UP_MS = 10
"""Ticks run after a re-anchor."""
WAKE_S = 0.001
"""The thread's sleep between batches: the firmware's tick."""
JOIN_TIMEOUT_S = 2.0


class RealtimeRunner:
    """Runs ``run_ticks(n)`` under ``lock`` on its own thread while started."""

    def __init__(self, name: str, speed: float, now_ms: Callable[[], int],
                 run_ticks: Callable[[int], None], lock: Any) -> None:
        self._name = name
        self._speed = speed
        self._now_ms = now_ms
        self._run_ticks = run_ticks
        self._lock = lock
        self._thread: threading.Thread | None = None
        self.running = False
        self.overruns = 0
        """Times the pace fell more than :data:`MAX_BEHIND_MS` behind and re-anchored."""

    def start(self) -> None:
        with self._lock:
            if self.running:
                return
            self.running = True
            self._thread = threading.Thread(target=self._loop, name=self._name, daemon=True)
            self._thread.start()

    def stop(self) -> None:
        with self._lock:
            self.running = False
            thread = self._thread
            self._thread = None
        if thread is not None and thread is not threading.current_thread():
            thread.join(timeout=JOIN_TIMEOUT_S)

    def _loop(self) -> None:
        speed, now_ms = self._speed, self._now_ms
        t0 = time.perf_counter()
        sim0 = now_ms()
        while self.running:
            if now_ms() < sim0:  # rebooted: the clock started again from zero
                t0, sim0 = time.perf_counter(), now_ms()
            target = sim0 + int((time.perf_counter() - t0) * 1000.0 * speed)
            behind = target - now_ms()
            if behind > MAX_BEHIND_MS:  # could not keep up: re-anchor, count it, never burst
                self.overruns += 1
                t0 = time.perf_counter()
                sim0 = now_ms()
                behind = CATCH_UP_MS
            if behind > 0:
                with self._lock:
                    self._run_ticks(behind)
            time.sleep(WAKE_S)
