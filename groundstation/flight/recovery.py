"""Fly again without a power cycle: crash recovery or a reboot of a connected Crazyflie.

After a flight the firmware's e-stop watchdog latches (nothing feeds it any more) and the
supervisor reports *locked*: only a restart of the STM clears it. A crash (a tumble on the
ground) is *crashed*, which the supervisor's crash-recovery request clears once the drone is
upright. :func:`recover` reads the supervisor's state (its CRTP port, protocol 12: a
request and a reply, no log block, so a lockstep clock need not move), and applies what fits:

- crashed → the crash-recovery request (``cf.supervisor.send_crash_recovery_request``);
  still crashed (e.g. not upright) → a reboot;
- locked, or ``force`` → a reboot: on the fake (``sim://``, ``udp://`` to ``groundstation
  sim``) its ``sim.reboot`` param, a simulated power cycle that keeps the link; over a
  Crazyradio cflib's :class:`~cflib.utils.power_switch.PowerSwitch` power-cycles the STM
  through the nRF, then the link is opened again (a new TOC download on the fresh boot).

The caller's next step is a fresh preflight (``fly --reboot`` runs its usual one; ``groundstation
reboot`` checks the supervisor, the decks and the battery).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from cflib.crtp.crtpstack import CRTPPort

from groundstation.errors import EXIT_FAILED, FlightError
from groundstation.link.errors import scheme
from groundstation.link.preflight import SUPERVISOR_BAD_BITS
from groundstation.link.request import request

BIT_TUMBLED, BIT_LOCKED, BIT_CRASHED = 0x0020, 0x0040, 0x0080
"""The supervisor's bits (cflib's ``Supervisor.STATES``; SUPERVISOR_BAD_BITS in the preflight)."""
SUPERVISOR_CH_INFO, CMD_GET_STATE_BITFIELD = 0, 0x0C
"""The supervisor port's info channel and its state request (reply: 0x8C, then uint16 LE)."""
SUPERVISOR_MIN_PROTOCOL = 12
"""The CRTP protocol version that has the supervisor port (firmware 2024.2 and later)."""
REPLY_TIMEOUT_S = 0.3
"""One supervisor request's wait for its reply (a radio round trip is a few ms)."""
REQUEST_ATTEMPTS = 3
"""Requests sent before giving up (a lossy radio may drop one)."""
SETTLE_TIMEOUT_S = 3.0
"""Longest wait for the supervisor to report the recovered state."""
SETTLE_POLL_S = 0.05
BOOT_WAIT_S = 2.5
"""After the STM power cycle, before reconnecting: the firmware boots, the sensors calibrate
(the drone must stay still on the ground meanwhile)."""
FAKE_REBOOT_PARAM = "sim.reboot"
"""The fake's simulated power cycle (docs/fake-crazyflie.md); no real firmware has it."""

Log = Callable[[str, str], None]


@dataclass(frozen=True)
class Recovery:
    """What :func:`recover` did: ``action`` is ``none``, ``crash recovery`` or ``reboot``
    (``how``: ``sim.reboot`` or ``STM power cycle``); supervisor bits before and after."""

    action: str
    before: int | None
    after: int | None
    how: str = ""

    def line(self) -> str:
        def bits(b: int | None) -> str:
            return "unknown" if b is None else f"0x{b:04X} ({describe(b)})"

        if self.action == "none":
            return f"nothing to recover: supervisor {bits(self.before)}"
        how = f" ({self.how})" if self.how else ""
        return f"{self.action}{how}: supervisor {bits(self.before)} -> {bits(self.after)}"


def describe(bits: int) -> str:
    bad = [name for bit, name in SUPERVISOR_BAD_BITS.items() if bits & bit]
    return " and ".join(bad) if bad else "ready"


def read_supervisor(cf: Any) -> int | None:
    """The supervisor's state bits through its CRTP port; None without an answer or on a
    firmware older than protocol 12."""
    if cf.platform.get_protocol_version() < SUPERVISOR_MIN_PROTOCOL:
        return None
    def answer(data: bytes) -> int | None:
        if len(data) >= 3 and data[0] == CMD_GET_STATE_BITFIELD | 0x80:
            return int.from_bytes(data[1:3], "little")
        return None

    return request(cf, CRTPPort.SUPERVISOR, SUPERVISOR_CH_INFO, bytes([CMD_GET_STATE_BITFIELD]),
                   answer, attempts=REQUEST_ATTEMPTS, timeout_s=REPLY_TIMEOUT_S)


def _settle(cf: Any, clear: int) -> int | None:
    """Poll until none of ``clear``'s bits is set (or the timeout); the last reading."""
    deadline = time.monotonic() + SETTLE_TIMEOUT_S
    bits = read_supervisor(cf)
    while (bits is None or bits & clear) and time.monotonic() < deadline:
        time.sleep(SETTLE_POLL_S)
        bits = read_supervisor(cf)
    return bits


def plan(bits: int | None, force: bool) -> str:
    """The recovery that fits the state: ``reboot``, ``crash recovery`` or ``none``."""
    if bits is not None and bits & BIT_LOCKED:
        return "reboot"
    if bits is not None and bits & BIT_CRASHED:
        return "crash recovery"
    return "reboot" if force else "none"


def recover(link: Any, *, force: bool = False, log: Log | None = None) -> Recovery:
    """Recover the Crazyflie on ``link`` (a :class:`~groundstation.flight.link.Link`, open);
    FlightError when it cannot be recovered from here. ``force``: reboot even a ready one."""
    say = log or (lambda _level, _text: None)
    before = read_supervisor(link.cf)
    action = plan(before, force)
    if action == "none":
        return Recovery("none", before, before)
    if action == "crash recovery":
        say("info", "crashed: sending the crash-recovery request")
        link.cf.supervisor.send_crash_recovery_request()
        after = _settle(link.cf, BIT_CRASHED)
        if after is not None and not after & (BIT_CRASHED | BIT_LOCKED):
            return Recovery("crash recovery", before, after)
        say("warning", "crash recovery refused (is it upright?): rebooting")
    how = reboot(link, say)
    after = _settle(link.cf, BIT_LOCKED | BIT_CRASHED)
    if after is None or after & (BIT_LOCKED | BIT_CRASHED):
        state = "no supervisor reading" if after is None else describe(after)
        raise FlightError(f"after the reboot the Crazyflie is still {state}; power-cycle it "
                          "with its power button", EXIT_FAILED)
    return Recovery("reboot", before, after, how)


def reboot(link: Any, say: Log) -> str:
    """Restart the Crazyflie's STM; returns how. The fake: ``sim.reboot`` (the link stays);
    a Crazyradio: cflib's PowerSwitch, then the link is reopened."""
    cf = link.cf
    if cf.param.toc.get_element_by_complete_name(FAKE_REBOOT_PARAM) is not None:
        say("info", "rebooting the fake (sim.reboot)")
        cf.param.set_value(FAKE_REBOOT_PARAM, "1")
        return FAKE_REBOOT_PARAM
    if scheme(link.uri) != "radio":
        raise FlightError(f"cannot reboot a Crazyflie over {scheme(link.uri)}:// (cflib "
                          "power-cycles it through a Crazyradio only); press its power button "
                          "twice, or connect over radio://", EXIT_FAILED)
    say("info", f"power-cycling the STM over the Crazyradio ({link.uri})")
    link.close()
    power_cycle(link.uri)
    time.sleep(BOOT_WAIT_S)
    link.open()
    return "STM power cycle"


def power_cycle(uri: str) -> None:
    """cflib's STM power cycle over the Crazyradio (the nRF stays on and answers)."""
    from cflib.utils.power_switch import PowerSwitch

    switch = PowerSwitch(uri)
    try:
        switch.stm_power_cycle()
    except Exception as exc:  # cflib raises a bare Exception when the nRF does not ack
        raise FlightError(f"the power cycle over {uri} got no answer ({exc}); is the Crazyflie "
                          "on and in range?", EXIT_FAILED) from exc
    finally:
        switch.close()


def reboot_command(uri: str, *, verbose: bool = False, out: Any = None) -> int:
    """``groundstation reboot``: connect, recover (a reboot unless a crash recovery is
    enough), reconnect where the reboot dropped the link, and check the vehicle afresh
    (supervisor, decks, battery). Prints one line per step; returns the exit code."""
    import sys

    from groundstation.errors import EXIT_BAD_INPUT, EXIT_OK
    from groundstation.flight.link import Link
    from groundstation.link import preflight as checks
    from groundstation.link.errors import check_uri

    out = out or sys.stdout
    problem = check_uri(uri)
    if problem is not None:
        print(f"groundstation reboot: {problem.line()}", file=sys.stderr)
        return EXIT_BAD_INPUT
    if scheme(uri) == "sim":
        print("sim:// vehicles live inside the process that flies them and every `fly` starts "
              "a fresh one: nothing to reboot (use `fly --reboot` within one process, or "
              "`groundstation sim` and udp://)", file=out)
        return EXIT_OK
    link = Link(uri, simulated=False, connect_timeout_s=10.0, connect_attempts=2,
                toc_cache_dir=None, verbose=verbose)
    try:
        Link.init_drivers(False)
        print(f"connecting to {uri}…", file=out, flush=True)
        link.open()
        result = recover(link, force=True,
                         log=lambda _level, text: print(text, file=out, flush=True))
        print(result.line(), file=out)
        cf = link.cf
        lines = [checks.check_supervisor(result.after).line()]
        try:
            lines.append(checks.check_decks(checks.read_params(cf, checks.REQUIRED_DECKS))
                         .line())
            vbat = checks.read_log_once(cf, ["pm.vbat"]).get("pm.vbat")
            lines.append(f"ok   battery: {float(vbat):.2f} V")
        except (TimeoutError, RuntimeError, KeyError) as exc:
            lines.append(f"FAIL reading the vehicle: {exc}")
        for line in lines:
            print(line, file=out)
        return EXIT_OK if all(line.startswith("ok") for line in lines) else EXIT_FAILED
    except FlightError as exc:
        print(f"groundstation reboot: {exc}", file=sys.stderr)
        return exc.exit_code
    finally:
        link.close()
