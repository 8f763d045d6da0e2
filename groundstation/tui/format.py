"""Pure formatting of the flight's published state for the operator: thresholds, colours and
fixed-width numbers, kept apart from the widgets so that they are tested without Textual and
so that every panel says the same thing the same way.

Fixed widths matter twice: a number that changes width re-lays out its widget (CPU), and a
column that jumps is harder to read at a glance.
"""

from __future__ import annotations

import math

from groundstation.flight.status import FlightState, FlightStatus

# the firmware's supervisor.info bits (docs/fake-crazyflie.md, the supervisor;
# groundstation.sim.firmware.supervisor)
SUPERVISOR_BITS: tuple[tuple[int, str], ...] = (
    (0x0001, "can arm"), (0x0002, "armed"), (0x0004, "auto-arm"), (0x0008, "can fly"),
    (0x0010, "flying"), (0x0020, "TUMBLED"), (0x0040, "LOCKED"), (0x0080, "CRASHED"),
    (0x0100, "hl active"), (0x0200, "hl finished"), (0x0400, "hl disabled"),
)
SUPERVISOR_ALARM = 0x0020 | 0x0040 | 0x0080

BATTERY_FULL_V = 4.2
BATTERY_EMPTY_V = 3.0
BATTERY_WARN_MARGIN_V = 0.3
"""Above the mission's minimum by less than this: warn (yellow); at or below it: red."""

STATE_STYLE = {
    FlightState.CONNECTING: "yellow", FlightState.PREFLIGHT: "yellow",
    FlightState.READY: "cyan", FlightState.FLYING: "bold green",
    FlightState.HELD: "bold yellow", FlightState.LANDING: "bold yellow",
    FlightState.DONE: "green", FlightState.FAILED: "bold red",
    FlightState.ESTOPPED: "bold white on red",
}
FLYING_STATES = (FlightState.FLYING, FlightState.HELD, FlightState.LANDING)
"""States in which quitting needs a confirmation (and lands first)."""
ENDED_STATES = (FlightState.DONE, FlightState.FAILED, FlightState.ESTOPPED)


def battery_style(volts: float, min_v: float) -> str:
    """Green, yellow within ``BATTERY_WARN_MARGIN_V`` of the mission's minimum, red at it."""
    if volts <= 0:
        return "dim"
    if volts <= min_v:
        return "bold red"
    if volts <= min_v + BATTERY_WARN_MARGIN_V:
        return "yellow"
    return "green"


def battery_pct(st: FlightStatus) -> float:
    """The firmware's own estimate when it gives one, else linear in voltage (a rough guide)."""
    if st.battery_pct >= 0:
        return st.battery_pct
    if st.battery_v <= 0:
        return -1.0
    frac = (st.battery_v - BATTERY_EMPTY_V) / (BATTERY_FULL_V - BATTERY_EMPTY_V)
    return 100.0 * min(1.0, max(0.0, frac))


def supervisor_flags(bits: int) -> list[str]:
    """Names of the set bits (alarms in capitals); empty before the first reading."""
    if bits < 0:
        return []
    return [name for bit, name in SUPERVISOR_BITS if bits & bit]


def supervisor_summary(bits: int) -> tuple[str, str]:
    """(text, style): the one word that matters most, then the rest."""
    if bits < 0:
        return "no reading", "dim"
    flags = supervisor_flags(bits)
    alarms = [f for f in flags if f.isupper()]
    if alarms:
        return " ".join(alarms), "bold white on red"
    main = "flying" if bits & 0x0010 else ("armed" if bits & 0x0002 else "disarmed")
    return main, ("green" if main != "disarmed" else "cyan")


def link_loss_pct(st: FlightStatus) -> float:
    """cflib's link quality is the share of packets acknowledged; the loss is the rest."""
    return max(0.0, 100.0 - st.link_quality_pct) if st.link_quality_pct > 0 else -1.0


def num(value: float, fmt: str, width: int, missing: float | None = -1.0) -> str:
    """``value`` in ``fmt`` right-aligned to ``width``, or a dash when there is no reading."""
    if (missing is not None and value == missing) or not math.isfinite(value):
        return "-".rjust(width)
    return format(value, fmt).rjust(width)


def deg(rad: float) -> float:
    return math.degrees(rad)


def controller_rows(st: FlightStatus) -> list[tuple[str, float, float, float, bool, bool]]:
    """Per channel (x, y, z): name, e, E, ‖Ŵ‖, saturated, frozen."""
    return [(axis, st.ctl_e[i], st.ctl_big_e[i], st.ctl_w_norm[i],
             bool(st.ctl_flags & (1 << i)), bool(st.ctl_flags & (8 << i)))
            for i, axis in enumerate("xyz")]


def clock(t_s: float) -> str:
    """Mission time as m:ss.s (fixed width up to an hour)."""
    t_s = max(0.0, t_s)
    return f"{int(t_s // 60):2d}:{t_s % 60:04.1f}"
