"""Re-fly a recorded flight with another controller: "would PID have done better?"

The recording holds everything the flight depended on: the mission YAML (attached, with its
SHA-256), and in the ``flight`` metadata the full ``sim://`` URI (profile, scene, wall,
friction, wind, faults such as ``loss``/``latency_ms``, the seed) and the ``--seed``. The
re-fly takes the mission from the recording, not from a file that may have changed since, and
the fake's settings from the URI, with a fresh vehicle id and the speed asked for now. Only the
controller differs, so the two recordings compare like for like (same seed: same sensor noise,
wind and faults, until the controllers' different commands make the flights diverge).

A hardware flight (``radio://``, ``usb://``, ``udp://``) cannot be re-flown: its world is not
in the file.
"""

from __future__ import annotations

from pathlib import Path
from urllib.parse import parse_qsl, urlencode

from controllers.config import KINDS
from groundstation.flight.api import fly
from groundstation.flight.status import FlightResult
from groundstation.flight.uri import SIM_SCHEME, is_sim
from groundstation.recording.reader import FlightLog
from groundstation.review.recorded import flight_info, recorded_mission

_NOT_REPLAYED = ("speed",)
"""URI keys the re-fly sets itself (the speed is the caller's choice, not the recording's)."""


def refly_uri(recorded_uri: str) -> str:
    """The recorded ``sim://`` URI without its vehicle id and speed, so that the flight gets a
    fresh vehicle and the speed asked for, and keeps every scene and fault key."""
    if not is_sim(recorded_uri):
        raise ValueError(
            f"a re-fly needs a sim:// recording; this flight was flown on {recorded_uri!r} "
            "(a hardware flight's world is not in the file)")
    query = recorded_uri[len(SIM_SCHEME):].partition("?")[2]
    keep = [(k, v) for k, v in parse_qsl(query, keep_blank_values=True) if k not in _NOT_REPLAYED]
    return f"{SIM_SCHEME}?{urlencode(keep)}" if keep else SIM_SCHEME


def rerun(log_path: str | Path, controller: str, speed: str = "max",
          log_dir: str | Path | None = None, *, in_process: bool = False
          ) -> tuple[FlightResult, Path]:
    """Fly the recorded mission again on the fake with ``controller`` (fl | pid | chnn).

    Records into ``log_dir`` (default: the original's directory) and returns the result and
    the new recording's path. Raises ValueError for a hardware recording, an unknown
    controller, a recording without its mission, or a flight that left no recording.
    ``in_process=True`` flies in this process (tests, lockstep scripts); the default flies in
    a process of its own, as ``groundstation fly`` does.
    """
    if controller not in KINDS:
        raise ValueError(f"--controller must be one of {', '.join(KINDS)}, got {controller!r}")
    src = Path(log_path)
    with FlightLog(src) as log:
        info = flight_info(log)
        uri = info.get("uri", "")
        if not uri:
            raise ValueError(f"{src}: the recording has no flight URI in its metadata")
        new_uri = refly_uri(uri)
        mission = recorded_mission(log)
    seed_text = info.get("seed", "")
    seed = int(seed_text) if seed_text.strip().lstrip("-").isdigit() else None
    out_dir = Path(log_dir) if log_dir is not None else src.parent
    result = fly(mission, uri=new_uri, speed=speed, seed=seed, controller=controller,
                 log_dir=out_dir, in_process=in_process)
    if not result.log_path:
        raise ValueError(f"the re-fly left no recording: {result.reason}")
    return result, Path(result.log_path)
