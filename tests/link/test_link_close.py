"""Closing the flight's link: on sim:// cflib's close runs off the caller's path, and ends."""

from __future__ import annotations

import threading

import pytest

from groundstation.flight import link as flight_link
from groundstation.flight.link import Link
from groundstation.sim import registry
from tests.conftest import unique_uri


def test_a_sim_link_closes_on_a_thread_of_its_own_and_cflib_stops(
        monkeypatch: pytest.MonkeyPatch) -> None:
    closers: list[threading.Thread] = []
    close = flight_link._close_link

    def recording_close(cf: object) -> None:
        closers.append(threading.current_thread())
        close(cf)  # type: ignore[arg-type]

    monkeypatch.setattr(flight_link, "_close_link", recording_close)
    uri = unique_uri("speed=lockstep&seed=1")
    Link.init_drivers(True)
    link = Link(uri, simulated=True, connect_timeout_s=5.0, connect_attempts=1,
                toc_cache_dir=None)
    cf = link.open()
    ping = cf.link_statistics.latency._ping_thread_instance
    assert ping is not None and ping.is_alive()
    try:
        link.close()
        assert link.cf is None
        for t in threading.enumerate():
            if t.name == "link-close":
                t.join(5.0)
        (closer,) = closers
        assert closer is not threading.main_thread()
        assert not closer.daemon  # the process waits for it before it exits
        assert not cf.is_connected() and cf.link is None
        assert not ping.is_alive()  # cflib's ping thread was stopped and joined
        link.close()  # idempotent
        assert len(closers) == 1
    finally:
        registry.remove(uri)
