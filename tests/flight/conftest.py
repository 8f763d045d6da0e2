"""Shared flights: each lockstep mission is flown once per test session and inspected by many
tests (a flight costs seconds; the checks are cheap): :func:`tests.conftest.shared_flight`."""

from __future__ import annotations

from collections.abc import Iterator

import pytest

from groundstation.flight.api import fly
from groundstation.flight.link import Link
from groundstation.sim import SimVehicle, registry
from tests.conftest import MISSIONS, fly_lockstep, unique_uri


@pytest.fixture(scope="session")
def perch_flight(shared_flight):
    """perch_fixed.yaml, seed 0, recorded: the session's case-1 flight."""
    return shared_flight("perch_fixed.yaml", seed=0)


@pytest.fixture
def lockstep_link() -> Iterator[tuple[Link, SimVehicle]]:
    """The flight's own :class:`Link` (no retries, no TOC cache), open to a fresh lockstep
    fake (seed 3), and the fake; closed and the fake dropped afterwards."""
    uri = unique_uri("speed=lockstep&seed=3")
    link = Link(uri, simulated=True, connect_timeout_s=10.0, connect_attempts=1,
                toc_cache_dir="")
    Link.init_drivers(True)
    vehicle = registry.vehicle_for_uri(uri)
    link.open()
    yield link, vehicle
    link.close()
    registry.remove(uri)


__all__ = ["MISSIONS", "fly", "fly_lockstep"]
