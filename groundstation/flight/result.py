"""A finished flight's :class:`FlightResult`: the mission's verdict (:func:`summarise`) with
the loop's and the link's figures, the failsafes and the e-stop, and the overriding reasons
(an e-stop, an operator's abort, a failsafe fail the flight whatever the criteria say)."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from groundstation.errors import EXIT_FAILED
from groundstation.flight.safety import Failsafe
from groundstation.flight.status import FlightResult
from groundstation.flight.summary import FlightTrace, summarise
from groundstation.flight.timings import TickTimings
from groundstation.mission.model import Mission


@dataclass(slots=True)
class FlightRecord:
    """What the session hands over at the end (everything by reference, nothing copied)."""

    mission: Mission
    uri: str
    controller_kind: str
    trace: FlightTrace
    events: list[dict[str, Any]]
    executor: Any
    vehicle: Any
    timings: TickTimings
    overruns: int
    skipped_ticks: int
    loop_counters: dict[str, int]
    """``setpoints_sent``, ``setpoints_skipped``, ``nan_guards``."""
    link_stats: dict[str, float]
    plan: Any
    preflight_lines: list[str]
    failsafe_history: list[Failsafe]
    estop_info: dict[str, Any] | None
    estopped: bool
    abort_requested: bool


def error_result(mission: Mission, uri: str, controller_kind: str, reason: str, code: int,
                 preflight_lines: Sequence[str]) -> FlightResult:
    """The result of a flight that ended before it flew (bad input, a failed preflight, a
    lost link), with the preflight's lines so far."""
    return FlightResult(ok=False, exit_code=code, reason=reason, mission=mission.name, uri=uri,
                        controller=controller_kind, preflight=list(preflight_lines))


def flight_result(r: FlightRecord) -> FlightResult:
    """The result of a flown (or at least prepared) flight."""
    p50, p99, top = r.timings.lateness_ms()
    loop = {
        "ticks": len(r.timings), "overruns": r.overruns, "skipped_ticks": r.skipped_ticks,
        "lateness_p50_ms": p50, "lateness_p99_ms": p99, "lateness_max_ms": top,
        **r.loop_counters,
    }
    link: dict[str, Any] = {"uri": r.uri, **{k: float(v) for k, v in r.link_stats.items()}}
    if r.plan is not None:
        link["downlink_packets_per_s"] = float(r.plan.packets_per_s)
        link["log_blocks"] = len(r.plan.blocks)
    result = summarise(r.mission, r.trace, r.events, r.executor, vehicle=r.vehicle)
    result.uri = r.uri
    result.controller = r.controller_kind
    result.loop = loop
    result.link = link
    result.preflight = list(r.preflight_lines)
    result.failsafes = [{"t_s": round(f.t_s, 3), "cause": f.cause, "policy": f.policy,
                         "phase": f.phase, "detail": f.detail} for f in r.failsafe_history]
    result.estop = r.estop_info
    if r.estopped:
        result.ok = False
        result.exit_code = EXIT_FAILED
        src = r.estop_info["source"] if r.estop_info else "?"
        why = r.estop_info["reason"] if r.estop_info else ""
        result.reason = f"emergency stop ({src}): {why}"
    elif r.abort_requested:
        result.ok = False
        result.exit_code = EXIT_FAILED
        result.reason = "aborted by the operator"
    elif r.failsafe_history:
        result.ok = False
        result.exit_code = EXIT_FAILED
        causes = ", ".join(f"{f.cause} -> {f.policy}" for f in r.failsafe_history)
        result.reason = f"failsafe: {causes}"
    return result
