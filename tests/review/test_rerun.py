"""Re-flying a recording with another controller (``groundstation rerun``): same
mission text, seed and sim:// scene, another controller, a new recording."""

from __future__ import annotations

from pathlib import Path
from urllib.parse import parse_qsl

import pytest

from groundstation.flight.session import FlightOptions, FlightSession
from groundstation.mission import loader
from groundstation.recording import Recorder
from groundstation.recording.reader import FlightLog
from groundstation.review.recorded import flight_info, mission_text
from groundstation.review.rerun import refly_uri, rerun

MISSIONS = Path(__file__).resolve().parents[2] / "missions"


@pytest.fixture(scope="module")
def hover_log(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A recorded lockstep hover.yaml flight with the mission's own controller (chnn)."""
    log_dir = tmp_path_factory.mktemp("hover-flight")
    mission = loader.load(MISSIONS / "hover.yaml")
    result = FlightSession(mission, FlightOptions(speed="max", seed=7, log_dir=log_dir)).run()
    assert result.log_path is not None
    return Path(result.log_path)


def _query(uri: str) -> dict[str, str]:
    return dict(parse_qsl(uri.partition("?")[2]))


def test_rerun_with_pid_records_the_same_flight_with_another_controller(
        hover_log: Path, tmp_path: Path) -> None:
    result, new_path = rerun(hover_log, "pid", log_dir=tmp_path, in_process=True)
    assert new_path.exists() and new_path.parent == tmp_path and new_path.suffix == ".mcap"
    assert result.controller == "pid"
    with FlightLog(hover_log) as old, FlightLog(new_path) as new:
        before, after = flight_info(old), flight_info(new)
        assert before["controller"] == "chnn"
        assert after["controller"] == "pid"
        assert after["seed"] == before["seed"] == "7"
        assert mission_text(new) == mission_text(old)
        assert after["mission_sha256"] == before["mission_sha256"]
        # the same scene and faults; only the vehicle id (a fresh one) differs
        assert _query(after["uri"]) == _query(before["uri"])
        assert after["uri"].split("?")[0] != before["uri"].split("?")[0]
        assert new.message_counts()["/cf/setpoint"] > 100


def test_rerun_defaults_to_the_original_directory(hover_log: Path) -> None:
    _, new_path = rerun(hover_log, "fl", in_process=True)
    assert new_path.parent == hover_log.parent and new_path != hover_log
    with FlightLog(new_path) as new:
        assert flight_info(new)["controller"] == "fl"


def test_the_refly_uri_keeps_scene_and_faults_and_bad_controllers_are_refused(
        hover_log: Path) -> None:
    assert refly_uri("sim://flight-1-ab?profile=paper&seed=3&loss=0.1&speed=lockstep") == \
        "sim://?profile=paper&seed=3&loss=0.1"
    with pytest.raises(ValueError, match="one of"):
        rerun(hover_log, "lqr")


@pytest.mark.parametrize("uri", ["radio://0/80/2M/E7E7E7E7E7", "usb://0", "udp://127.0.0.1"])
def test_a_hardware_recording_cannot_be_reflown(tmp_path: Path, uri: str) -> None:
    text = (MISSIONS / "hover.yaml").read_text()
    rec = Recorder(tmp_path, "hover", flight_info={"uri": uri, "controller": "chnn"},
                   mission_text=text)
    rec.start()
    path = rec.close()
    assert path is not None
    with pytest.raises(ValueError, match=r"needs a sim:// recording"):
        rerun(path, "pid", in_process=True)
