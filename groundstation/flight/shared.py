"""The flight's published state in shared memory, with a sequence number (a seqlock).

The flight process writes a :class:`FlightStatus` every tick; a UI in another process reads it
at its own frame rate without ever blocking the writer: the writer makes the sequence odd,
writes, makes it even; a reader retries while it is odd or changed under it. No lock is
shared between the processes, so a hung UI cannot stall the control loop
(docs/architecture.md, processes and threads).
"""

from __future__ import annotations

import contextlib
import struct
from dataclasses import fields
from multiprocessing import shared_memory
from typing import Any

from groundstation.flight.status import FlightStatus

_TEXT = {"state": 16, "phase": 16, "step_name": 48, "activity": 32, "failsafe": 64,
         "message": 160, "log_path": 256}


def _layout() -> tuple[str, list[tuple[str, str, int]]]:
    fmt = "<Q"  # the sequence number
    spec: list[tuple[str, str, int]] = []
    for f in fields(FlightStatus):
        default = getattr(FlightStatus(), f.name)
        if f.name in _TEXT:
            fmt += f"{_TEXT[f.name]}s"
            spec.append((f.name, "s", 1))
        elif isinstance(default, tuple):
            fmt += "d" * len(default)
            spec.append((f.name, "t", len(default)))
        elif isinstance(default, bool):
            fmt += "?"
            spec.append((f.name, "b", 1))
        elif isinstance(default, int):
            fmt += "q"
            spec.append((f.name, "i", 1))
        else:
            fmt += "d"
            spec.append((f.name, "d", 1))
    return fmt, spec


_FMT, _SPEC = _layout()
_BODY = struct.Struct(_FMT[0] + _FMT[2:])  # without the sequence number
_SEQ = struct.Struct("<Q")
SIZE = _SEQ.size + _BODY.size


def _encode(st: FlightStatus) -> tuple[Any, ...]:
    out: list[Any] = []
    for name, kind, n in _SPEC:
        v = getattr(st, name)
        if kind == "s":
            out.append(str(v).encode("utf-8", "replace")[: _TEXT[name]])
        elif kind == "t":
            out.extend(float(x) for x in tuple(v)[:n])
        elif kind == "b":
            out.append(bool(v))
        elif kind == "i":
            out.append(int(v))
        else:
            out.append(float(v))
    return tuple(out)


def _decode(values: tuple[Any, ...]) -> FlightStatus:
    kw: dict[str, Any] = {}
    i = 0
    for name, kind, n in _SPEC:
        if kind == "s":
            kw[name] = values[i].rstrip(b"\0").decode("utf-8", "replace")
            i += 1
        elif kind == "t":
            kw[name] = tuple(values[i:i + n])
            i += n
        else:
            kw[name] = values[i]
            i += 1
    return FlightStatus(**kw)


class SharedStatus:
    """One writer (the flight process), any number of readers."""

    def __init__(self, name: str | None = None, create: bool = False) -> None:
        self.shm = shared_memory.SharedMemory(name=name, create=create, size=SIZE if create else 0)
        self.name = self.shm.name
        self._seq = 0
        if create:
            self.shm.buf[:SIZE] = bytes(SIZE)

    def write(self, st: FlightStatus) -> None:
        buf = self.shm.buf
        self._seq += 1
        _SEQ.pack_into(buf, 0, 2 * self._seq - 1)  # odd: writing
        _BODY.pack_into(buf, _SEQ.size, *_encode(st))
        _SEQ.pack_into(buf, 0, 2 * self._seq)

    def read(self, retries: int = 1000) -> tuple[int, FlightStatus | None]:
        """(sequence, status); sequence 0 and None before the first write."""
        buf = self.shm.buf
        for _ in range(retries):
            s1 = _SEQ.unpack_from(buf, 0)[0]
            if s1 % 2:
                continue
            body = _BODY.unpack_from(buf, _SEQ.size)
            s2 = _SEQ.unpack_from(buf, 0)[0]
            if s1 == s2:
                return s1 // 2, (_decode(body) if s1 else None)
        return -1, None

    def close(self) -> None:
        self.shm.close()

    def unlink(self) -> None:
        with contextlib.suppress(FileNotFoundError):
            self.shm.unlink()
