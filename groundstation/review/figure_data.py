"""The series and the timeline the flight's figure draws (:mod:`groundstation.review.figures`),
streamed once from a recording, without matplotlib: the process that reads them need not
import it (``review --png`` draws in another: :mod:`groundstation.review.figure_job`).

Times are seconds of mission time (t = 0 at the first mission event); positions in m, angles
in rad, forces in N, torques in N·m, as the paper's figure has them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from groundstation.recording.reader import FlightLog
from groundstation.review import accumulate
from groundstation.review.scan import Batch

G = 9.81
TOPICS = ("/cf/pose", "/reference", "/controller/state", "/mission/event", "/safety/estop",
          "/sim/truth")

MARKED_EVENTS = ("touch", "perched", "failsafe", "estop", "timeout", "abort")
"""The events marked on every panel (the mission's, and the e-stops)."""


@dataclass
class _Series:
    """One time series being streamed in: host times (ns) and values."""

    t_ns: list[int] = field(default_factory=list)
    values: dict[str, list[float]] = field(default_factory=dict)

    def add(self, t_ns: int, **values: float) -> None:
        self.t_ns.append(t_ns)
        for key, value in values.items():
            self.values.setdefault(key, []).append(value)

    def arrays(self, t0_ns: int) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        t = (np.asarray(self.t_ns, dtype=np.int64) - t0_ns) / 1e9
        return t, {k: np.asarray(v, dtype=np.float64) for k, v in self.values.items()}


@dataclass
class FigureData:
    """Everything the figure draws, in seconds of mission time."""

    t0_ns: int
    series: dict[str, tuple[np.ndarray, dict[str, np.ndarray]]]
    phases: list[tuple[float, float, str]]
    steps: list[tuple[float, str]]
    events: list[tuple[float, str, str]]
    """(t, kind, detail) for the kinds of :data:`MARKED_EVENTS`."""
    title: str
    weight_n: float


def _num(value: Any) -> float:
    return float(value) if isinstance(value, int | float) and not isinstance(value, bool) \
        else math.nan


def _pitch_from_quaternion(q: dict[str, Any]) -> float:
    """The project's pitch (nose down > 0) of a Foxglove (x, y, z, w) quaternion, the inverse
    of ``groundstation.geometry.quaternion_from_euler`` (Z-Y-X)."""
    x, y, z, w = (_num(q.get(k)) for k in ("x", "y", "z", "w"))
    s = 2.0 * (w * y - z * x)
    return math.asin(max(-1.0, min(1.0, s)))


class FigureAcc:
    """The figure's series and timeline as an accumulator (:mod:`groundstation.review.accumulate`):
    fed in the same pass as the summary and the metrics, so ``review --png`` decompresses and
    decodes every chunk once. :meth:`result` gives the :class:`FigureData`; t = 0 is the
    mission's first event (the first step's start), else the first message."""

    topics = TOPICS

    def __init__(self, log: FlightLog) -> None:
        # here, not at the top: the mission's model (pydantic) is not needed to draw, and a
        # process that only draws (review.figure_job) need not import it
        from groundstation.review.recorded import vehicle_model

        self._log = log
        self._vehicle = vehicle = vehicle_model(log)
        self._jy = float(vehicle.inertia_kgm2[1])
        self._arm_axis = float(vehicle.arm_m) / math.sqrt(2.0)
        self._est, self._ref, self._ctl, self._truth = _Series(), _Series(), _Series(), _Series()
        self._raw_events: list[tuple[int, dict[str, Any]]] = []
        self._estops: list[tuple[int, str]] = []
        self._first_ns: int | None = None
        self._last_ns = 0
        self._result: FigureData | None = None

    def feed(self, batch: Batch) -> None:
        topic = batch.topic
        times = batch.times.tolist()
        if times:
            first = self._first_ns
            self._first_ns = times[0] if first is None else min(first, times[0])
            self._last_ns = max(self._last_ns, times[-1])
        est, ref, ctl, truth = self._est, self._ref, self._ctl, self._truth
        for t, d in zip(times, batch.data, strict=True):
            if topic == "/cf/pose":
                pose = d.get("pose", {})
                p = pose.get("position", {})
                est.add(t, x=_num(p.get("x")), y=_num(p.get("y")), z=_num(p.get("z")),
                        pitch=_pitch_from_quaternion(pose.get("orientation", {})))
            elif topic == "/reference":
                r = d.get("r", {})
                ref.add(t, x=_num(r.get("x")), y=_num(r.get("y")), z=_num(r.get("z")),
                        theta_d=_num(d.get("theta_d_rad", 0.0)))
            elif topic == "/controller/state":
                theta = d.get("channels", {}).get("theta")
                tau = self._jy * _num(theta.get("u")) if isinstance(theta, dict) else math.nan
                couple = _num(d.get("pivot_couple_nm", 0.0))
                if couple == couple and couple != 0.0:  # rate mode: the couple asked
                    tau = couple
                ctl.add(t, u1=_num(d.get("u1_n")), tau=tau)
            elif topic == "/sim/truth":
                f = d.get("motor_thrust_n") or [math.nan] * 4
                tau = (self._arm_axis * (-f[0] + f[1] + f[2] - f[3]) if len(f) == 4
                       else math.nan)
                truth.add(t, x=_num(d.get("x_m")), y=_num(d.get("y_m")), z=_num(d.get("z_m")),
                          pitch=_num(d.get("pitch_rad")), tau=_num(tau),
                          thrust=_num(sum(f)) if len(f) == 4 else math.nan)
            elif topic == "/mission/event":
                self._raw_events.append((t, d))
            elif topic == "/safety/estop":
                self._estops.append((t, f"{d.get('source', '')}: {d.get('reason', '')}"))

    def result(self) -> FigureData:
        """The figure's data (built once: the pass and its reader may both ask)."""
        if self._result is None:
            self._result = self._build()
        return self._result

    def _build(self) -> FigureData:
        from groundstation.review.recorded import flight_info

        log = self._log
        raw_events = sorted(self._raw_events, key=lambda e: e[0])
        estops = sorted(self._estops)
        t0 = next((t for t, _ in raw_events), self._first_ns or 0)
        phases, steps, events = _timeline(raw_events, estops, t0, self._last_ns)
        info = flight_info(log)
        end = log.metadata().get("flight_end", {}).get("reason", "")
        title = (f"{info.get('mission', log.path.stem)} · {info.get('controller', '?')} · "
                 f"{_short_uri(info.get('uri', ''))}"
                 + (f" · seed {info['seed']}" if info.get("seed") else "")
                 + (f" · {end}" if end else ""))
        return FigureData(
            t0_ns=t0,
            series={"est": self._est.arrays(t0), "ref": self._ref.arrays(t0),
                    "ctl": self._ctl.arrays(t0), "truth": self._truth.arrays(t0)},
            phases=phases, steps=steps, events=events, title=title,
            weight_n=float(self._vehicle.mass_kg) * G,
        )


def load_figure_data(log: FlightLog) -> FigureData:
    """The figure's data from its own pass over the recording (``review --png`` feeds a
    :class:`FigureAcc` in the review's pass instead)."""
    (data,) = accumulate.run(log, FigureAcc(log))
    return data


def _short_uri(uri: str) -> str:
    """``sim://flight-123-abc?profile=paper&…`` → ``sim://?profile=paper&…`` (the vehicle id
    is a per-process name, noise in a title)."""
    if uri.startswith("sim://") and "?" in uri:
        return "sim://?" + uri.split("?", 1)[1].replace("&speed=lockstep", "")
    return uri


def _timeline(raw: list[tuple[int, dict[str, Any]]], estops: list[tuple[int, str]],
              t0: int, last_ns: int
              ) -> tuple[list[tuple[float, float, str]], list[tuple[float, str]],
                         list[tuple[float, str, str]]]:
    """Phase spans (from each event's ``phase``), step starts and the marked events."""
    def sec(t: int) -> float:
        return (t - t0) / 1e9

    phases: list[tuple[float, float, str]] = []
    steps: list[tuple[float, str]] = []
    events: list[tuple[float, str, str]] = []
    current, since = "", t0
    for t, d in raw:
        phase = str(d.get("phase") or "")
        if phase and phase != current:
            if current:
                phases.append((sec(since), sec(t), current))
            current, since = phase, t
        kind = str(d.get("event", ""))
        if kind == "start" and d.get("step_name"):
            steps.append((sec(t), str(d["step_name"])))
        if kind in MARKED_EVENTS:
            events.append((sec(t), kind, str(d.get("detail", ""))))
    if current:
        phases.append((sec(since), sec(max(last_ns, since)), current))
    events.extend((sec(t), "estop", why) for t, why in estops)
    events.sort()
    return phases, steps, events
