"""The flight's published state and its result: what a UI or a script reads.

:class:`FlightStatus` is written by the control loop every tick; the flight process copies it
into shared memory (:mod:`groundstation.flight.shared`) where a UI reads it at its own frame
rate. :class:`FlightResult` is what a finished flight returns (and ``groundstation fly``
prints).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from enum import StrEnum
from typing import Any


class FlightState(StrEnum):
    """Where a flight is, as :class:`FlightStatus` publishes it to the console and scripts."""

    CONNECTING = "connecting"
    PREFLIGHT = "preflight"
    READY = "ready"
    """The preflight passed; waiting for the operator's start (or taking off, headless)."""
    FLYING = "flying"
    HELD = "held"
    LANDING = "landing"
    DONE = "done"
    FAILED = "failed"
    ESTOPPED = "estopped"


STATES = tuple(FlightState)


@dataclass(slots=True)
class FlightStatus:
    state: str = FlightState.CONNECTING
    t_s: float = 0.0
    """Mission time (s since start)."""
    phase: str = "ground"
    step_index: int = 0
    step_name: str = ""
    activity: str = ""
    pos_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    vel_mps: tuple[float, float, float] = (0.0, 0.0, 0.0)
    rpy_rad: tuple[float, float, float] = (0.0, 0.0, 0.0)
    ref_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    theta_d_rad: float = 0.0
    front_range_m: float = -1.0
    """-1 when there is no valid reading."""
    battery_v: float = 0.0
    contact: bool = False
    perched: bool = False
    setpoint: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)
    """(roll deg, pitch deg, yaw rate dps, thrust) last sent."""
    lateness_p99_ms: float = 0.0
    lateness_max_ms: float = 0.0
    overruns: int = 0
    telemetry_age_ms: float = 0.0
    link_quality_pct: float = 0.0
    failsafe: str = ""
    """The latest failsafe: "cause -> policy"."""
    message: str = ""
    """The latest line worth showing an operator."""
    recorder_dropped: int = 0
    log_path: str = ""
    # -- for the operator's console (the TUI's flight screen); -1 = no reading yet --------
    battery_pct: float = -1.0
    """``pm.batteryLevel`` (the firmware's estimate, %)."""
    supervisor_bits: int = -1
    """``supervisor.info``: the firmware's bitfield (armed, flying, tumbled, locked ...)."""
    flow_squal: float = -1.0
    """``motion.squal``: the Flow deck's surface quality, 0-255."""
    link_latency_ms: float = -1.0
    link_rssi: float = 0.0
    """Uplink RSSI as cflib reports it; 0 when the radio gives none."""
    link_up_pps: float = -1.0
    link_down_pps: float = -1.0
    ticks: int = 0
    """Control-loop ticks run so far (the console derives the loop rate from it)."""
    ctl_e: tuple[float, float, float] = (0.0, 0.0, 0.0)
    """Controller per channel x, y, z: the error e = desired - actual (m)."""
    ctl_big_e: tuple[float, float, float] = (0.0, 0.0, 0.0)
    """The filtered error E the network adapts on."""
    ctl_w_norm: tuple[float, float, float] = (0.0, 0.0, 0.0)
    """‖Ŵ‖ of each channel's network (0 without one)."""
    ctl_flags: int = 0
    """Bit i: channel i (x, y, z) saturated; bit 3 + i: its adaptation frozen."""


@dataclass
class StepReport:
    index: int
    name: str
    kind: str
    outcome: str
    """complete, guard, timeout, skipped, not reached, interrupted."""
    start_s: float | None = None
    end_s: float | None = None
    criteria: dict[str, Any] = field(default_factory=dict)
    """Each success criterion: ``CriterionResult.as_dict()`` ({"ok", "value", "op", "limit",
    "unit", "slack"}; see :mod:`groundstation.criteria.steps`)."""

    @property
    def ok(self) -> bool:
        return self.outcome in ("complete", "guard") and all(
            c.get("ok", True) for c in self.criteria.values())


@dataclass
class FlightResult:
    ok: bool
    exit_code: int
    """0 = completed with every criterion met, 1 = failed or aborted, 2 = bad input."""
    reason: str
    mission: str = ""
    uri: str = ""
    controller: str = ""
    log_path: str | None = None
    duration_s: float = 0.0
    steps: list[StepReport] = field(default_factory=list)
    perched: bool = False
    perch_hold_s: float = 0.0
    tracking_rmse_m: float | None = None
    perch_theta_error_rad: float | None = None
    perch_position_error_m: float | None = None
    """Estimated perch position (y, z) against the mission's target, m."""
    metrics: dict[str, float | None] = field(default_factory=dict)
    """The flight's figures (:meth:`groundstation.criteria.tracking.TraceFigures.as_dict`:
    tracking RMSE by part of the flight, the release's x/y tracking, the thrust at the cap;
    on sim:// the truth's beside them)."""
    truth: dict[str, Any] = field(default_factory=dict)
    """sim:// only: the perch check of docs/perch-physics.md on the simulator's ground truth."""
    failsafes: list[dict[str, Any]] = field(default_factory=list)
    estop: dict[str, Any] | None = None
    loop: dict[str, Any] = field(default_factory=dict)
    """lateness p50/p99/max (ms), overruns, ticks, sent, skipped setpoints."""
    preflight: list[str] = field(default_factory=list)
    link: dict[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        for s, step in zip(d["steps"], self.steps, strict=True):
            s["ok"] = step.ok
        return d

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> FlightResult:
        d = dict(d)
        steps = []
        for s in d.pop("steps", []):
            s = dict(s)
            s.pop("ok", None)
            steps.append(StepReport(**s))
        return cls(steps=steps, **d)
