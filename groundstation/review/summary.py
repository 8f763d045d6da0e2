"""What happened in a flight, for the terminal and the TUI: who flew what, the steps and
whether they held, the events an operator looks for first, link health and loop timing.

Read from the metadata (``flight``, ``flight_end``) and the event-like topics; the dense
topics (loop timing at the loop's rate) are reduced while streaming.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any, TypedDict

import numpy as np

from groundstation.criteria.display import label
from groundstation.recording.reader import FlightLog
from groundstation.review import accumulate
from groundstation.review.events import Event, steps_from_events
from groundstation.review.scan import Batch, start_time_ns

if TYPE_CHECKING:
    from groundstation.review.metrics import Metrics

EVENT_KINDS_SHOWN = ("failsafe", "timeout", "abort", "retry", "tumble_check")
"""Mission events listed as events (step starts/ends are in the steps)."""


class EventRow(TypedDict):
    """Something an operator looks for: ``t_s`` from the start (None: the whole file), its
    kind (a mission event, ``link_loss``, ``estop``, ``warning``, ``overrun``,
    ``recorder_drops``, ``recorder_error``) and a line of detail."""

    t_s: float | None
    kind: str
    detail: str


class StepRow(TypedDict):
    index: int
    name: str
    kind: str
    start_s: float
    end_s: float | None
    outcome: str
    ok: bool
    failed_criteria: list[str]


class PhaseSpan(TypedDict):
    phase: str
    start_s: float
    end_s: float | None


class LoopStats(TypedDict):
    ticks: int
    overruns: int
    lateness_p50_ms: float | None
    lateness_p99_ms: float | None
    lateness_max_ms: float | None


class LinkStats(TypedDict):
    samples: int
    quality_min_pct: float | None
    quality_mean_pct: float | None
    latency_p50_ms: float | None
    latency_max_ms: float | None
    disconnected_samples: int


class StreamedPart(TypedDict):
    """What :class:`SummaryAcc` reduces while streaming."""

    loop: LoopStats
    link: LinkStats
    events: list[EventRow]


class RecordingSummary(TypedDict):
    """The summary of one recording (times in s from its start)."""

    file: str
    mission: str
    controller: str
    shadow: str
    vehicle: str
    uri: str
    start_utc: str
    flight_id: str
    duration_s: float
    end_reason: str
    """The ``flight_end`` metadata's reason (``completed``, ...), ``unfinished`` without."""
    result: str
    """The flight's final reason, as its ``flight_end`` event gave it."""
    ok: bool
    recovered: bool
    messages: int
    dropped: int
    topics: dict[str, int]
    steps: list[StepRow]
    phases: list[PhaseSpan]
    events: list[EventRow]
    link: LinkStats
    loop: LoopStats


class SummaryAcc:
    """Reduces the sparse topics and the loop timing of a recording while streaming."""

    topics = ("/mission/event", "/safety/estop", "/log", "/link/quality", "/loop/timing",
              "/gs/recorder")

    def __init__(self, t0: int) -> None:
        self.t0 = t0
        self.mission_events: list[Event] = []
        self.events: list[EventRow] = []
        self.link: dict[str, list[float]] = {"quality": [], "latency": []}
        self.disconnected = 0
        self.lateness: list[np.ndarray] = []
        self.overrun_flags = 0
        self.overruns_max = 0
        self.ticks = 0
        self.recorder_dropped = 0
        self.recorder_error = ""

    def _t(self, t_ns: int) -> float:
        return round((t_ns - self.t0) / 1e9, 3)

    def feed(self, batch: Batch) -> None:
        topic, times = batch.topic, batch.times.tolist()
        if topic == "/loop/timing":
            self.ticks += len(batch.data)
            self.lateness.append(np.array([d.get("lateness_ms", math.nan) for d in batch.data],
                                          dtype=np.float32))
            flags = [d for d in batch.data if d.get("overrun")]
            self.overrun_flags += len(flags)
            for t, d in zip(times, batch.data, strict=True):
                if d.get("overrun"):
                    self.events.append({"t_s": self._t(t), "kind": "overrun",
                                        "detail": f"tick {d.get('tick')}"})
            self.overruns_max = max([self.overruns_max,
                                     *(int(d.get("overruns", 0)) for d in batch.data[-1:])])
            return
        for t, d in zip(times, batch.data, strict=True):
            if topic == "/mission/event":
                ev = Event.from_message((t - self.t0) / 1e9, d)
                self.mission_events.append(ev)
                if ev.event in EVENT_KINDS_SHOWN:
                    kind = ev.event
                    if kind == "failsafe" and ev.detail.startswith("link_loss"):
                        kind = "link_loss"
                    self.events.append({"t_s": self._t(t), "kind": kind,
                                        "detail": (f"{ev.step_name}: " if ev.step_name else "")
                                        + ev.detail})
            elif topic == "/safety/estop":
                self.events.append({"t_s": self._t(t), "kind": "estop",
                                    "detail": f"{d.get('source', '')}: {d.get('reason', '')}"})
            elif topic == "/log":
                if int(d.get("level", 0)) >= 3 and "FAILSAFE" not in d.get("message", "") \
                        and "EMERGENCY STOP" not in d.get("message", ""):
                    self.events.append({"t_s": self._t(t), "kind": "warning",
                                        "detail": str(d.get("message", ""))})
            elif topic == "/link/quality":
                self.link["quality"].append(float(d.get("link_quality_pct", math.nan)))
                self.link["latency"].append(float(d.get("latency_ms", math.nan)))
                if d.get("connected") is False:
                    self.disconnected += 1
            elif topic == "/gs/recorder":
                self.recorder_dropped = max(self.recorder_dropped, int(d.get("dropped", 0)))
                if d.get("error"):
                    self.recorder_error = str(d["error"])

    def result(self) -> StreamedPart:
        self.mission_events.sort(key=lambda e: e.t_s)
        self.events.sort(key=lambda e: e["t_s"])
        lat = np.concatenate(self.lateness) if self.lateness else np.zeros(0, np.float32)
        lat = lat[np.isfinite(lat)]
        q = np.asarray(self.link["quality"])
        q = q[np.isfinite(q)]
        lt = np.asarray(self.link["latency"])
        lt = lt[np.isfinite(lt)]

        def pct(a: np.ndarray, p: float) -> float | None:
            return round(float(np.percentile(a, p)), 3) if len(a) else None

        return {
            "loop": {"ticks": self.ticks, "overruns": max(self.overrun_flags, self.overruns_max),
                     "lateness_p50_ms": pct(lat, 50), "lateness_p99_ms": pct(lat, 99),
                     "lateness_max_ms": round(float(lat.max()), 3) if len(lat) else None},
            "link": {"samples": len(q),
                     "quality_min_pct": round(float(q.min()), 1) if len(q) else None,
                     "quality_mean_pct": round(float(q.mean()), 1) if len(q) else None,
                     "latency_p50_ms": pct(lt, 50),
                     "latency_max_ms": round(float(lt.max()), 3) if len(lt) else None,
                     "disconnected_samples": self.disconnected},
            "events": self.events,
        }


def _summary_from(log: FlightLog, acc: SummaryAcc, part: StreamedPart) -> RecordingSummary:
    md = log.metadata()
    flight, end = md.get("flight", {}), md.get("flight_end", {})
    end_detail = next((e.detail for e in reversed(acc.mission_events)
                       if e.event == "flight_end"), "")
    steps = steps_from_events(acc.mission_events, end_detail)
    stats = log.summary.statistics
    counts = {k: v for k, v in log.message_counts().items() if v}
    dropped = max(int(end.get("messages_dropped", 0) or 0), acc.recorder_dropped)
    events = list(part["events"])
    if dropped:
        events.append({"t_s": None, "kind": "recorder_drops",
                       "detail": f"{dropped} messages dropped by the recorder"})
    if acc.recorder_error:
        events.append({"t_s": None, "kind": "recorder_error", "detail": acc.recorder_error})
    span = ((stats.message_end_time - stats.message_start_time) / 1e9
            if stats is not None and stats.message_count else 0.0)
    return {
        "file": str(log.path),
        "mission": flight.get("mission", ""),
        "controller": flight.get("controller", ""),
        "shadow": flight.get("shadow", ""),
        "vehicle": _vehicle(md.get("cf_params", {}), flight),
        "uri": flight.get("uri", ""),
        "start_utc": flight.get("start_utc", ""),
        "flight_id": flight.get("flight_id", ""),
        "duration_s": round(float(end.get("duration_s", span) or span), 3),
        "end_reason": end.get("reason", "unfinished"),
        "result": end_detail,
        "ok": end.get("reason") == "completed" and all(s.ok for s in steps) and bool(steps),
        "recovered": "recovery" in md,
        "messages": int(sum(counts.values())),
        "dropped": dropped,
        "topics": counts,
        "steps": [{"index": s.index, "name": s.name, "kind": s.kind, "start_s": round(s.start_s, 3),
                   "end_s": round(s.end_s, 3) if s.end_s is not None else None,
                   "outcome": s.outcome, "ok": s.ok, "failed_criteria": s.failed_criteria}
                  for s in steps],
        "phases": _phases(acc.mission_events),
        "events": events,
        "link": part["link"],
        "loop": part["loop"],
    }


def _vehicle(params: dict[str, str], flight: dict[str, str]) -> str:
    uri = flight.get("uri", "")
    if uri.startswith("sim://"):
        profile = next((kv.split("=", 1)[1] for kv in uri.split("?", 1)[-1].split("&")
                        if kv.startswith("profile=")), "cf21")
        return f"simulated Crazyflie ({profile})"
    decks = [name for key, name in (("deck.bcFlow2", "Flow v2"),
                                    ("deck.bcMultiranger", "Multi-ranger"))
             if params.get(key) == "1"]
    return "Crazyflie" + (f" + {', '.join(decks)}" if decks else "")


def _phases(events: list[Event]) -> list[PhaseSpan]:
    """ground / free / perch intervals, from the events' phase field."""
    out: list[PhaseSpan] = []
    for ev in events:
        if not ev.phase:
            continue
        if not out or out[-1]["phase"] != ev.phase:
            if out:
                out[-1]["end_s"] = round(ev.t_s, 3)
            out.append({"phase": ev.phase, "start_s": round(ev.t_s, 3), "end_s": None})
    if out and events:
        out[-1]["end_s"] = round(events[-1].t_s, 3)
    return out


def summarise(log: FlightLog) -> RecordingSummary:
    """The summary of one recording, JSON-able (one streaming pass over the sparse topics
    and the loop timing)."""
    acc = SummaryAcc(start_time_ns(log))
    (part,) = accumulate.run(log, acc)
    return _summary_from(log, acc, part)


def review(log: FlightLog, *extra: accumulate.Accumulator) -> tuple[RecordingSummary, Metrics]:
    """Summary and metrics in one pass (every chunk decompressed once); ``extra``
    accumulators (e.g. the figure's, :class:`~groundstation.review.figure_data.FigureAcc`)
    are fed in the same pass: read their results with their own ``result()``."""
    from groundstation.review.metrics import MetricsAcc

    t0 = start_time_ns(log)
    acc, macc = SummaryAcc(t0), MetricsAcc(t0)
    part, metrics, *_ = accumulate.run(log, acc, macc, *extra)
    return _summary_from(log, acc, part), metrics


def _f(v: Any, unit: str = "", nd: int = 3) -> str:
    if v is None:
        return "-"
    return f"{v:.{nd}f}{unit}" if isinstance(v, float) else f"{v}{unit}"


def format_summary(s: RecordingSummary, metrics: Metrics | None = None) -> str:
    """The summary (and, if given, the metrics) as terminal text."""
    lines = [
        f"{s['file']}",
        f"mission {s['mission'] or '?'} with {s['controller'] or '?'} on {s['vehicle']}",
        f"  uri {s['uri'] or '?'}  started {s['start_utc'] or '?'}  flight {s['flight_id']}",
        f"  {s['duration_s']:.1f} s, {s['messages']} messages ({s['dropped']} dropped)"
        + ("  [recovered file]" if s["recovered"] else ""),
        f"result: {'OK' if s['ok'] else 'NOT OK'}: {s['end_reason']}"
        + (f": {s['result']}" if s["result"] else ""),
        "steps:",
    ]
    for st in s["steps"]:
        end = f"{st['end_s']:7.2f}" if st["end_s"] is not None else "      -"
        crit = (" criteria failed: " + ", ".join(label(c) for c in st["failed_criteria"])
                if st["failed_criteria"] else "")
        lines.append(f"  {'ok ' if st['ok'] else 'BAD'} {st['name']:<16} {st['start_s']:7.2f} → "
                     f"{end} s  {st['outcome']}{crit}")
    if not s["steps"]:
        lines.append("  (none recorded)")
    if s["phases"]:
        lines.append("phases: " + ", ".join(
            f"{p['phase']} {p['start_s']:.1f}–{_f(p['end_s'], nd=1)} s" for p in s["phases"]))
    lines.append("events:")
    for ev in s["events"] or [{"t_s": None, "kind": "", "detail": "(none)"}]:
        t = f"{ev['t_s']:7.2f} s" if ev["t_s"] is not None else " " * 9
        lines.append(f"  {t}  {ev['kind']}{': ' if ev['kind'] else ''}{ev['detail']}")
    lk, lp = s["link"], s["loop"]
    lines.append(f"link: {lk['samples']} samples, quality min {_f(lk['quality_min_pct'], ' %', 1)}"
                 f" mean {_f(lk['quality_mean_pct'], ' %', 1)}, latency p50 "
                 f"{_f(lk['latency_p50_ms'], ' ms', 2)} max {_f(lk['latency_max_ms'], ' ms', 2)}, "
                 f"{lk['disconnected_samples']} disconnected")
    lines.append(f"loop: {lp['ticks']} ticks, lateness p50 {_f(lp['lateness_p50_ms'], ' ms', 2)}"
                 f" / p99 {_f(lp['lateness_p99_ms'], ' ms', 2)} / max "
                 f"{_f(lp['lateness_max_ms'], ' ms', 2)}, {lp['overruns']} overruns")
    if metrics is not None:
        from groundstation.review.format import format_metrics

        lines.append(format_metrics(metrics))
    return "\n".join(lines)
