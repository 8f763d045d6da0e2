"""The flight's cflib link: drivers, connect with a timeout and retries, link statistics, log
blocks, synchronous parameter writes, and the teardown.

cflib alone waits forever on a lost reply, so every wait here has a timeout. The simulator's
``sim://`` driver is registered with cflib only for a ``sim://`` URI, at connect time (the
one import of :mod:`groundstation.sim` in the flight): a radio flight never loads the
simulator or numba (docs/architecture.md, the URI contract). The e-stop does not go through
this object: it uses the ``Crazyflie`` directly, whatever this object is doing.
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable
from typing import Any

from cflib.crazyflie import Crazyflie

from groundstation.errors import FlightError
from groundstation.link import toc_cache
from groundstation.link.errors import check_uri, classify, probe_hardware, quiet_cflib

log = logging.getLogger("groundstation.flight")

LOG_BLOCK_START_TIMEOUT_S = 3.0
"""Longest wait for the Crazyflie to confirm every log block (a few round trips each)."""
LOG_BLOCK_POLL_S = 0.001
"""How often the confirmations are polled (real time; the fake answers at once)."""
LINK_STATS = {
    "link_quality_updated": "link_quality_pct",
    "latency_updated": "latency_ms",
    "uplink_rate_updated": "uplink_rate_pps",
    "downlink_rate_updated": "downlink_rate_pps",
    "uplink_rssi_updated": "uplink_rssi",
}
"""cflib's ``link_statistics`` callers → the names of :attr:`Link.stats` (and of the
``/link/quality`` record, docs/recording.md)."""


def register_sim_driver() -> None:
    """Put the fake Crazyflie's ``sim://`` driver in cflib's driver list (sim:// only)."""
    import groundstation.sim  # the one import of the simulator in the flight

    groundstation.sim.register()


def sim_vehicle(uri: str) -> Any:
    """The simulated vehicle a ``sim://`` URI names (created on first use); ValueError for a
    malformed URI."""
    from groundstation.sim import registry

    return registry.vehicle_for_uri(uri)


def forget_sim_vehicle(uri: str) -> None:
    """Drop the simulated vehicle of a flight that created its own."""
    from groundstation.sim import registry

    registry.remove(uri)


class Link:
    """One flight's connection to one Crazyflie; :attr:`cf` is None until :meth:`open`."""

    def __init__(self, uri: str, *, simulated: bool, connect_timeout_s: float,
                 connect_attempts: int, toc_cache_dir: str | None,
                 verbose: bool = False) -> None:
        self.uri = uri
        self.verbose = verbose
        """Show cflib's own log (``--verbose``); else it stays quiet (:func:`quiet_cflib`)."""
        self.simulated = simulated
        self.connect_timeout_s = connect_timeout_s
        self.connect_attempts = connect_attempts
        self.toc_cache_dir = toc_cache_dir
        self.cf: Crazyflie | None = None
        self.stats: dict[str, float] = {}
        """cflib's latest link statistics (:data:`LINK_STATS`), ``connected`` 0 once lost."""

    @staticmethod
    def init_drivers(simulated: bool) -> None:
        """cflib's drivers, and the simulator's for a ``sim://`` flight."""
        import cflib.crtp

        cflib.crtp.init_drivers()
        if simulated:
            register_sim_driver()

    def open(self) -> Crazyflie:
        """Connect, ``connect_attempts`` times at most, each within ``connect_timeout_s``;
        FlightError with the one-line cause and fix (:mod:`groundstation.link.errors`) if none
        succeeds, at once when retrying cannot help (a bad URI, no dongle, no permission)."""
        quiet_cflib(self.verbose)
        problem = check_uri(self.uri) or probe_hardware(self.uri)
        if problem is not None:
            raise FlightError(problem.line(), problem.exit_code)
        cache = toc_cache.cache_dir(self.simulated, self.toc_cache_dir)
        if cache is None:
            toc_cache.quiet_uncached_warning()
        last_error = ""
        for attempt in range(1, max(1, self.connect_attempts) + 1):
            cf = Crazyflie(rw_cache=cache)
            ok = threading.Event()
            failed: list[str] = []

            def on_failed(_uri: str, msg: str, ok: threading.Event = ok,
                          failed: list[str] = failed) -> None:
                failed.append(msg)
                ok.set()

            cf.fully_connected.add_callback(lambda _uri, ok=ok: ok.set())
            cf.connection_failed.add_callback(on_failed)
            cf.open_link(self.uri)
            # the fake answers requests at once, even in lockstep: no time has to pass, and
            # none does, so a seeded lockstep flight starts from the same simulated instant
            ok.wait(self.connect_timeout_s)
            if ok.is_set() and not failed:
                self.cf = cf
                self._watch(cf)
                return cf
            problem = classify(self.uri, failed[0] if failed else (
                f"no answer within {self.connect_timeout_s:g} s"))
            try:
                cf.close_link()
            except Exception as exc:  # cflib's drivers raise anything from a half-open link
                log.debug("closing the failed link: %r", exc)
            if not problem.retry:
                raise FlightError(problem.line(), problem.exit_code)
            last_error = problem.line()
            log.warning("connect attempt %d to %s failed: %s", attempt, self.uri, last_error)
        raise FlightError(f"cannot connect: {last_error} ({self.connect_attempts} attempts)")

    def _watch(self, cf: Crazyflie) -> None:
        cf.connection_lost.add_callback(self._on_connection_lost)
        for caller, key in LINK_STATS.items():
            getattr(cf.link_statistics, caller).add_callback(self._stat_setter(key))

    def _stat_setter(self, key: str) -> Callable[[float], None]:
        stats = self.stats

        def put(value: float) -> None:
            stats[key] = float(value)

        return put

    def _on_connection_lost(self, _uri: str, msg: str) -> None:
        self.stats["connected"] = 0.0
        log.error("connection lost: %s", msg)

    def start_log_blocks(self, plan: Any, on_block: Callable[[str, int, Any], None]) -> None:
        """Add and start the plan's log blocks (decoded samples to ``on_block(name, cf_ms,
        values)``), then wait, without advancing a lockstep clock, until the Crazyflie
        confirmed every one: the first samples then come from the same tick in every seeded
        run."""
        assert self.cf is not None
        configs: list[Any] = []
        for lc, decode in plan.log_configs():
            name = lc.name

            def cb(ts: int, data: dict[str, Any], _lc: Any, name: str = name,
                   decode: Callable[..., Any] = decode) -> None:
                on_block(name, ts, decode(data))

            lc.data_received_cb.add_callback(cb)
            self.cf.log.add_config(lc)
            lc.start()
            configs.append(lc)
        deadline = time.monotonic() + LOG_BLOCK_START_TIMEOUT_S
        while not all(lc.started for lc in configs) and time.monotonic() < deadline:
            time.sleep(LOG_BLOCK_POLL_S)
        if not all(lc.started for lc in configs):
            bad = ", ".join(lc.name for lc in configs if not lc.started)
            raise FlightError(f"preflight: the Crazyflie did not start the log blocks ({bad})")

    def set_params_sync(self, values: dict[str, str], timeout_s: float) -> bool:
        """Write params and wait (real time, never a lockstep clock: the fake answers at
        once) until the Crazyflie echoed every one; False after ``timeout_s``."""
        cf = self.cf
        assert cf is not None
        pending = dict(values)
        done = threading.Event()
        callbacks = []
        for full, value in values.items():
            group, name = full.split(".")

            def cb(_name: str, text: str, full: str = full, value: str = value) -> None:
                try:
                    echoed = float(text) == float(value)
                except (TypeError, ValueError):  # not a number: not our echo
                    return
                if echoed:
                    pending.pop(full, None)
                    if not pending:
                        done.set()

            cf.param.add_update_callback(group=group, name=name, cb=cb)
            callbacks.append((group, name, cb))
        for full, value in values.items():
            cf.param.set_value(full, value)
        ok = done.wait(timeout_s)
        for group, name, cb in callbacks:
            try:
                cf.param.remove_update_callback(group=group, name=name, cb=cb)
            except (KeyError, ValueError) as exc:  # already gone with a closing link
                log.debug("removing a param callback: %r", exc)
        return ok

    def param_values(self) -> dict[str, Any]:
        """Every parameter's value as cflib holds it (the recording's ``cf_params``)."""
        assert self.cf is not None
        param = self.cf.param
        values: dict[str, Any] = {}
        for group, names in param.toc.toc.items():
            for name in names:
                full = f"{group}.{name}"
                try:
                    values[full] = param.get_value(full)
                except Exception as exc:  # cflib raises a bare Exception for an unread value
                    log.debug("param %s: %r", full, exc)
        return values

    def close(self) -> None:
        """Delete the log blocks and close the link (idempotent; never raises)."""
        cf = self.cf
        if cf is None:
            return
        try:
            for lc in list(cf.log.log_blocks):
                lc.delete()
        except Exception as exc:  # a dead link fails in the driver, with any exception
            log.debug("deleting log blocks: %r", exc)
        if self.simulated:  # off the run's path: see _close_link
            threading.Thread(target=_close_link, args=(cf,), name="link-close").start()
        else:
            _close_link(cf)
        self.cf = None


def _close_link(cf: Crazyflie) -> None:
    """cflib's close (never raises). It ends by joining cflib's ping thread, which sleeps
    0.1 s between pings: on ``sim://`` :meth:`Link.close` runs it on a thread of its own, so
    that a run does not wait out that sleep (an evaluation's worker flies the next run
    meanwhile); the thread is not a daemon, so the process still waits for it to exit."""
    try:
        cf.close_link()
    except Exception as exc:  # a dead link fails in the driver, with any exception
        log.debug("closing the link: %r", exc)

