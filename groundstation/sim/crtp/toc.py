"""Tables of contents for the log and param subsystems, and their CRCs.

The CRC is only a cache key for cflib, but it must change whenever the TOC changes and the log
and param CRCs must differ (docs/fake-crazyflie.md, TOC CRCs); both follow from hashing the entries.
"""

from __future__ import annotations

import struct
import zlib
from collections.abc import Callable
from dataclasses import dataclass

# log type code -> (struct format, size)
LOG_TYPES: dict[int, tuple[str, int]] = {
    1: ("<B", 1),
    2: ("<H", 2),
    3: ("<I", 4),
    4: ("<b", 1),
    5: ("<h", 2),
    6: ("<i", 4),
    7: ("<f", 4),
    8: ("<e", 2),
}
LOG_UINT8, LOG_UINT16, LOG_UINT32, LOG_INT8, LOG_INT16, LOG_INT32, LOG_FLOAT, LOG_FP16 = range(1, 9)

# param type code -> (struct format, size)
PARAM_TYPES: dict[int, tuple[str, int]] = {
    0x08: ("<B", 1),
    0x09: ("<H", 2),
    0x0A: ("<I", 4),
    0x0B: ("<Q", 8),
    0x00: ("<b", 1),
    0x01: ("<h", 2),
    0x02: ("<i", 4),
    0x03: ("<q", 8),
    0x05: ("<e", 2),
    0x06: ("<f", 4),
    0x07: ("<d", 8),
}
P_UINT8, P_UINT16, P_UINT32 = 0x08, 0x09, 0x0A
P_INT8, P_INT16, P_INT32 = 0x00, 0x01, 0x02
P_FLOAT = 0x06
PARAM_EXTENDED = 0x10
"""In a TOC entry's type byte: ask GET_EXTENDED_TYPE for more flags (persistent)."""
PARAM_CORE = 0x20
PARAM_RONLY = 0x40
EXTENDED_PERSISTENT = 0x01


@dataclass
class LogVar:
    group: str
    name: str
    type_code: int
    read: Callable[[], float]
    unit: str = ""

    @property
    def full_name(self) -> str:
        return f"{self.group}.{self.name}"


@dataclass
class ParamVar:
    group: str
    name: str
    type_code: int
    value: float
    readonly: bool = False
    core: bool = True
    on_set: Callable[[float], None] | None = None
    """Called with the new value after a host write (or a VALUE_UPDATED-worthy sim change)."""
    doc: str = ""
    default: float | None = None
    persistent: bool = False
    """The firmware keeps it in EEPROM on request (PARAM_PERSISTENT): stored, it is the
    value at boot."""
    stored: float | None = None
    """The value stored by PERSISTENT_STORE (the simulated EEPROM), None if none."""

    def __post_init__(self) -> None:
        if self.default is None:
            self.default = self.value

    @property
    def full_name(self) -> str:
        return f"{self.group}.{self.name}"

    def pack_default(self) -> bytes:
        return self._pack_other(self.default)

    def pack_stored(self) -> bytes:
        return self._pack_other(self.stored)

    def _pack_other(self, value: float | None) -> bytes:
        saved, self.value = self.value, value  # type: ignore[assignment]
        try:
            return self.pack()
        finally:
            self.value = saved

    @property
    def type_byte(self) -> int:
        return (
            self.type_code
            | (PARAM_EXTENDED if self.persistent else 0)
            | (PARAM_CORE if self.core else 0)
            | (PARAM_RONLY if self.readonly else 0)
        )

    @property
    def is_float(self) -> bool:
        return self.type_code in (0x05, 0x06, 0x07)

    def pack(self) -> bytes:
        fmt, size = PARAM_TYPES[self.type_code]
        if self.is_float:
            return struct.pack(fmt, float(self.value))
        mask = (1 << (8 * size)) - 1
        v = int(self.value) & mask
        return v.to_bytes(size, "little", signed=False)

    def unpack(self, raw: bytes) -> float | int:
        fmt, _ = PARAM_TYPES[self.type_code]
        return struct.unpack(fmt, raw)[0]


def _check_name(group: str, name: str) -> None:
    if "." in group or "." in name:
        raise ValueError(f"TOC names must not contain '.': {group}.{name}")
    if len(group) + len(name) + 2 > 26:
        raise ValueError(f"TOC entry {group}.{name} does not fit in one packet")


def toc_item(index: int, type_byte: int, group: str, name: str) -> bytes:
    """GET_ITEM_V2 reply: ``[2, id, type] + group\\0 + name\\0``, exactly one trailing NUL,
    because cflib strips exactly one byte after the name (docs/fake-crazyflie.md, the TOC)."""
    return struct.pack("<BHB", 2, index, type_byte) + f"{group}\0{name}\0".encode()


class LogToc:
    def __init__(self, variables: list[LogVar]) -> None:
        for v in variables:
            _check_name(v.group, v.name)
            if v.type_code not in LOG_TYPES:
                raise ValueError(f"bad log type {v.type_code} for {v.full_name}")
        self.vars = variables
        self.by_name = {v.full_name: i for i, v in enumerate(variables)}
        crc = 0
        for v in variables:
            crc = zlib.crc32(bytes([v.type_code]) + v.full_name.encode(), crc)
        self.crc = crc & 0xFFFFFFFF

    def item(self, index: int) -> bytes:
        v = self.vars[index]
        return toc_item(index, v.type_code, v.group, v.name)


class ParamToc:
    def __init__(self, params: list[ParamVar]) -> None:
        if not params:
            raise ValueError("the param TOC needs at least one entry or cflib never connects")
        for p in params:
            _check_name(p.group, p.name)
            if p.type_code not in PARAM_TYPES:
                raise ValueError(f"bad param type {p.type_code} for {p.full_name}")
        self.params = params
        self.by_name = {p.full_name: i for i, p in enumerate(params)}
        crc = 0x5A5A5A5A  # a different seed, so log and param CRCs never collide by accident
        for p in params:
            crc = zlib.crc32(bytes([p.type_byte]) + p.full_name.encode(), crc)
        self.crc = crc & 0xFFFFFFFF

    def item(self, index: int) -> bytes:
        p = self.params[index]
        return toc_item(index, p.type_byte, p.group, p.name)
