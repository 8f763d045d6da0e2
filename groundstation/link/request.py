"""One request and its reply over a CRTP port of a connected Crazyflie, without a log block.

The platform port's version requests and the supervisor's state request are request/reply
exchanges that cflib does not wrap: send a packet on a port and channel, and take the first
packet back on that channel that answers it. Being request/reply only, they work in lockstep
(nothing waits for simulated time) as well as in real time.
"""

from __future__ import annotations

import threading
from collections.abc import Callable
from typing import Any, TypeVar

from cflib.crtp.crtpstack import CRTPPacket

T = TypeVar("T")


def request(cf: Any, port: int, channel: int, payload: bytes,
            answer: Callable[[bytes], T | None], *, attempts: int, timeout_s: float) -> T | None:
    """Send ``payload`` on ``(port, channel)`` and return ``answer(data)`` of the first reply
    on that channel for which it is not None; up to ``attempts`` sends, each waiting
    ``timeout_s`` seconds; None if nothing answered."""
    got = threading.Event()
    value: list[T] = []

    def on_packet(pk: CRTPPacket) -> None:
        if pk.channel != channel or got.is_set():
            return
        result = answer(bytes(pk.data))
        if result is not None:
            value.append(result)
            got.set()

    cf.add_port_callback(port, on_packet)
    try:
        for _ in range(attempts):
            pk = CRTPPacket()
            pk.set_header(port, channel)
            pk.data = payload
            cf.send_packet(pk)
            if got.wait(timeout_s):
                break
    finally:
        cf.remove_port_callback(port, on_packet)
    return value[0] if value else None
