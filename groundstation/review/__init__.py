"""Offline review of flight recordings: open a recording safely, summarise it,
compute its tracking / perch / controller metrics, export CSV and compare flights.

Everything here streams over the file chunk by chunk (an hour at full telemetry rate is a
third of a gigabyte), so the same functions serve the CLI, the TUI's review screen and the
benchmark. No Textual and no matplotlib here: the figure lives in ``figures.py``, imported
only when asked for.
"""

from __future__ import annotations

from groundstation.review.loading import ReviewInputError, open_recording

__all__ = ["ReviewInputError", "open_recording"]
