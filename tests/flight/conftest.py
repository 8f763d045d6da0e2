"""Shared flights: each lockstep mission is flown once per test session and inspected by many
tests (a flight costs seconds; the checks are cheap): :func:`tests.conftest.shared_flight`."""

from __future__ import annotations

import pytest

from groundstation.flight.api import fly
from tests.conftest import MISSIONS, fly_lockstep


@pytest.fixture(scope="session")
def perch_flight(shared_flight):
    """perch_fixed.yaml, seed 0, recorded: the session's case-1 flight."""
    return shared_flight("perch_fixed.yaml", seed=0)


__all__ = ["MISSIONS", "fly", "fly_lockstep"]
