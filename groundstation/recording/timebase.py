"""One host clock for every record: epoch nanoseconds that never jump.

``log_time = wall0 + (monotonic − mono0)``, anchored once per flight: Foxglove shows real dates,
and an NTP step during a flight cannot reorder or stretch it (docs/recording.md, the file).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field


@dataclass(frozen=True)
class TimeBase:
    wall0_ns: int = field(default_factory=time.time_ns)
    mono0_ns: int = field(default_factory=time.monotonic_ns)

    def now_ns(self) -> int:
        """Host log time (ns since the Unix epoch) of this instant."""
        return self.wall0_ns + (time.monotonic_ns() - self.mono0_ns)


def stamp(log_time_ns: int) -> dict[str, int]:
    """Foxglove's time object: ``{sec, nsec}`` (never a bare ns integer: JSON loses it)."""
    sec, nsec = divmod(int(log_time_ns), 1_000_000_000)
    return {"sec": sec, "nsec": nsec}
