"""The published state survives the trip through shared memory, and readers see whole writes."""

from __future__ import annotations

from groundstation.flight.shared import SharedStatus
from groundstation.flight.status import FlightStatus


def test_a_written_status_reads_back_equal():
    w = SharedStatus(create=True)
    try:
        r = SharedStatus(w.name)
        assert r.read() == (0, None)
        st = FlightStatus(state="flying", t_s=3.5, phase="perch", step_name="perch",
                          pos_m=(1.0, 0.5, 1.5), perched=True, overruns=2, message="é ok")
        w.write(st)
        seq, got = r.read()
        assert seq == 1 and got == st
        r.close()
    finally:
        w.close()
        w.unlink()
