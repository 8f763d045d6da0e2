"""The console's pure parts: the keymap (remappable, an e-stop that cannot be made to
depend on focus), the formatting thresholds, what the monitor derives from the state stream,
and the recording summary."""

from __future__ import annotations

from dataclasses import replace

import pytest

from groundstation.flight.status import FlightStatus
from groundstation.mission import loader
from groundstation.tui import format as fmt
from groundstation.tui.keys import APP_BINDINGS, KeymapError, load_keymap, validate_keymap
from groundstation.tui.monitor import FlightMonitor
from groundstation.tui.recording_summary import summarise_recording
from groundstation.tui.screens.crazyflie import ALL_GROUPS, filter_params
from tests.tui.conftest import HOVER


def test_the_estop_is_an_app_level_priority_binding_on_non_printable_keys():
    estop = next(b for b in APP_BINDINGS if b.id == "estop")
    assert estop.priority and estop.action == "estop"
    assert estop.key == "f12,ctrl+e"


def test_a_keymap_remaps_by_id_from_a_file_and_the_environment(tmp_path):
    f = tmp_path / "keys.yaml"
    f.write_text("hold: space\nestop: f11,ctrl+e\n")
    assert load_keymap(f, env="abort=x") == {"hold": "space", "estop": "f11,ctrl+e",
                                             "abort": "x"}


@pytest.mark.parametrize("keys", ["space", "e", "f12,!", "shift+e"])
def test_a_keymap_that_would_let_an_input_swallow_the_estop_is_refused(keys):
    with pytest.raises(KeymapError, match="estop"):
        validate_keymap({"estop": keys})


def test_an_unknown_binding_id_is_refused():
    with pytest.raises(KeymapError, match="unknown key binding id 'hodl'"):
        validate_keymap({"hodl": "h"})


def test_battery_colours_by_the_missions_minimum():
    assert fmt.battery_style(3.9, 3.3) == "green"
    assert fmt.battery_style(3.5, 3.3) == "yellow"  # within 0.3 V of the minimum
    assert fmt.battery_style(3.3, 3.3) == "bold red"


def test_supervisor_bits_name_the_alarm_first():
    assert fmt.supervisor_summary(0x001B) == ("flying", "green")
    assert fmt.supervisor_summary(0x0040 | 0x0002)[0] == "LOCKED"
    assert fmt.supervisor_summary(-1)[0] == "no reading"


def test_the_monitor_tracks_steps_progress_rate_and_events():
    mission = loader.load(HOVER)
    m = FlightMonitor(mission)
    st = FlightStatus(state="flying", t_s=0.0, step_index=0, step_name="1:takeoff", ticks=0)
    for i in range(1, 61):  # 3 s of mission time at 20 frames/s, 5 ticks a frame
        t = i * 0.05
        step = 0 if t < 2.0 else 1
        st = replace(st, t_s=t, step_index=step, step_name=f"{step + 1}:"
                     + ("takeoff" if step == 0 else "hover"), ticks=5 * i)
        m.update(i, st, now_s=t)
    views = m.steps()
    assert [v.state for v in views] == ["done", "current", "pending"]
    assert views[1].progress == pytest.approx(1.0 / 5.0, abs=0.02)  # 1 s of the 5 s hover
    assert m.loop_rate_hz == pytest.approx(100.0)
    events = m.drain_events()
    assert "state flying" in events[0] and any("step 2:hover" in e for e in events)
    assert len(m.series["t"]) == 60


def test_param_filter_by_group_and_search():
    rows = [{"name": "stabilizer.controller"}, {"name": "sim.lossUp"},
            {"name": "sim.lossDown"}]
    assert [r["name"] for r in filter_params(rows, "sim", "")] == ["sim.lossUp", "sim.lossDown"]
    assert [r["name"] for r in filter_params(rows, ALL_GROUPS, "LOSSU")] == ["sim.lossUp"]


def test_an_unfinished_recording_is_summarised_as_needing_recovery(tmp_path):
    part = tmp_path / "x.mcap.part"
    part.write_bytes(b"\x89MCAP0\r\n")
    s = summarise_recording(part)
    assert not s.ok and "groundstation recover" in s.error
