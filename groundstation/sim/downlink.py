"""The queue of packets from the vehicle to whoever holds the link (in-process driver or UDP).

It also tells the lockstep caller when the host side has drained it: the consumer is back in
``get`` with nothing left, so every callback for the packets so far has run. That barrier is
what makes a lockstep flight through the real cflib stack deterministic.
"""

from __future__ import annotations

import threading
import time
from collections import deque


class Downlink:
    def __init__(self, maxlen: int = 4096) -> None:
        self._q: deque[tuple[int, bytes]] = deque()
        self._maxlen = maxlen
        self._lock = threading.RLock()
        """``_cond``'s lock, entered directly (a Condition's own ``__enter__`` and
        ``__exit__`` are Python calls, on every packet of both threads)."""
        self._cond = threading.Condition(self._lock)
        self._waiting = False
        self._sleepers = 0
        """Threads inside ``_cond.wait`` (the consumer, the lockstep caller): nobody to wake
        when 0."""
        self.dropped_overflow = 0
        self.closed = False

    def put(self, header: int, data: bytes) -> None:
        with self._lock:
            if len(self._q) >= self._maxlen:
                self._q.popleft()
                self.dropped_overflow += 1
            self._q.append((header, data))
            if self._sleepers:
                self._cond.notify_all()

    def get(self, timeout: float | None) -> tuple[int, bytes] | None:
        """Next packet; ``timeout`` None blocks forever, 0 never blocks."""
        with self._lock:
            if self._q:
                return self._q.popleft()
            if timeout == 0:
                return None
            deadline = None if timeout is None else time.monotonic() + timeout
            self._waiting = True
            if self._sleepers:
                self._cond.notify_all()
            try:
                while not self._q and not self.closed:
                    remaining = None if deadline is None else deadline - time.monotonic()
                    if remaining is not None and remaining <= 0:
                        return None
                    self._sleep(remaining)
                if self._q:
                    return self._q.popleft()
                return None
            finally:
                self._waiting = False

    def wait_drained(self, timeout: float = 5.0) -> bool:
        """Block until the queue is empty and its consumer waits in ``get`` again."""
        deadline = time.monotonic() + timeout
        with self._lock:
            while self._q or not self._waiting:
                if self.closed:
                    return True
                remaining = deadline - time.monotonic()
                if remaining <= 0:
                    return False
                self._sleep(remaining)
            return True

    def _sleep(self, timeout: float | None) -> None:
        """``_cond.wait``, counted in ``_sleepers`` (the lock is held)."""
        self._sleepers += 1
        try:
            self._cond.wait(timeout)
        finally:
            self._sleepers -= 1

    def clear(self) -> None:
        with self._lock:
            self._q.clear()

    def close(self) -> None:
        with self._lock:
            self.closed = True
            self._cond.notify_all()

    def __len__(self) -> int:
        return len(self._q)
