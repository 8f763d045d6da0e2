"""Shared flights: each lockstep mission is flown once per test session and inspected by many
tests (a flight costs seconds; the checks are cheap)."""

from __future__ import annotations

from pathlib import Path

import pytest

from groundstation.flight.api import fly
from groundstation.flight.session import FlightSession
from groundstation.flight.status import FlightResult
from groundstation.mission import loader

MISSIONS = Path(__file__).resolve().parents[2] / "missions"


def fly_lockstep(tmp_path: Path, mission: str = "perch_fixed.yaml", seed: int = 0,
                 **options) -> tuple[FlightResult, FlightSession]:
    m = loader.load(MISSIONS / mission)
    from groundstation.flight.session import FlightOptions

    opts = FlightOptions(speed="max", seed=seed, log_dir=str(tmp_path), **options)
    session = FlightSession(m, opts)
    return session.run(), session


@pytest.fixture(scope="session")
def perch_flight(tmp_path_factory):
    return fly_lockstep(tmp_path_factory.mktemp("perch"), "perch_fixed.yaml", seed=0)


__all__ = ["MISSIONS", "fly", "fly_lockstep"]
