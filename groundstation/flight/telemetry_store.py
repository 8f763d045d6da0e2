"""The latest telemetry, written by cflib's packet thread and read by the control loop.

cflib calls the log callbacks on its incoming-packet thread, which must never block or compute
(docs/architecture.md, processes and threads); :meth:`TelemetryStore.on_block` only decodes
the values into a dict and stamps them. The loop takes a :meth:`snapshot` at the start of
every tick: a consistent copy, never a view that changes under it.

Crazyflie time: log packets carry a 24-bit millisecond timestamp since boot. :class:`CfTimeMap`
unwraps it and maps it onto the host clock with the smallest observed (host − CF) offset, i.e.
the packet that travelled fastest, so radio and scheduling delays do not bias the mapping.
"""

from __future__ import annotations

import threading
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field

CF_TIME_WRAP_MS = 1 << 24
_NO_NAMES: frozenset[str] = frozenset()


class CfTimeMap:
    """Crazyflie ms-since-boot (24-bit, wrapping) → host clock ns."""

    def __init__(self) -> None:
        self._last_raw: int | None = None
        self._wraps = 0
        self.offset_ns: int | None = None
        """host_ns − cf_ns of the fastest packet so far."""

    def unwrap_ms(self, raw_ms: int) -> int:
        raw = int(raw_ms) % CF_TIME_WRAP_MS
        if self._last_raw is not None and raw < self._last_raw - CF_TIME_WRAP_MS // 2:
            self._wraps += 1
        self._last_raw = raw
        return raw + self._wraps * CF_TIME_WRAP_MS

    def observe(self, raw_ms: int, host_rx_ns: int) -> int:
        """Record one packet; returns its unwrapped CF time in ms."""
        cf_ms = self.unwrap_ms(raw_ms)
        offset = host_rx_ns - cf_ms * 1_000_000
        if self.offset_ns is None or offset < self.offset_ns:
            self.offset_ns = offset
        return cf_ms

    def to_host_ns(self, cf_ms: int) -> int | None:
        """Host time at which the Crazyflie took a sample stamped ``cf_ms`` (unwrapped)."""
        if self.offset_ns is None:
            return None
        return cf_ms * 1_000_000 + self.offset_ns


@dataclass(slots=True)
class BlockStamp:
    """A block's latest sample (a record nobody changes: not frozen, one is built for every
    packet)."""

    cf_ms: int
    """Crazyflie time of the sample (unwrapped ms since boot)."""
    host_rx_ns: int
    """Host clock when cflib delivered it."""
    count: int
    """Samples of this block received so far."""


@dataclass(slots=True)
class TelemetrySnapshot:
    """The store at one instant (a record nobody changes: not frozen, one is taken every
    tick)."""

    values: dict[str, float]
    """Latest value of every variable, by its firmware name, in the unit the plan decodes to."""
    stamps: dict[str, BlockStamp]
    """Per log block: when its latest sample was taken and received."""
    seq: int
    """Samples received in total (all blocks)."""
    taken_ns: int
    cf_offset_ns: int | None = None
    blocks_of: dict[str, str] = field(default_factory=dict)
    """Variable → the block that carries it (shared between snapshots: read only)."""

    def get(self, name: str, default: float | None = None) -> float | None:
        return self.values.get(name, default)

    def has(self, *names: str) -> bool:
        return all(n in self.values for n in names)

    def age_ms(self, block: str) -> float:
        """Time since the block's latest sample arrived (inf if none yet)."""
        s = self.stamps.get(block)
        if s is None:
            return float("inf")
        return (self.taken_ns - s.host_rx_ns) / 1e6

    def age_of_ms(self, name: str) -> float:
        block = self.blocks_of.get(name)
        return float("inf") if block is None else self.age_ms(block)


Decoder = Callable[[Mapping[str, float]], Mapping[str, float]]


class TelemetryStore:
    """Latest sample per variable plus CF and host time per block; thread-safe."""

    def __init__(self, now_ns: Callable[[], int]) -> None:
        self._now_ns = now_ns
        self._lock = threading.Lock()
        self._values: dict[str, float] = {}
        self._stamps: dict[str, BlockStamp] = {}
        self._blocks_of: dict[str, str] = {}
        """Variable → the block that carries it; replaced, never changed in place, so that a
        snapshot can share it."""
        self._names_of: dict[str, frozenset[str]] = {}
        """Block → the variables it has carried."""
        self._seq = 0
        self._overrides: dict[str, float] = {}
        self.time_map = CfTimeMap()
        self._listeners: list[Callable[[str, int, int, Mapping[str, float]], None]] = []
        self.trigger = "stateEstimate.x"
        """The variable whose arrival wakes the control loop (see :attr:`fresh`)."""
        self.fresh = threading.Event()
        """Set when a sample carrying :attr:`trigger` arrives; the loop clears it."""
        self.trigger_rx_ns = 0
        """Host time the latest trigger sample arrived."""

    def add_listener(self, fn: Callable[[str, int, int, Mapping[str, float]], None]) -> None:
        """``fn(block, cf_ms, host_rx_ns, values)`` after each sample (e.g. the recorder); it
        runs on cflib's thread, so it must be as cheap as a queue append."""
        self._listeners.append(fn)

    def on_block(self, block: str, raw_cf_ms: int, values: Mapping[str, float]) -> None:
        """One decoded log-block sample (cflib's thread)."""
        rx = self._now_ns()
        with self._lock:
            cf_ms = self.time_map.observe(raw_cf_ms, rx)
            self._values.update(values)
            if not values.keys() <= self._names_of.get(block, _NO_NAMES):
                self._note_names(block, values)
            prev = self._stamps.get(block)
            self._stamps[block] = BlockStamp(cf_ms, rx, (prev.count if prev else 0) + 1)
            self._seq += 1
            if self.trigger in values:
                self.trigger_rx_ns = rx
                if not self.fresh.is_set():  # set() notifies under a lock even when set
                    self.fresh.set()
        for fn in self._listeners:
            fn(block, cf_ms, rx, values)

    def _note_names(self, block: str, values: Mapping[str, float]) -> None:
        """``block`` carries names it has not carried before (its first sample, mostly)."""
        self._names_of[block] = self._names_of.get(block, _NO_NAMES).union(values)
        self._blocks_of = {**self._blocks_of, **dict.fromkeys(values, block)}

    def inject(self, name: str, value: float | None) -> None:
        """Fault injection: every snapshot reads ``value`` for ``name`` (e.g. a NaN) until it
        is injected again with None. Samples keep arriving underneath."""
        with self._lock:
            if value is None:
                self._overrides.pop(name, None)
            else:
                self._overrides[name] = value

    def snapshot(self) -> TelemetrySnapshot:
        with self._lock:
            values = dict(self._values)
            if self._overrides:
                values.update(self._overrides)
            return TelemetrySnapshot(
                values, dict(self._stamps), self._seq, self._now_ns(),
                self.time_map.offset_ns, self._blocks_of,
            )
