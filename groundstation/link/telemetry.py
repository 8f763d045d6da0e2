"""A log block as the recorder and the planner describe it: a name, a period, and its
variables with their cflib types (what ``Recorder.add_log_block`` takes).

The blocks a flight asks for are not written by hand: :mod:`groundstation.link.log_plan`
packs the flight's needs into the fewest blocks the firmware allows (``plan_for(cf)``: 3
blocks, 210 packets/s, using int16 ``stateEstimateZ.*`` and FP16 where their precision
suffices), and ``LogPlan.telemetry_blocks()`` gives these records for them.
"""

from __future__ import annotations

from dataclasses import dataclass

LOG_TYPE_SIZES = {"uint8_t": 1, "int8_t": 1, "uint16_t": 2, "int16_t": 2, "uint32_t": 4,
                  "int32_t": 4, "float": 4, "FP16": 2}


@dataclass(frozen=True)
class TelemetryBlock:
    name: str
    period_ms: int
    variables: tuple[tuple[str, str], ...]
    """(``group.name``, cflib C type) in the order of the packet."""

    @property
    def size_bytes(self) -> int:
        return sum(LOG_TYPE_SIZES[t] for _, t in self.variables)
