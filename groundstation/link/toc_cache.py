"""Where cflib keeps a Crazyflie's log and param TOCs between connections.

Without a cache directory cflib downloads both tables of contents on every connection, item
by item (seconds over the radio), and warns that it could not save them. cfclient keeps such
a cache; so do we, for hardware (``radio://``, ``usb://``, ``udp://``): the files are named
by each TOC's CRC, which the firmware computes over the TOC itself, so a cached TOC is used
only for the firmware that produced it. ``sim://`` builds its TOC in-process and answers at
once: no cache there, which keeps lockstep flights independent of what ran before.
"""

from __future__ import annotations

import logging
import os
from pathlib import Path

CFLIB_TOC_LOGGER = "cflib.crazyflie.toccache"
_UNCACHED = "Could not save cache, no writable directory"


def default_dir() -> Path:
    """``$XDG_CACHE_HOME/groundstation/toc`` (``~/.cache/groundstation/toc`` by default)."""
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "groundstation" / "toc"


def cache_dir(simulated: bool, configured: str | None = None) -> str | None:
    """The directory to give ``Crazyflie(rw_cache=...)``: None for ``sim://``, for
    ``configured == ""`` (off), or when the directory cannot be made writable; else
    ``configured`` or :func:`default_dir`, created if missing."""
    if simulated or configured == "":
        return None
    path = Path(configured) if configured else default_dir()
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError:
        return None
    return str(path) if os.access(path, os.W_OK) else None


class _DropUncachedWarning(logging.Filter):
    """cflib's "no writable directory" warning, for a connection that has no cache on
    purpose (it says nothing then, on every connection)."""

    def filter(self, record: logging.LogRecord) -> bool:
        return record.getMessage() != _UNCACHED


_FILTER = _DropUncachedWarning()


def quiet_uncached_warning() -> None:
    """Install the filter on cflib's TOC cache logger (once; other warnings pass)."""
    logger = logging.getLogger(CFLIB_TOC_LOGGER)
    if _FILTER not in logger.filters:
        logger.addFilter(_FILTER)
