"""A recording's summary for the review screen: duration, outcome, phases, events, and the
z / x / pitch traces against their references, read with :class:`FlightLog`.

The numbers come from :mod:`groundstation.review` (the same summary and metrics as
``groundstation review``); this module only shapes them for the screen. It is pure (no
Textual) so the review screen runs it in a worker thread and the tests call it directly.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from groundstation.criteria.display import label
from groundstation.recording import FlightLog
from groundstation.review import ReviewInputError, open_recording
from groundstation.review.format import format_metrics
from groundstation.review.summary import review

MAX_POINTS = 2000
"""Traces are decimated to this many points (a screen shows a few hundred columns)."""


@dataclass
class RecordingSummary:
    path: str
    ok: bool = True
    error: str = ""
    mission: str = ""
    start_utc: str = ""
    outcome: str = ""
    """The recorder's flight_end reason (completed, failed, estop) and the flight's own."""
    duration_s: float = 0.0
    messages: int = 0
    dropped: int = 0
    topics: dict[str, int] = field(default_factory=dict)
    phases: list[str] = field(default_factory=list)
    """Each step's start and end, in order, with the mission time."""
    events: list[str] = field(default_factory=list)
    """Failsafes, e-stops, warnings: what an operator looks for first."""
    series: dict[str, np.ndarray] = field(default_factory=dict)
    """t (s from the start), z, z_ref, x, x_ref, pitch, pitch_ref (deg)."""
    metrics: list[str] = field(default_factory=list)
    """The review's metrics as text lines (tracking, perch, controller, truth)."""

    def lines(self) -> list[str]:
        if not self.ok:
            return [f"{self.path}", f"  {self.error}"]
        out = [f"{Path(self.path).name}",
               f"mission {self.mission}  started {self.start_utc}",
               f"outcome {self.outcome}",
               f"duration {self.duration_s:.1f} s, {self.messages} messages "
               f"({self.dropped} dropped) on {len(self.topics)} topics"]
        out.append("phases:")
        out.extend(f"  {p}" for p in self.phases or ["(none recorded)"])
        out.append("events:")
        out.extend(f"  {e}" for e in self.events or ["(none)"])
        out.extend(self.metrics)
        return out


def list_recordings(log_dir: str | Path) -> list[Path]:
    """Recordings in ``log_dir``, newest first (unfinished ``.part`` files included)."""
    d = Path(log_dir)
    if not d.is_dir():
        return []
    files = [p for p in d.iterdir() if p.name.endswith((".mcap", ".mcap.part"))]
    return sorted(files, key=lambda p: (p.stat().st_mtime, p.name), reverse=True)


def _pitch_deg(qx: np.ndarray, qy: np.ndarray, qz: np.ndarray, qw: np.ndarray) -> np.ndarray:
    s = np.clip(2.0 * (qw * qy - qz * qx), -1.0, 1.0)
    return np.degrees(np.arcsin(s))


def _decimate(t: np.ndarray, *cols: np.ndarray) -> tuple[np.ndarray, ...]:
    if len(t) <= MAX_POINTS:
        return (t, *cols)
    idx = np.linspace(0, len(t) - 1, MAX_POINTS).astype(int)
    return (t[idx], *(c[idx] for c in cols))


def summarise_recording(path: str | Path) -> RecordingSummary:
    """Read one recording; problems become ``ok=False`` with the reason, never an exception."""
    path = Path(path)
    out = RecordingSummary(str(path))
    try:
        log = open_recording(path)
        with log:
            summary, metrics = review(log)
            stats = log.summary.statistics
            t0 = stats.message_start_time if stats is not None and stats.message_count else None
            out.series = _series(log, t0)
    except ReviewInputError as exc:
        out.ok = False
        out.error = str(exc)
        return out
    out.mission = summary["mission"]
    out.start_utc = summary["start_utc"]
    out.topics = summary["topics"]
    out.messages = summary["messages"]
    out.dropped = summary["dropped"]
    out.duration_s = summary["duration_s"]
    out.outcome = summary["end_reason"] + (f": {summary['result']}" if summary["result"] else "")
    for st in summary["steps"]:
        out.phases.append(f"{st['start_s']:6.1f} s  {st['name']} start")
        if st["end_s"] is not None:
            crit = (f" (criteria failed: {', '.join(label(c) for c in st['failed_criteria'])})"
                    if st["failed_criteria"] else "")
            out.phases.append(f"{st['end_s']:6.1f} s  {st['name']} {st['outcome']}{crit}")
    for ev in summary["events"]:
        t = f"{ev['t_s']:6.1f} s  " if ev["t_s"] is not None else ""
        out.events.append(f"{t}{ev['kind']}: {ev['detail']}")
    out.metrics = format_metrics(metrics).splitlines()
    return out


def _series(log: FlightLog, t0: int | None) -> dict[str, np.ndarray]:
    pose = log.columns("/cf/pose")
    ref = log.columns("/reference")
    if len(pose["log_time_ns"]) == 0 or t0 is None:
        return {}
    t = (pose["log_time_ns"] - t0) / 1e9
    z = pose["pose.position.z"]
    x = pose["pose.position.x"]
    pitch = _pitch_deg(pose["pose.orientation.x"], pose["pose.orientation.y"],
                       pose["pose.orientation.z"], pose["pose.orientation.w"])
    if len(ref["log_time_ns"]):
        tr = (ref["log_time_ns"] - t0) / 1e9
        z_ref = np.interp(t, tr, ref["r.z"])
        x_ref = np.interp(t, tr, ref["r.x"])
        p_ref = np.degrees(np.interp(t, tr, ref["theta_d_rad"]))
    else:
        z_ref = x_ref = p_ref = np.full_like(t, math.nan)
    t, z, z_ref, x, x_ref, pitch, p_ref = _decimate(t, z, z_ref, x, x_ref, pitch, p_ref)
    return {"t": t, "z": z, "z_ref": z_ref, "x": x, "x_ref": x_ref, "pitch": pitch,
            "pitch_ref": p_ref}


def default_log_dir() -> Path:
    """Where recordings land: ``$GROUNDSTATION_LOG_DIR`` or ``logs/`` (as the CLI)."""
    return Path(os.environ.get("GROUNDSTATION_LOG_DIR", "logs"))
