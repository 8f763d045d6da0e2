"""Port 5: log TOC, block control and periodic data, as log.c does it."""

from __future__ import annotations

import math
import struct
from collections.abc import Callable
from dataclasses import dataclass, field
from operator import call

from groundstation.sim.crtp.toc import LOG_TYPES, LogToc, LogVar

ENOENT, E2BIG, ENOEXEC, ENOMEM, EEXIST = 2, 7, 8, 12, 17
MAX_BLOCKS = 16
MAX_OPS = 128
MAX_BLOCK_BYTES = 26

CMD_CREATE_V1, CMD_APPEND_V1, CMD_DELETE, CMD_START, CMD_STOP, CMD_RESET = 0, 1, 2, 3, 4, 5
CMD_CREATE_V2, CMD_APPEND_V2, CMD_START_V2 = 6, 7, 8
FIRST_FLOAT_TYPE = 7
"""Log types from here on (float, FP16) are packed from floats; below, from wrapped ints."""
_PACK_CODE = {1: "B", 2: "H", 3: "I", 4: "B", 5: "H", 6: "I", 7: "f", 8: "e"}
"""struct code per log type; integers are packed unsigned after masking to their width, the
same bytes as the firmware's two's complement (out-of-range values wrap, as in C)."""


class BlockPacker:
    """One block's data packet: id, 24-bit timestamp, then each variable read and packed in
    the type the host asked for, with one ``struct`` call for the whole block.

    The common case: every reader called by ``map`` (in C), the values of integer slots
    truncated by ``int``, and the block packed with the requested widths signed or unsigned
    as the type says, floats as read (a call per float slot would cost more than the
    packing). Only a value that this cannot pack as it stands (a
    non-finite value in an integer slot, an integer out of its type's range) sends the packet
    through the firmware's wrapping rules (:meth:`_pack_wrapped`), which give the same bytes
    for every value the fast path accepts.
    """

    def __init__(self, block_id: int, ops: list[tuple[int, int]], variables: list[LogVar]
                 ) -> None:
        self._block_id = block_id
        self._reads: tuple[Callable[[], float], ...] = tuple(variables[i].read for i, _ in ops)
        self._ints = [(k, (1 << (8 * LOG_TYPES[t][1])) - 1)
                      for k, (_, t) in enumerate(ops) if t < FIRST_FLOAT_TYPE]
        self._struct = struct.Struct("<B3s" + "".join(_PACK_CODE[t] for _, t in ops))
        self._struct_typed = struct.Struct("<B3s" + "".join(LOG_TYPES[t][0][1] for _, t in ops))
        self._int_slots = tuple(k for k, _ in self._ints)
        """The integer slots, whose values are truncated by ``int`` before packing; a float
        slot takes its value as read (``struct`` converts any real number as ``float``
        would)."""

    def pack(self, ts: bytes) -> bytes:
        """The packet for the 3-byte little-endian timestamp ``ts``; a non-finite value in an
        integer slot is sent as 0, an integer beyond its width wraps (two's complement)."""
        values = list(map(call, self._reads))
        try:
            for k in self._int_slots:
                values[k] = int(values[k])
            return self._struct_typed.pack(self._block_id, ts, *values)
        except (ValueError, OverflowError, struct.error):
            return self._pack_wrapped(ts, values)

    def _pack_wrapped(self, ts: bytes, values: list[float]) -> bytes:
        """log.c's rules for any value: integers masked to their width after truncation,
        a non-finite value in an integer slot as 0; then packed unsigned."""
        isfinite = math.isfinite
        for k, mask in self._ints:
            x = values[k]
            values[k] = int(x) & mask if isfinite(x) else 0
        return self._struct.pack(self._block_id, ts, *values)


@dataclass
class LogBlock:
    block_id: int
    ops: list[tuple[int, int]] = field(default_factory=list)  # (var index, requested type)
    period_ms: int = 0
    next_due_ms: int = 0
    running: bool = False
    packer: BlockPacker | None = None
    """Built at the first data packet after the ops change."""

    def size(self) -> int:
        return sum(LOG_TYPES[t][1] for _, t in self.ops)


class LogService:
    def __init__(self, toc: LogToc) -> None:
        self.toc = toc
        self.blocks: dict[int, LogBlock] = {}
        self._running: list[LogBlock] = []
        """The running blocks, in the order of ``blocks`` (the order their packets go out)."""
        self.next_due_ms = math.inf
        """The earliest ``next_due_ms`` of the running blocks (inf: none)."""

    # -- channel 0: TOC --------------------------------------------------------------
    def toc_request(self, data: bytes) -> bytes | None:
        if not data:
            return None
        cmd = data[0]
        if cmd == 3:  # GET_INFO_V2
            return struct.pack("<BHIBB", 3, len(self.toc.vars), self.toc.crc, MAX_BLOCKS, MAX_OPS)
        if cmd == 2 and len(data) >= 3:  # GET_ITEM_V2
            index = data[1] | (data[2] << 8)
            if index < len(self.toc.vars):
                return self.toc.item(index)
            return bytes([2])
        return None  # V1 TOC commands: current firmware ignores them

    # -- channel 1: control ----------------------------------------------------------
    def _ops_in_use(self) -> int:
        return sum(len(b.ops) for b in self.blocks.values())

    def _append(self, block: LogBlock, data: bytes) -> int:
        n = (len(data) - 2) // 3
        new_ops = []
        for i in range(n):
            type_byte, var_id = struct.unpack_from("<BH", data, 2 + 3 * i)
            req_type = type_byte & 0x0F
            if var_id == 0xFFFF or var_id >= len(self.toc.vars) or req_type not in LOG_TYPES:
                return ENOENT
            new_ops.append((var_id, req_type))
        size = block.size() + sum(LOG_TYPES[t][1] for _, t in new_ops)
        if size > MAX_BLOCK_BYTES:
            return E2BIG
        if self._ops_in_use() + len(new_ops) > MAX_OPS:
            return ENOMEM
        block.ops.extend(new_ops)
        block.packer = None
        return 0

    def control(self, data: bytes, now_ms: int) -> bytes | None:
        if len(data) < 1:
            return None
        cmd = data[0]
        block_id = data[1] if len(data) > 1 else 0
        if cmd == CMD_RESET:
            self.reset()
            return bytes([cmd, block_id, 0])
        if len(data) < 2:
            return None
        result = 0
        if cmd == CMD_CREATE_V2:
            if block_id in self.blocks:
                result = EEXIST
            elif len(self.blocks) >= MAX_BLOCKS:
                result = ENOMEM
            else:
                block = LogBlock(block_id)
                result = self._append(block, data)
                if result == 0:
                    self.blocks[block_id] = block
        elif cmd == CMD_APPEND_V2:
            block = self.blocks.get(block_id)
            result = ENOENT if block is None else self._append(block, data)
        elif cmd == CMD_DELETE:
            result = ENOENT if self.blocks.pop(block_id, None) is None else 0
        elif cmd in (CMD_START, CMD_START_V2):
            block = self.blocks.get(block_id)
            if block is None:
                result = ENOENT
            elif (cmd == CMD_START and len(data) < 3) or (cmd == CMD_START_V2 and len(data) < 4):
                return None
            else:
                period = data[2] * 10 if cmd == CMD_START else struct.unpack_from("<H", data, 2)[0]
                block.period_ms = period
                block.running = True
                block.next_due_ms = now_ms + max(period, 1) if period else now_ms
        elif cmd == CMD_STOP:
            block = self.blocks.get(block_id)
            if block is None:
                result = ENOENT
            else:
                block.running = False
        else:
            result = ENOEXEC
        self._recompute_due()
        return bytes([cmd, block_id, result])

    def _recompute_due(self) -> None:
        """After a block changed: which run, and when the next is due."""
        self._running = [b for b in self.blocks.values() if b.running]
        self.next_due_ms = min((b.next_due_ms for b in self._running), default=math.inf)

    def reschedule(self, now_ms: int) -> None:
        """The clock restarted (a simulated reboot): running blocks continue from now."""
        for block in self.blocks.values():
            if block.running:
                block.next_due_ms = now_ms + max(block.period_ms, 1)
        self._recompute_due()

    def reset(self) -> None:
        self.blocks.clear()
        self._running = []
        self.next_due_ms = math.inf

    # -- channel 2: data -------------------------------------------------------------
    def due(self, now_ms: int) -> list[bytes]:
        """Data packets for every block whose period has come round by ``now_ms``."""
        if now_ms < self.next_due_ms:
            return []
        out = []
        ts = (now_ms & 0xFFFFFF).to_bytes(3, "little")
        next_due = math.inf
        stopped = False
        for block in self._running:
            due = block.next_due_ms
            if due <= now_ms:
                packer = block.packer
                if packer is None:
                    packer = block.packer = BlockPacker(block.block_id, block.ops, self.toc.vars)
                out.append(packer.pack(ts))
                period = block.period_ms
                if not period:
                    block.running = False
                    stopped = True
                    continue
                due += period
                if due <= now_ms:  # fell behind: do not burst
                    due = now_ms + period
                block.next_due_ms = due
            if due < next_due:
                next_due = due
        if stopped:
            self._running = [b for b in self._running if b.running]
        self.next_due_ms = next_due
        return out
