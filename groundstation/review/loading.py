"""Opening a recording for review, with one clear line for every way a file can be bad.

A review is run on whatever the operator points it at: a ``.part`` a crash left behind, a
file cut short by a full card, a CSV by mistake. Each gets a one-line ``ReviewInputError``
(a ``ValueError``) naming the file and the problem, never a traceback from deep inside the
MCAP reader. The checks read only the file's two ends and its summary, never the whole file.
"""

from __future__ import annotations

import os
from pathlib import Path

from groundstation.recording import naming
from groundstation.recording.reader import FlightLog, PartialRecordingError

MAGIC = b"\x89MCAP0\r\n"
"""The 8 bytes an MCAP file starts and (when finished) ends with."""


class ReviewInputError(ValueError):
    """A recording that cannot be reviewed; ``str()`` is the whole message, one line."""


def _recover_hint(path: Path) -> str:
    return f"run `groundstation recover {path}` to salvage it"


def check_file(path: Path) -> None:
    """Raise ``ReviewInputError`` unless ``path`` looks like a finished MCAP file."""
    if path.name.endswith(naming.PART_SUFFIX):
        raise ReviewInputError(f"{path}: unfinished recording (.part); {_recover_hint(path)}")
    if not path.exists():
        raise ReviewInputError(f"{path}: no such file")
    if path.is_dir():
        raise ReviewInputError(f"{path}: is a directory, not a recording")
    try:
        size = path.stat().st_size
        if size == 0:
            raise ReviewInputError(f"{path}: empty file (0 bytes), not a recording")
        with open(path, "rb") as f:
            head = f.read(len(MAGIC))
            if head != MAGIC:
                raise ReviewInputError(f"{path}: not an MCAP recording (wrong magic bytes)")
            if size < 2 * len(MAGIC):
                raise ReviewInputError(f"{path}: truncated ({size} bytes); {_recover_hint(path)}")
            f.seek(size - len(MAGIC), os.SEEK_SET)
            tail = f.read(len(MAGIC))
    except OSError as exc:
        raise ReviewInputError(f"{path}: cannot read: {exc.strerror or exc}") from None
    if tail != MAGIC:
        raise ReviewInputError(
            f"{path}: truncated or unfinished (no MCAP footer); {_recover_hint(path)}"
        )


def open_recording(path: str | Path) -> FlightLog:
    """A ``FlightLog`` for a finished recording, or a ``ReviewInputError`` saying why not."""
    p = Path(path)
    check_file(p)
    try:
        log = FlightLog(p)
    except PartialRecordingError as exc:
        raise ReviewInputError(f"{p}: corrupt (unreadable summary); {_recover_hint(p)}") from exc
    except OSError as exc:
        raise ReviewInputError(f"{p}: cannot read: {exc.strerror or exc}") from None
    except Exception as exc:  # the mcap reader's own errors on garbage lengths and records
        raise ReviewInputError(f"{p}: corrupt ({type(exc).__name__}); {_recover_hint(p)}") from None
    if not log.summary.channels:
        log.close()
        raise ReviewInputError(f"{p}: an MCAP file with no channels, not a flight recording")
    return log
