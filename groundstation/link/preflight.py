"""Pre-flight checks on a connected Crazyflie and a mission: one clear line per check.

:func:`preflight` reads what it needs once (deck params; ``pm.vbat``, ``supervisor.info`` and
the position through one short-lived log block), plans the telemetry, and checks the mission
against this vehicle. Nothing waits without a timeout. The individual checks are pure functions
(``check_decks``, ``check_battery``, ``check_supervisor``, ``check_plan``, ``check_mission``) so
that they can be tested, and reused by a UI, without a link.

On a lockstep simulator nothing moves unless the caller advances the clock: pass
``pump=lambda: vehicle.advance(0.01)``; with a real link the default pump sleeps briefly.
"""

from __future__ import annotations

import contextlib
import math
import threading
import time
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

from cflib.crazyflie.log import LogConfig

from controllers.config import load_config
from controllers.types import VehicleModel
from groundstation.link.firmware import FirmwareInfo, check_firmware, read_firmware
from groundstation.link.log_plan import (
    DEFAULT_BUDGET_PACKETS_PER_S,
    FLIGHT_NEEDS,
    MAX_BLOCK_BYTES,
    MAX_BLOCKS,
    LogPlan,
    LogPlanError,
    Need,
    plan_logs,
    toc_lookup,
)
from groundstation.mission.feasibility import judge_mission
from groundstation.mission.feasibility import sim_wall_mu as sim_wall_mu  # for the flight
from groundstation.mission.model import TUMBLE_LIMIT_RAD, Mission, StepKind

REQUIRED_DECKS: dict[str, str] = {
    "deck.bcFlow2": "Flow deck v2",
    "deck.bcMultiranger": "Multi-ranger deck",
}
"""Deck params (``deck.bc<Name>`` = 1 when the deck was detected at boot) the flight needs."""

DECK_FIX = ("seat the deck firmly on its pins (Flow deck under, Multi-ranger on top), then "
            "restart the Crazyflie: decks are detected at boot")

TUMBLE_LIMIT_DEG = math.degrees(TUMBLE_LIMIT_RAD)
"""The firmware supervisor's tumble angle, 60° (docs/perch-physics.md, the tumble rule): a perch
must stay below it."""
WATCHDOG_S = 0.5
"""The firmware's setpoint watchdog: no setpoint for 0.5 s and it levels out, then cuts."""
HOVER_MAX_FRACTION = 0.85
"""Hover thrust m·g may use at most this share of the RPYT thrust cap (control headroom)."""
GEOFENCE_FLOOR_TOLERANCE_M = 0.05
"""A vehicle on the floor may estimate itself this far below the geofence's lower z."""

SUPERVISOR_BAD_BITS = {0x0020: "tumbled", 0x0040: "locked", 0x0080: "crashed"}

Pump = Callable[[], None]


@dataclass(frozen=True)
class Check:
    name: str
    ok: bool
    message: str

    def line(self) -> str:
        return f"{'ok  ' if self.ok else 'FAIL'} {self.name}: {self.message}"


@dataclass
class PreflightReport:
    checks: list[Check] = field(default_factory=list)
    plan: LogPlan | None = None
    """The telemetry plan (None when planning failed)."""
    readings: dict[str, Any] = field(default_factory=dict)
    """What was read from the vehicle (``pm.vbat``, ``supervisor.info``, position, decks)."""
    firmware: FirmwareInfo | None = None
    """The firmware's facts (None: not connected)."""

    @property
    def ok(self) -> bool:
        return all(c.ok for c in self.checks)

    @property
    def failures(self) -> list[Check]:
        return [c for c in self.checks if not c.ok]

    def lines(self) -> list[str]:
        return [c.line() for c in self.checks]

    def __str__(self) -> str:
        return "\n".join(self.lines())


# -- pure checks -----------------------------------------------------------------------------
def check_decks(values: Mapping[str, Any], required: Mapping[str, str] = REQUIRED_DECKS) -> Check:
    """``values``: deck param name → its value (str as cflib holds it, int, or None if absent)."""
    missing = []
    for name, label in required.items():
        raw = values.get(name)
        if raw is None:
            missing.append(f"{label} unknown ({name} not in the param TOC)")
            continue
        try:
            present = int(float(raw)) == 1
        except (TypeError, ValueError):
            present = False
        if not present:
            missing.append(f"{label} not detected ({name} = {raw})")
    if missing:
        return Check("decks", False, "; ".join(missing) + f"; {DECK_FIX}")
    return Check("decks", True, ", ".join(required.values()) + " detected")


def check_battery(vbat_v: float | None, min_v: float) -> Check:
    if vbat_v is None or not math.isfinite(vbat_v):
        return Check("battery", False, f"no battery reading (pm.vbat = {vbat_v})")
    if vbat_v <= min_v:
        return Check("battery", False, f"{vbat_v:.2f} V is not above the mission's minimum "
                                       f"{min_v:g} V (safety.min_battery_v)")
    return Check("battery", True, f"{vbat_v:.2f} V, above the mission's minimum {min_v:g} V")


def check_supervisor(bits: int | None) -> Check:
    if bits is None:
        return Check("supervisor", False, "no supervisor.info reading")
    bad = [name for bit, name in SUPERVISOR_BAD_BITS.items() if bits & bit]
    if bad:
        return Check("supervisor", False, f"the Crazyflie is {' and '.join(bad)} "
                                          f"(supervisor.info 0x{bits:04X}); reboot it")
    return Check("supervisor", True, f"not locked, tumbled or crashed (0x{bits:04X})")


def check_plan(
    plan: LogPlan | None,
    error: str | None = None,
    budget_packets_per_s: float = DEFAULT_BUDGET_PACKETS_PER_S,
    toc: Callable[[str], str | None] | None = None,
) -> list[Check]:
    """The telemetry check (planning succeeded; every packed variable in the TOC) and the
    log-block budget check (blocks ≤ 26 B, ≤ 16 blocks, packets/s within the budget)."""
    if plan is None:
        return [Check("telemetry", False, error or "no log plan")]
    missing = [] if toc is None else sorted(
        {p.toc_name for b in plan.blocks for p in b.items if toc(p.toc_name) is None})
    out = [
        Check("telemetry", False, f"{missing[0]} is not in the Crazyflie's log TOC"
                                  + (f" (and {len(missing) - 1} more)" if len(missing) > 1
                                     else ""))
        if missing else
        Check("telemetry", True, f"{len(plan.need_names)} variables in the log TOC"
                                 + (f" ({', '.join(plan.skipped)} absent, optional)"
                                    if plan.skipped else ""))
    ]
    big = [b for b in plan.blocks if b.size_bytes > MAX_BLOCK_BYTES]
    if big:
        out.append(Check("log budget", False, f"block {big[0].name} holds {big[0].size_bytes} B, "
                                              f"over the firmware's {MAX_BLOCK_BYTES} B"))
    elif len(plan.blocks) > MAX_BLOCKS:
        out.append(Check("log budget", False, f"{len(plan.blocks)} blocks, over the firmware's "
                                              f"{MAX_BLOCKS}"))
    elif plan.packets_per_s > budget_packets_per_s + 1e-9:
        out.append(Check("log budget", False, f"{plan.packets_per_s:g} packets/s, over the "
                                              f"{budget_packets_per_s:g} packets/s budget"))
    else:
        sizes = "/".join(str(b.size_bytes) for b in plan.blocks)
        out.append(Check("log budget", True, f"{plan.packets_per_s:g} packets/s of "
                                             f"{budget_packets_per_s:g}, {len(plan.blocks)} of "
                                             f"{MAX_BLOCKS} blocks ({sizes} B)"))
    return out


def check_perch_feasible(mission: Mission, wall_mu: float | None = None) -> Check:
    """Can the vehicle perch at every pitch the mission holds on the wall (the pivot model on
    the controller's ``vehicle:`` model: hover, hold in the friction window, pitch-up about
    the bumper, the perch's tilt limit; :mod:`groundstation.mission.feasibility`)? On a wall of
    friction ``wall_mu`` where it is known (sim://), else of the friction the controller
    assumes (``controller.perch.mu``)."""
    try:
        if wall_mu is None:
            mu, basis = float(load_config(mission.controller).perch.mu), "controller.perch.mu"
        else:
            mu, basis = wall_mu, "the simulated wall"
        verdict = judge_mission(mission, mu)
    except ValueError as exc:  # a model the hover check refuses too
        return Check("perch feasibility", False, str(exc))
    return Check("perch feasibility", verdict.ok,
                 f"{verdict.describe()} (vehicle.mass_kg {mission.vehicle.mass_kg:g}, "
                 f"μ {mu:g} of {basis})")


def check_mission(mission: Mission, position: Sequence[float] | None = None,
                  wall_mu: float | None = None) -> list[Check]:
    """The mission against this vehicle: hover thrust under the cap, perch tilt under the
    tumble limit, a perch the vehicle can fly (:func:`check_perch_feasible`), setpoints inside
    the watchdog, takeoff point inside the geofence. ``wall_mu``: the wall's friction where it
    is known (sim://)."""
    out = []
    veh = mission.vehicle
    try:
        model = VehicleModel(mass_kg=veh.mass_kg, thrust_max_per_motor_n=veh.thrust_max_per_motor_n,
                             thrust_cap_cmd=veh.thrust_cap_cmd)
        hover, cap = model.hover_thrust_n, model.u1_cap_n
        share = hover / cap
        msg = (f"m·g {hover:.3f} N is {share:.0%} of the {cap:.3f} N thrust cap "
               f"(limit {HOVER_MAX_FRACTION:.0%}, vehicle.mass_kg {veh.mass_kg:g})")
        out.append(Check("hover thrust", share <= HOVER_MAX_FRACTION, msg))
    except ValueError as exc:
        out.append(Check("hover thrust", False, str(exc)))

    pitches = []
    for i, s in enumerate(mission.steps):
        if s.kind == StepKind.PERCH and s.theta_d_rad is not None:
            pitches.append((f"steps[{i}].perch", s.theta_d_rad))
        for j, t in enumerate(s.targets):
            if t.theta_d_rad is not None:
                pitches.append((f"steps[{i}].pose_change.targets[{j}]", t.theta_d_rad))
    if not pitches:
        out.append(Check("perch tilt", True, "no perch in this mission"))
    else:
        where, worst = max(pitches, key=lambda p: abs(p[1]))
        deg = math.degrees(abs(worst))
        ok = abs(worst) < TUMBLE_LIMIT_RAD
        out.append(Check("perch tilt", ok,
                         f"{where} θ_d {deg:.1f}° {'<' if ok else 'reaches'} the "
                         f"{TUMBLE_LIMIT_DEG:.0f}° tumble limit"))
        if ok:  # past the tumble limit the tilt check has said it: no second failure
            out.append(check_perch_feasible(mission, wall_mu))

    tx = mission.transmission
    if tx.mode == "event":
        interval, what = tx.max_interval_s, "transmission.max_interval_s"
    else:
        interval, what = 1.0 / mission.loop_rate_hz, "the loop period"
    ok = interval < WATCHDOG_S
    out.append(Check("setpoint watchdog", ok,
                     f"{what} {interval:g} s {'<' if ok else 'is not below'} the firmware's "
                     f"{WATCHDOG_S:g} s watchdog"))

    fence = mission.safety.geofence
    if position is None:
        out.append(Check("geofence", False, "no position to check the takeoff point against"))
    else:
        x, y, z = (float(c) for c in position)
        z_in = max(z, fence.z_m[0]) if z >= fence.z_m[0] - GEOFENCE_FLOOR_TOLERANCE_M else z
        inside = all(math.isfinite(c) for c in (x, y, z)) and fence.contains((x, y, z_in))
        box = f"x {list(fence.x_m)}, y {list(fence.y_m)}, z {list(fence.z_m)}"
        out.append(Check("geofence", inside,
                         f"takeoff point ({x:.2f}, {y:.2f}, {z:.2f}) m "
                         f"{'inside' if inside else 'is outside'} the geofence {box}"))
    return out


# -- reading the vehicle ---------------------------------------------------------------------
def _default_pump() -> None:
    time.sleep(0.005)


def _wait(done: Callable[[], bool], timeout_s: float, pump: Pump | None) -> bool:
    deadline = time.monotonic() + timeout_s
    step = pump or _default_pump
    while not done():
        if time.monotonic() >= deadline:
            return done()
        step()
    return True


def read_log_once(cf: Any, names: Iterable[str], timeout_s: float = 1.0,
                  pump: Pump | None = None) -> dict[str, Any]:
    """One sample of ``names`` (as the TOC stores them) through a short-lived log block.

    Raises TimeoutError if no sample arrives within ``timeout_s``, KeyError naming a variable
    the TOC lacks, and RuntimeError if the Crazyflie refuses the block.
    """
    names = list(names)
    lookup = toc_lookup(cf)
    for n in names:
        if lookup(n) is None:
            raise KeyError(f"{n} is not in the Crazyflie's log TOC")
    lc = LogConfig("preflight", 10)
    for n in names:
        lc.add_variable(n, lookup(n))
    got: dict[str, Any] = {}
    errors: list[str] = []
    arrived = threading.Event()

    def on_data(_ts: int, data: dict[str, Any], _conf: LogConfig) -> None:
        if not arrived.is_set():
            got.update(data)
            arrived.set()

    def on_error(_conf: LogConfig, msg: str) -> None:
        errors.append(msg)

    lc.data_received_cb.add_callback(on_data)
    lc.error_cb.add_callback(on_error)
    try:
        cf.log.add_config(lc)
        lc.start()
    except (AttributeError, KeyError) as exc:  # cflib: too many blocks / variables, no TOC
        raise RuntimeError(f"could not add a log block: {exc}") from exc
    try:
        _wait(lambda: arrived.is_set() or bool(errors), timeout_s, pump)
    finally:
        lc.data_received_cb.remove_callback(on_data)
        with contextlib.suppress(Exception):  # the link may be gone; nothing left to clean
            lc.delete()
    if errors:
        raise RuntimeError(f"the Crazyflie refused the log block: {errors[0]}")
    if not arrived.is_set():
        raise TimeoutError(f"no sample of {', '.join(names)} within {timeout_s:g} s")
    return got


def read_params(cf: Any, names: Iterable[str], timeout_s: float = 1.0) -> dict[str, Any]:
    """Param values as cflib holds them (str), None for params not in the TOC.

    Raises TimeoutError if cflib has not fetched the param values within ``timeout_s``. (Param
    replies do not depend on a simulator's clock, so this waits in host time; pumping a
    lockstep clock here would only starve cflib's param thread.)
    """
    if not _wait(lambda: bool(cf.param.is_updated), timeout_s, None):
        raise TimeoutError(f"param values not fetched within {timeout_s:g} s")
    out: dict[str, Any] = {}
    for n in names:
        if cf.param.toc.get_element_by_complete_name(n) is None:
            out[n] = None
        else:
            out[n] = cf.param.get_value(n)
    return out


# -- the whole pre-flight --------------------------------------------------------------------
def preflight(
    cf: Any,
    mission: Mission,
    plan: LogPlan | None = None,
    *,
    require_decks: bool = True,
    position_m: Sequence[float] | None = None,
    battery_v: float | None = None,
    supervisor_info: int | None = None,
    needs: Iterable[Need] | None = None,
    budget_packets_per_s: float = DEFAULT_BUDGET_PACKETS_PER_S,
    timeout_s: float = 1.0,
    pump: Pump | None = None,
    wall_mu: float | None = None,
) -> PreflightReport:
    """Check that ``cf`` (a connected cflib ``Crazyflie``) can fly ``mission``.

    ``plan``: the telemetry plan the flight will use (default: planned here from ``needs``,
    FLIGHT_NEEDS by default, and returned in the report). ``position_m`` (x, y, z),
    ``battery_v``, ``supervisor_info``: supplied values (e.g. from the flight's telemetry) skip
    the reading. Every wait is bounded by ``timeout_s``; ``pump`` is called while waiting (a
    lockstep simulator's clock). ``wall_mu``: the wall's static friction where it is known
    (sim://; default: the friction the controller assumes) for the perch's feasibility.
    """
    report = PreflightReport()
    checks = report.checks
    position, vbat_v = position_m, battery_v
    connected = bool(cf.is_connected())
    if not connected:
        checks.append(Check("link", False, "the Crazyflie is not connected"))

    if require_decks:
        if not connected:
            checks.append(Check("decks", False, "not connected: deck params unknown"))
        else:
            try:
                values = read_params(cf, REQUIRED_DECKS, timeout_s)
                report.readings.update(values)
                checks.append(check_decks(values))
            except TimeoutError as exc:
                checks.append(Check("decks", False, str(exc)))

    if connected:  # the firmware facts the flight relies on (groundstation.link.firmware)
        info = report.firmware = read_firmware(cf)
        report.readings["firmware"] = info.text()
        ok, message = check_firmware(info, any(s.kind == StepKind.PERCH for s in mission.steps))
        checks.append(Check("firmware", ok, message))

    # telemetry: the flight's variables in the TOC, packed within the budget
    lookup = toc_lookup(cf)
    error = None
    if plan is None:
        try:
            plan = plan_logs(FLIGHT_NEEDS if needs is None else needs, lookup,
                             budget_packets_per_s=math.inf, max_blocks=10**6,
                             max_variables=10**6)
        except LogPlanError as exc:
            error = str(exc).removeprefix("log plan: ")
        checks.extend(check_plan(plan, error, budget_packets_per_s))
    else:
        checks.extend(check_plan(plan, None, budget_packets_per_s, lookup))
    report.plan = plan

    # one short-lived block for what is still unknown
    wanted: list[str] = []
    if vbat_v is None:
        wanted.append("pm.vbat")
    if supervisor_info is None:
        wanted.append("supervisor.info")
    if position is None:
        wanted += ["stateEstimate.x", "stateEstimate.y", "stateEstimate.z"]
    sample: dict[str, Any] = {}
    read_error = None
    if wanted:
        present = [n for n in wanted if lookup(n) is not None]
        absent = [n for n in wanted if lookup(n) is None]
        if absent:
            read_error = f"{absent[0]} is not in the Crazyflie's log TOC"
        if not connected:
            read_error = "not connected"
        elif present:
            try:
                sample = read_log_once(cf, present, timeout_s, pump)
            except (TimeoutError, RuntimeError, KeyError) as exc:
                read_error = str(exc).strip("'\"")
        report.readings.update(sample)

    def reading(name: str) -> Any:
        return sample.get(name)

    if vbat_v is None and reading("pm.vbat") is None:
        checks.append(Check("battery", False, f"no battery reading: {read_error}"))
    else:
        v = vbat_v if vbat_v is not None else float(reading("pm.vbat"))
        report.readings["pm.vbat"] = v
        checks.append(check_battery(v, mission.safety.min_battery_v))

    if supervisor_info is None and reading("supervisor.info") is None:
        checks.append(Check("supervisor", False, f"no supervisor.info reading: {read_error}"))
    else:
        bits = int(supervisor_info if supervisor_info is not None else reading("supervisor.info"))
        report.readings["supervisor.info"] = bits
        checks.append(check_supervisor(bits))

    if position is None and all(reading(f"stateEstimate.{a}") is not None for a in "xyz"):
        position = tuple(float(reading(f"stateEstimate.{a}")) for a in "xyz")
    mission_checks = check_mission(mission, position, wall_mu)
    if position is None:
        mission_checks = [c if c.name != "geofence" else
                          Check("geofence", False, f"no position reading: {read_error}")
                          for c in mission_checks]
    else:
        report.readings["position"] = tuple(position)
    checks.extend(mission_checks)
    return report
