"""Event-triggered setpoints against periodic sending, on one lockstep hover each (same seed):
the event mode sends fewer setpoint packets and both flights succeed. The full comparison
(seeds, thresholds, the perch) is ``bench/transmission_modes.py``."""

from __future__ import annotations

from groundstation.flight.session import FlightOptions, FlightSession
from groundstation.mission import loader
from tests.flight.conftest import MISSIONS

EVENT_SECTION = """
transmission:
  mode: event
  threshold: 0.5
  max_interval_s: 0.1
"""


def _fly(mission, tmp_path, seed: int = 3):
    opts = FlightOptions(speed="max", seed=seed, log_dir=str(tmp_path), record=False)
    return FlightSession(mission, opts).run()


def test_event_mode_sends_fewer_setpoints_than_periodic_and_both_hover(tmp_path):
    path = MISSIONS / "hover.yaml"
    periodic = loader.load(path)
    assert periodic.transmission.mode == "periodic"
    event, problems = loader.check_text(path.read_text() + EVENT_SECTION, str(path))
    assert not problems and event is not None
    assert event.transmission.mode == "event"

    rp = _fly(periodic, tmp_path / "periodic")
    re = _fly(event, tmp_path / "event")

    assert rp.ok, rp.reason
    assert re.ok, re.reason
    ticks = rp.loop["ticks"]
    assert rp.loop["setpoints_sent"] >= ticks - 2          # every tick
    assert rp.loop["setpoints_skipped"] == 0
    sent = re.loop["setpoints_sent"]
    assert sent < 0.6 * rp.loop["setpoints_sent"]
    assert re.loop["setpoints_skipped"] > 0
    # never quieter than max_interval_s (10 ticks): the firmware's 0.5 s watchdog stays fed
    assert sent >= re.loop["ticks"] / 10 - 2
    # and the saving costs little tracking (deterministic in lockstep; loose on purpose)
    assert rp.tracking_rmse_m is not None and re.tracking_rmse_m is not None
    assert re.tracking_rmse_m < 1.5 * rp.tracking_rmse_m + 0.01
