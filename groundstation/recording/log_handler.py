"""Ground-station Python logging into a recording's ``/log`` (``foxglove.Log`` levels)."""

from __future__ import annotations

import logging
from typing import TYPE_CHECKING, ClassVar

from groundstation.recording.timebase import stamp

if TYPE_CHECKING:
    from groundstation.recording.recorder import Recorder

LOG_LEVELS = {"debug": 1, "info": 2, "warning": 3, "error": 4, "fatal": 5}
"""``foxglove.Log`` levels by name."""


class RecorderLogHandler(logging.Handler):
    """Ground-station Python logging to ``/log`` (DEBUG→1 … CRITICAL→5)."""

    LEVELS: ClassVar[dict[int, str]] = {
        logging.DEBUG: "debug", logging.INFO: "info", logging.WARNING: "warning",
        logging.ERROR: "error", logging.CRITICAL: "fatal",
    }

    def __init__(self, recorder: Recorder, level: int = logging.INFO) -> None:
        super().__init__(level)
        self.recorder = recorder

    def emit(self, record: logging.LogRecord) -> None:
        try:
            t = self.recorder.timebase.now_ns()  # handlers run synchronously: now is when
            level = LOG_LEVELS[self.LEVELS.get(record.levelno, "info")]
            self.recorder.record("/log", {
                "timestamp": stamp(t), "level": level, "message": record.getMessage(),
                "name": record.name, "file": record.pathname, "line": max(0, record.lineno or 0),
            }, t)
        except Exception:  # logging must never raise into the caller
            self.handleError(record)
