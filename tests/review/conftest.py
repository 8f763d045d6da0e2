"""Recordings made by real lockstep flights on the fake, flown once per session."""

from __future__ import annotations

from pathlib import Path

import pytest

from groundstation.flight.status import FlightResult
from tests.flight.conftest import fly_lockstep


def _fly_result(factory: pytest.TempPathFactory, mission: str) -> FlightResult:
    result, _session = fly_lockstep(factory.mktemp(mission.split(".")[0]), mission, seed=0)
    assert result.log_path and result.log_path.endswith(".mcap")
    return result


def _fly(factory: pytest.TempPathFactory, mission: str) -> Path:
    return Path(_fly_result(factory, mission).log_path)


@pytest.fixture(scope="session")
def case1_result(tmp_path_factory: pytest.TempPathFactory) -> FlightResult:
    """The default perch flight (perch_fixed, seed 0): its result; its recording is
    :func:`case1_log`."""
    return _fly_result(tmp_path_factory, "perch_fixed.yaml")


@pytest.fixture(scope="session")
def case1_log(case1_result: FlightResult) -> Path:
    return Path(case1_result.log_path)


@pytest.fixture(scope="session")
def case2_log(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return _fly(tmp_path_factory, "perch_pose_change.yaml")


@pytest.fixture(scope="session")
def hover_log(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return _fly(tmp_path_factory, "hover.yaml")
