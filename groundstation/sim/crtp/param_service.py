"""Port 2: param TOC, read, write and misc, as param_logic.c does it."""

from __future__ import annotations

import struct

from groundstation.sim.crtp.toc import EXTENDED_PERSISTENT, PARAM_TYPES, ParamToc, ParamVar

ENOENT, EACCES, EINVAL = 2, 13, 22


class ParamService:
    def __init__(self, toc: ParamToc) -> None:
        self.toc = toc

    def toc_request(self, data: bytes) -> bytes | None:
        if not data:
            return None
        if data[0] == 3:
            return struct.pack("<BHI", 3, len(self.toc.params), self.toc.crc)
        if data[0] == 2 and len(data) >= 3:
            index = data[1] | (data[2] << 8)
            if index < len(self.toc.params):
                return self.toc.item(index)
            return bytes([2])
        return None

    def read(self, data: bytes) -> bytes | None:
        if len(data) < 2:
            return None
        index = data[0] | (data[1] << 8)
        if index >= len(self.toc.params):
            return bytes([data[0], data[1], ENOENT])
        return bytes([data[0], data[1], 0]) + self.toc.params[index].pack()

    def write(self, data: bytes) -> tuple[bytes | None, int | None]:
        """Returns the reply and the index of the param that changed (or None)."""
        if len(data) < 2:
            return None, None
        index = data[0] | (data[1] << 8)
        if index >= len(self.toc.params):
            return bytes([data[0], data[1], ENOENT]), None
        p = self.toc.params[index]
        if p.readonly:
            return None, None  # the firmware does not answer writes to read-only params
        size = PARAM_TYPES[p.type_code][1]
        raw = bytes(data[2 : 2 + size])
        if len(raw) != size:
            return None, None
        self._apply(index, p.unpack(raw))
        return bytes(data[: 2 + size]), index

    def _apply(self, index: int, value: float) -> None:
        p = self.toc.params[index]
        if p.is_float and not (value == value and abs(value) != float("inf")):
            return  # a NaN or inf never reaches the simulated firmware
        p.value = value
        if p.on_set is not None:
            p.on_set(value)

    def misc(self, data: bytes) -> tuple[bytes | None, int | None]:
        if not data:
            return None, None
        cmd = data[0]
        if cmd == 0:  # SET_BY_NAME
            parts = bytes(data[1:]).split(b"\0", 2)
            if len(parts) < 3 or not parts[2]:
                return None, None
            group, name, rest = parts
            head = bytes([0]) + group + b"\0" + name + b"\0"
            try:
                full = f"{group.decode()}.{name.decode()}"
            except UnicodeDecodeError:
                return head + bytes([ENOENT]), None
            index = self.toc.by_name.get(full)
            if index is None:
                return head + bytes([ENOENT]), None
            p = self.toc.params[index]
            if p.readonly:
                return head + bytes([EACCES]), None
            if (rest[0] & 0x0F) != p.type_code:
                return head + bytes([EINVAL]), None
            size = PARAM_TYPES[p.type_code][1]
            raw = rest[1 : 1 + size]
            if len(raw) != size:
                return head + bytes([EINVAL]), None
            self._apply(index, p.unpack(raw))
            return head + bytes([0]), index
        if len(data) < 3:
            return None, None
        index = data[1] | (data[2] << 8)
        lo, hi = data[1], data[2]
        known = index < len(self.toc.params)
        persistent = known and self.toc.params[index].persistent
        if cmd in (2, 3, 4, 5, 7) and not persistent:
            return bytes([cmd, lo, hi, ENOENT]), None
        if cmd in (2, 3, 4, 5, 7):
            return self._persistent(cmd, self.toc.params[index], bytes([cmd, lo, hi])), None
        if cmd == 8:
            if not known or self.toc.params[index].readonly:
                return bytes([8, lo, hi, ENOENT]), None
            return bytes([8, lo, hi, 0]) + self.toc.params[index].pack_default(), None
        if cmd == 6:
            if not known:
                return bytes([6, lo, hi, 2]), None
            return bytes([6, lo, hi]) + self.toc.params[index].pack_default(), None
        return None, None

    @staticmethod
    def _persistent(cmd: int, p: ParamVar, head: bytes) -> bytes:
        """param_logic.c's extended-type and persistent-storage commands, on a persistent
        param: the type (V1: the flags alone; V2: status then flags), store the current value,
        its state (stored or not, the default, the stored value), clear it."""
        if cmd == 2:
            return head + bytes([EXTENDED_PERSISTENT])
        if cmd == 7:
            return head + bytes([0, EXTENDED_PERSISTENT])
        if cmd == 3:
            p.stored = p.value
            return head + bytes([0])
        if cmd == 5:
            p.stored = None
            return head + bytes([0])
        if p.stored is None:
            return head + bytes([0]) + p.pack_default()
        return head + bytes([1]) + p.pack_default() + p.pack_stored()

    def value_updated(self, index: int) -> bytes:
        """MISC VALUE_UPDATED push: the vehicle changed a param by itself."""
        return bytes([1, index & 0xFF, index >> 8]) + self.toc.params[index].pack()
