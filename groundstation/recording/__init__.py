"""Flight recording: every sample, command, controller internal, event and operator key of a
flight in one crash-safe MCAP file that Foxglove and PlotJuggler open (docs/recording.md)."""

from groundstation.recording.log_handler import RecorderLogHandler
from groundstation.recording.reader import FlightLog, PartialRecordingError
from groundstation.recording.recorder import Recorder, RecorderStats
from groundstation.recording.salvage import RecoveryResult, find_leftovers, recover
from groundstation.recording.timebase import TimeBase

__all__ = [
    "FlightLog",
    "PartialRecordingError",
    "Recorder",
    "RecorderLogHandler",
    "RecorderStats",
    "RecoveryResult",
    "TimeBase",
    "find_leftovers",
    "recover",
]
