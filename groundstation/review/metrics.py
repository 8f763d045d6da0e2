"""Flight metrics from a recording: tracking per phase and step, the perch, the controller's
adaptation, and the estimate against the simulator's truth.

Definitions (the tests recompute each from the raw messages):

- **tracking**: per tick, error = reference − estimate, the reference from ``/reference``
  and the estimate from ``/cf/pose`` (what the controller saw, range-aided and re-anchored)
  at the same log time. Per group (phase, step) and axis: RMSE and max |error|; pitch
  (θd − θ) only in the ``perch`` phase, where θd means something.
- **perch** (each ``perch`` or ``pose_change`` step): time from the step's start to the first
  ``contact`` and to the ``touch``; ``hold_s`` from ``perched`` (a pose change: its start) to
  the step's end or the first contact loss; ``slip_m``: the z drop of the estimate over the
  hold (its z at the start of the hold minus its lowest z in it: while perched the estimate
  is good again, while pitching on the wall the down ranger sees the wall and it reads
  decimetres off); ``slip_truth_m``: the largest z drop of the truth in one contact interval
  (``contact``/``touch`` → ``contact_lost``), i.e. its z at the interval's start minus its
  lowest z, the pitch-up's slip included; the pitch
  error θ − θd over the hold (RMS, max |·|, last); ``contact_losses`` in the step.
- **controller** (``/controller/state``), per channel: ‖Ŵ‖ first, last, max, mean and eleven
  samples evenly over the flight; time saturated and frozen: each sample's flag held until
  the next sample.
- **estimate_vs_truth** (``/sim/truth``, simulated flights): RMSE and max |·| per axis of
  estimate − truth on the same ticks.
"""

from __future__ import annotations

import math
from typing import Any, TypedDict

import numpy as np

from groundstation.criteria.tracking import rmse
from groundstation.mission.executor import EventKind
from groundstation.mission.model import StepKind
from groundstation.mission.phases import MissionPhase
from groundstation.recording.reader import FlightLog
from groundstation.review import accumulate
from groundstation.review.events import Event, steps_from_events
from groundstation.review.scan import Batch, start_time_ns
from groundstation.review.series import TickSeries, Tracking, TruthJoin

AXES = ("x", "y", "z")
PERCH_KINDS = ("perch", "pose_change")
W_SAMPLES = 11


class ErrorStats(TypedDict):
    """Of one error series: its finite samples, their RMSE and max |·| (None when none)."""

    n: int
    rmse: float | None
    max: float | None


class PitchError(TypedDict):
    """θ − θd over a perch's hold, rad."""

    rms: float | None
    max: float | None
    last: float | None


class PerchMetrics(TypedDict):
    """One perch or pose-change step of a recording (s from the recording's start, m, rad);
    see the module's definitions."""

    step: str
    kind: str
    start_s: float | None
    end_s: float | None
    outcome: str
    time_to_contact_s: float | None
    time_to_touch_s: float | None
    perched: bool | None
    """Whether a ``perched`` event came (a perch step; None for a pose change)."""
    hold_s: float | None
    contact_losses: int
    slip_m: float | None
    slip_truth_m: float | None
    pitch_error_rad: PitchError | None


class ChannelMetrics(TypedDict):
    w_norm_first: float | None
    w_norm_last: float | None
    w_norm_max: float | None
    w_norm_mean: float | None
    w_norm_over_time: list[float | None]
    saturated_s: float | None
    frozen_s: float | None


class ControllerMetrics(TypedDict):
    controller: str
    samples: int
    channels: dict[str, ChannelMetrics]


class TrackingMetrics(TypedDict):
    """Per group (phase name, or step name): per axis (and ``pitch``) the error stats, and
    ``n`` the group's ticks."""

    by_phase: dict[str, dict[str, Any]]
    by_step: dict[str, dict[str, Any]]


class Metrics(TypedDict):
    tracking: TrackingMetrics
    perch: list[PerchMetrics]
    controller: ControllerMetrics | dict[str, Any]
    """Empty when the recording has no ``/controller/state``."""
    estimate_vs_truth: dict[str, ErrorStats] | None


def _r(v: float | None, nd: int = 4) -> float | None:
    if v is None or not math.isfinite(v):
        return None
    return round(float(v), nd)


def error_stats(err: np.ndarray) -> ErrorStats:
    """RMSE and max |error| of a 1-D error array, NaNs left out."""
    e = err[np.isfinite(err)]
    if not len(e):
        return {"n": 0, "rmse": None, "max": None}
    return {"n": len(e), "rmse": _r(rmse(e)), "max": _r(float(np.max(np.abs(e))))}


class ControllerAcc:
    """‖Ŵ‖ and the saturated / frozen flags of each controller channel, over the flight."""

    topics = ("/controller/state",)

    def __init__(self) -> None:
        self.kind = ""
        self.t: list[np.ndarray] = []
        self.cols: dict[str, list[list[float]]] = {}

    def feed(self, batch: Batch) -> None:
        if batch.data:
            self.kind = str(batch.data[0].get("controller", self.kind))
        # every record's channels, not the batch's first: a phased controller's channels
        # change mid-batch, and batches follow the file's chunks, which follow the wall clock
        names: dict[str, None] = {}
        for d in batch.data:
            names.update(dict.fromkeys(d.get("channels", ())))
        for name in names:
            if name not in self.cols:
                # channels that appear late: NaN for the samples before
                n = sum(len(t) for t in self.t)
                self.cols[name] = [[math.nan] * n, [0.0] * n, [0.0] * n]
        for name, (w, sat, frz) in self.cols.items():
            empty: dict[str, Any] = {}
            chans = [d.get("channels", empty).get(name, empty) for d in batch.data]
            w.extend([c.get("w_norm", math.nan) for c in chans])
            sat.extend([1.0 if c.get("saturated") else 0.0 for c in chans])
            frz.extend([1.0 if c.get("frozen") else 0.0 for c in chans])
        self.t.append(batch.times)

    def result(self) -> ControllerMetrics | dict[str, Any]:
        if not self.t:
            return {}
        t = np.concatenate(self.t) / 1e9
        dt = np.append(np.diff(t), 0.0)
        out: ControllerMetrics = {"controller": self.kind, "samples": len(t), "channels": {}}
        for name, (w, sat, frz) in self.cols.items():
            wa = np.asarray(w, dtype=np.float64)
            fin = wa[np.isfinite(wa)]
            idx = np.linspace(0, len(wa) - 1, W_SAMPLES).astype(int) if len(wa) else []
            out["channels"][name] = {
                "w_norm_first": _r(fin[0]) if len(fin) else None,
                "w_norm_last": _r(fin[-1]) if len(fin) else None,
                "w_norm_max": _r(float(fin.max())) if len(fin) else None,
                "w_norm_mean": _r(float(fin.mean())) if len(fin) else None,
                "w_norm_over_time": [_r(float(wa[i])) for i in idx],
                "saturated_s": _r(float(np.sum(dt * np.asarray(sat))), 3),
                "frozen_s": _r(float(np.sum(dt * np.asarray(frz))), 3),
            }
        return out


class EventsAcc:
    """The mission events, in time order once the pass is over."""

    topics = ("/mission/event",)

    def __init__(self, t0: int) -> None:
        self.t0 = t0
        self.events: list[Event] = []

    def feed(self, batch: Batch) -> None:
        for t, d in zip(batch.times.tolist(), batch.data, strict=True):
            self.events.append(Event.from_message((t - self.t0) / 1e9, d))

    def result(self) -> dict[str, Any]:
        self.events.sort(key=lambda e: e.t_s)
        return {}


class MetricsAcc:
    """All metrics in one accumulator (series, events, controller)."""

    def __init__(self, t0: int) -> None:
        self.t0 = t0
        self.series = TickSeries()
        self.events = EventsAcc(t0)
        self.controller = ControllerAcc()
        self.topics = self.series.topics + self.events.topics + self.controller.topics

    def feed(self, batch: Batch) -> None:
        if batch.topic in self.series.topics:
            self.series.feed(batch)
        elif batch.topic in self.events.topics:
            self.events.feed(batch)
        else:
            self.controller.feed(batch)

    def result(self) -> Metrics:
        self.events.result()
        tracking = self.series.tracking()
        truth = self.series.truth()
        return {
            "tracking": _tracking(tracking, self.series.phase_codes, self.series.step_codes),
            "perch": _perch((tracking.t_ns - self.t0) / 1e9, tracking, self.events.events,
                            (truth.t_ns - self.t0) / 1e9, truth.truth_pos[:, 2]),
            "controller": self.controller.result(),
            "estimate_vs_truth": _truth(truth) if len(truth) else None,
        }


def _tracking(tr: Tracking, phases: dict[str, int], steps: dict[str, int]
              ) -> TrackingMetrics:
    def group(mask: np.ndarray, with_pitch: bool) -> dict[str, Any]:
        g: dict[str, Any] = {ax: error_stats(tr.ref[mask, i] - tr.pos[mask, i])
                             for i, ax in enumerate(AXES)}
        if with_pitch:
            g["pitch"] = error_stats(tr.theta_d[mask] - tr.pitch[mask])
        g["n"] = int(mask.sum())
        return g

    perch = phases.get(MissionPhase.PERCH)
    by_phase = {name: group(tr.phase == code, name == MissionPhase.PERCH)
                for name, code in phases.items()}
    by_step = {}
    for name, code in steps.items():
        m = tr.step == code
        if name and m.any():
            by_step[name] = group(m, False)
            if perch is not None and (m & (tr.phase == perch)).any():
                pm = m & (tr.phase == perch)
                by_step[name]["pitch"] = error_stats(tr.theta_d[pm] - tr.pitch[pm])
    return {"by_phase": by_phase, "by_step": by_step}


def contact_intervals(events: list[Event], t_end: float) -> list[tuple[float, float]]:
    """[start, end) of each wall contact the ground station saw."""
    out: list[tuple[float, float]] = []
    start: float | None = None
    for ev in events:
        if ev.event in (EventKind.CONTACT, EventKind.TOUCH) and start is None:
            start = ev.t_s
        elif ev.event == "contact_lost" and start is not None:
            out.append((start, ev.t_s))
            start = None
    if start is not None:
        out.append((start, t_end))
    return out


def _perch(t: np.ndarray, tr: Tracking, events: list[Event], truth_t: np.ndarray,
           truth_z: np.ndarray) -> list[PerchMetrics]:
    """The perch figures of each perch / pose-change step; ``t``: ``tr``'s times, ``truth_t``
    and ``truth_z``: the truth's times and heights (s from the start, m)."""
    t_end = float(t[-1]) if len(t) else (events[-1].t_s if events else 0.0)
    steps = steps_from_events(events)
    contacts = contact_intervals(events, t_end)
    out: list[PerchMetrics] = []
    for st in steps:
        if st.kind not in PERCH_KINDS:
            continue
        end = st.end_s if st.end_s is not None else t_end
        mine = [e for e in events if e.step_index == st.index and st.start_s <= e.t_s <= end]

        def first(kind: str, mine: list[Event] = mine) -> float | None:
            return next((e.t_s for e in mine if e.event == kind), None)

        contact, touch = first(EventKind.CONTACT), first(EventKind.TOUCH)
        perched = first(EventKind.PERCHED)
        losses = [e.t_s for e in mine if e.event == "contact_lost"]
        hold_start = perched if st.kind == StepKind.PERCH else st.start_s
        hold_end = end
        if hold_start is not None:
            hold_end = min([end, *[x for x in losses if x > hold_start]])
        rec: PerchMetrics = {
            "step": st.name, "kind": st.kind, "start_s": _r(st.start_s, 3),
            "end_s": _r(end, 3), "outcome": st.outcome,
            "time_to_contact_s": _r(contact - st.start_s, 3) if contact is not None else None,
            "time_to_touch_s": _r(touch - st.start_s, 3) if touch is not None else None,
            "perched": perched is not None if st.kind == StepKind.PERCH else None,
            "hold_s": _r(hold_end - hold_start, 3) if hold_start is not None else 0.0,
            "contact_losses": len(losses),
            "slip_m": (_slip(t, tr.pos[:, 2], [(hold_start, hold_end + 1e-9)], st.start_s, end)
                       if hold_start is not None and len(tr) else None),
            "slip_truth_m": (_slip(truth_t, truth_z, contacts, st.start_s, end)
                             if len(truth_t) else None),
            "pitch_error_rad": (_pitch_error(t, tr, hold_start, hold_end)
                                if hold_start is not None and len(t) else None),
        }
        out.append(rec)
    return out


def _pitch_error(t: np.ndarray, tr: Tracking, start: float, end: float) -> PitchError | None:
    """θ − θd over [start, end] (s), its finite samples."""
    m = (t >= start) & (t <= end)
    e = tr.pitch[m] - tr.theta_d[m]
    e = e[np.isfinite(e)]
    if not len(e):
        return None
    return {"rms": _r(rmse(e)), "max": _r(float(np.max(np.abs(e)))), "last": _r(float(e[-1]))}


def _slip(t: np.ndarray, z: np.ndarray, contacts: list[tuple[float, float]], lo: float,
          hi: float) -> float | None:
    worst: float | None = None
    for a, b in contacts:
        a, b = max(a, lo), min(b, hi)
        if b <= a:
            continue
        m = (t >= a) & (t < b)
        zz = z[m]
        zz = zz[np.isfinite(zz)]
        if len(zz):
            drop = max(0.0, float(zz[0] - zz.min()))
            worst = drop if worst is None else max(worst, drop)
    return _r(worst)


def _truth(j: TruthJoin) -> dict[str, ErrorStats]:
    """Estimate − truth per axis and in pitch."""
    out = {ax: error_stats(j.pos[:, i] - j.truth_pos[:, i]) for i, ax in enumerate(AXES)}
    out["pitch"] = error_stats(j.pitch - j.truth_pitch)
    return out


def compute(log: FlightLog) -> Metrics:
    """The metrics of one recording, JSON-able (one streaming pass)."""
    (result,) = accumulate.run(log, MetricsAcc(start_time_ns(log)))
    return result
