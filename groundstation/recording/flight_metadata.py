"""What a recording says about its flight: the ``flight`` metadata record written first.

Every value is a string (MCAP metadata is a string map): the flight's id and mission, the
UTC start, the host, the versions of the ground station and of the libraries that shape the
bytes (cflib, mcap, Python), the clock origins that map log times back to wall time
(docs/recording.md, the time base), the SHA-256 of the mission file's text, and whatever the
flight adds (URI, controller, seed, ...), which wins over the defaults. A ``sim://`` URI's
settings (the simulated vehicle and world: an evaluation's randomised scenario) are each
recorded as ``sim_<key>``, and its ``seed`` is the flight's ``seed`` when the flight gave none.
"""

from __future__ import annotations

import hashlib
import platform
import socket
import sys
import time
from collections.abc import Mapping
from importlib import metadata as importlib_metadata
from urllib.parse import parse_qsl, urlsplit

from groundstation import __version__
from groundstation.recording.timebase import TimeBase


def _version(dist: str) -> str:
    try:
        return importlib_metadata.version(dist)
    except importlib_metadata.PackageNotFoundError:
        return "not installed"


def flight_metadata(flight_id: str, mission_name: str, timebase: TimeBase,
                    mission_text: str | None, extra: Mapping[str, object]) -> dict[str, str]:
    """The ``flight`` metadata record of one recording."""
    info = {
        "flight_id": flight_id,
        "mission": mission_name,
        "start_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime(timebase.wall0_ns // 10**9)),
        "host": socket.gethostname(),
        "groundstation": __version__,
        "cflib": _version("cflib"),
        "mcap": _version("mcap"),
        "python": sys.version.split()[0],
        "platform": platform.platform(),
        "clock_wall0_ns": str(timebase.wall0_ns),
        "clock_mono0_ns": str(timebase.mono0_ns),
    }
    if mission_text is not None:
        info["mission_sha256"] = hashlib.sha256(mission_text.encode()).hexdigest()
    info.update({str(k): str(v) for k, v in extra.items()})
    sim = sim_settings(info.get("uri", ""))
    info.update({f"sim_{k}": v for k, v in sim.items()})
    if not info.get("seed") and "seed" in sim:
        info["seed"] = sim["seed"]
    return info


def sim_settings(uri: str) -> dict[str, str]:
    """The settings of a ``sim://`` URI (``seed``, ``mass_kg``, ``wall_x``, …); {} for
    another URI."""
    if not uri.startswith("sim://"):
        return {}
    return dict(parse_qsl(urlsplit(uri).query, keep_blank_values=True))
