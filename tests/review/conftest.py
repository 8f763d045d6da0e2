"""Recordings made by real lockstep flights on the fake, flown once per session (the
session's shared flights, tests/conftest.py: the flight another test asked for is reused)."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import pytest

from groundstation.flight.status import FlightResult
from tests.conftest import CASE2_SEED


def _fly_result(shared_flight: Callable, mission: str, seed: int = 0) -> FlightResult:
    result, _session = shared_flight(mission, seed=seed)
    assert result.log_path and result.log_path.endswith(".mcap")
    return result


@pytest.fixture(scope="session")
def case1_result(shared_flight: Callable) -> FlightResult:
    """The default perch flight (perch_fixed, seed 0): its result; its recording is
    :func:`case1_log`."""
    return _fly_result(shared_flight, "perch_fixed.yaml")


@pytest.fixture(scope="session")
def case1_log(case1_result: FlightResult) -> Path:
    return Path(case1_result.log_path)


@pytest.fixture(scope="session")
def case2_log(shared_flight: Callable) -> Path:
    return Path(_fly_result(shared_flight, "perch_pose_change.yaml", CASE2_SEED).log_path)


@pytest.fixture(scope="session")
def hover_log(shared_flight: Callable) -> Path:
    return Path(_fly_result(shared_flight, "hover.yaml").log_path)
