"""The per-block packer sends the bytes log.c would: each variable in its requested type,
integers wrapped to their width, a non-finite value in an integer slot as 0."""

from __future__ import annotations

import math
import struct

import pytest

from groundstation.sim.crtp.log_service import BlockPacker
from groundstation.sim.crtp.toc import LOG_TYPES, LogVar

VALUES = [0.0, 1.5, -1.5, 127.9, -128.6, 255.0, 300.0, -40000.0, 70000.0, 3e9, -3e9,
          math.nan, math.inf, -math.inf, 7, -7, True, 1e-3]


def reference(block_id: int, ts: bytes, ops: list[tuple[float, int]]) -> bytes:
    """One variable at a time, as the firmware's log.c lays them out."""
    out = bytearray([block_id]) + ts
    for value, req_type in ops:
        fmt, size = LOG_TYPES[req_type]
        if req_type >= 7:
            out += struct.pack(fmt, float(value))
        else:
            iv = int(value) if math.isfinite(value) else 0
            out += (iv & ((1 << (8 * size)) - 1)).to_bytes(size, "little")
    return bytes(out)


@pytest.mark.parametrize("req_type", sorted(LOG_TYPES))
def test_every_type_packs_as_log_c(req_type: int) -> None:
    ts = (123456).to_bytes(3, "little")
    for value in VALUES:
        if req_type >= 7 and math.isfinite(value) and abs(value) > 6e4 and req_type == 8:
            continue  # beyond FP16's range: struct refuses either way
        variables = [LogVar("g", "v", req_type, lambda value=value: value)]
        packer = BlockPacker(9, [(0, req_type)], variables)
        assert packer.pack(ts) == reference(9, ts, [(value, req_type)]), (value, req_type)


def test_a_mixed_block_is_one_packet_in_op_order() -> None:
    ts = b"\x01\x02\x03"
    ops_values = [(1.25, 7), (-3.0, 5), (math.nan, 2), (0.5, 8), (-1.0, 4), (70000.0, 3)]
    variables = [LogVar("g", str(i), t, lambda x=x: x) for i, (x, t) in enumerate(ops_values)]
    packer = BlockPacker(4, [(i, t) for i, (_, t) in enumerate(ops_values)], variables)
    assert packer.pack(ts) == reference(4, ts, ops_values)


def test_the_schedule_sends_each_running_block_when_due_in_block_order() -> None:
    """``LogService.due`` keeps its running blocks and their next due time incrementally;
    each millisecond it must send what a scan of every block would: each running block
    whose time has come, in creation order, a one-shot block (period 0) once."""
    from groundstation.sim.crtp.log_service import LogService
    from groundstation.sim.crtp.toc import LogToc

    toc = LogToc([LogVar("g", str(i), 7, lambda i=i: float(i)) for i in range(4)])
    log = LogService(toc)
    # id, var, period (ms; 0 = once), start time (ms)
    plan = [(5, 0, 10, 0), (2, 1, 30, 3), (7, 2, 0, 12), (9, 3, 20, 12)]
    sent: list[tuple[int, int]] = []
    expected: list[tuple[int, int]] = []
    due_at: dict[int, int] = {}
    for now in range(0, 100):
        for bid, var, period, start in plan:
            if now == start:
                log.control(bytes([6, bid, 7, var, 0]), now)
                log.control(bytes([8, bid]) + struct.pack("<H", period), now)
                due_at[bid] = now + period if period else now
        for bid, _, period, _ in plan:  # the reference: a scan in creation order
            if bid in due_at and due_at[bid] <= now:
                expected.append((now, bid))
                due_at[bid] = due_at[bid] + period if period else 10**9
        if now == 60:
            log.control(bytes([4, 2]), now)  # stop block 2
            due_at.pop(2)
        sent += [(now, p[0]) for p in log.due(now)]
    assert sent == expected
    assert log.next_due_ms == min(due_at.values())
