"""A real lockstep flight of perch_fixed, recorded: what Foxglove and a script find in it.

One flight (real cflib on the fake, in lockstep) is shared by every test of the module."""

from __future__ import annotations

import importlib
from itertools import pairwise
from pathlib import Path
from typing import Any

import orjson
import pytest
from cflib.crazyflie.log import LogTocElement

from groundstation.flight.session import FlightOptions, FlightSession
from groundstation.link.log_plan import FLIGHT_NEEDS, Need, plan_logs
from groundstation.mission import loader
from groundstation.recording import FlightLog, Recorder
from groundstation.recording import topics as content
from groundstation.sim.toc_definitions import build_log_vars
from tests.recording.util import read_raw, validation_errors

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def flown(tmp_path_factory: pytest.TempPathFactory) -> tuple[Any, FlightSession]:
    mission = loader.load(ROOT / "missions" / "perch_fixed.yaml")
    session = FlightSession(mission, FlightOptions(
        speed="max", log_dir=str(tmp_path_factory.mktemp("flight"))))
    result = session.run()
    assert result.log_path, result.reason
    return result, session


@pytest.fixture(scope="module")
def raw(flown):
    return read_raw(flown[0].log_path)


def test_every_registered_channel_has_messages(flown):
    with FlightLog(flown[0].log_path) as log:
        counts = log.message_counts()
    assert {t for t, n in counts.items() if n == 0} == set()
    assert {"/scene", "/cf/setpoint_pose", content.ESTIMATE, content.IMU, content.FLOW,
            content.RANGERS, content.BATTERY} <= set(counts)
    assert not any(t.startswith("/cf/log/") for t in counts)
    assert counts["/cf/setpoint_pose"] == counts["/reference"]  # the reference every tick


def test_every_message_decodes_with_its_schema(raw):
    """JSON against the JSON Schema the file carries (the well-known ones are Foxglove's, as
    test_foxglove_compat checks), protobuf with Foxglove's published message classes."""
    summary, messages = raw
    per_topic: dict[str, int] = {}
    sample = []  # the first 100 of each topic: every schema, a fraction of the time
    for m in messages:
        per_topic[m.topic] = per_topic.get(m.topic, 0) + 1
        if per_topic[m.topic] <= 100:
            sample.append(m)
    assert validation_errors(summary, sample, limit=10) == []


def test_the_scene_holds_the_wall_floor_geofence_and_targets(raw, flown):
    from foxglove_schemas_protobuf.SceneUpdate_pb2 import SceneUpdate

    _, messages = raw
    scenes = [SceneUpdate.FromString(m.data) for m in messages if m.topic == "/scene"]
    assert scenes
    last = {e.id: e for e in scenes[-1].entities}
    assert set(last) == {"wall", "floor", "geofence", "path"}
    wall = last["wall"].cubes[0]
    assert wall.pose.position.x == pytest.approx(1.06 + 0.01)  # the world's wall_x_m: 1.06
    assert wall.size.y == pytest.approx(3.0) and wall.size.z == pytest.approx(2.5)
    assert len(last["geofence"].lines[0].points) == 24  # the box's 12 edges
    targets = {t.text: s.pose.position for t, s in zip(last["path"].texts,
                                                      last["path"].spheres, strict=True)}
    assert (targets["2:approach"].x, targets["2:approach"].y) == (0.6, 0.5)
    assert targets["1:takeoff"].z == pytest.approx(1.5)
    # rebuilt when the step changes: the active target is the bigger sphere
    sizes = {max(sp.size.x for sp in s.entities[-1].spheres) for s in scenes[1:]}
    assert max(sizes) > min(sp.size.x for sp in last["path"].spheres)


def test_metadata_has_the_seed_the_sim_settings_and_the_firmware(flown):
    with FlightLog(flown[0].log_path) as log:
        meta = log.metadata()
    flight = meta["flight"]
    assert flight["seed"] == "0" == flight["sim_seed"]  # the mission's world.seed
    assert flight["sim_wall_x"] == "1.06" and flight["sim_profile"] == "paper"
    assert meta["firmware"]["release"] and meta["firmware"]["platform"] == "Crazyflie 2.1"
    assert meta["firmware"]["protocol"] == "12"
    assert set(meta["log_plan"]) == {b.name for b in flown[1].plan.blocks}


def _toc(session: FlightSession) -> dict[str, str]:
    return {v.full_name: LogTocElement.types[v.type_code][0]
            for v in build_log_vars(session.vehicle)}


def _record(tmp: Path, plan: Any) -> dict[str, set[str]]:
    """Record one sample of every block of ``plan``: each topic's message paths."""
    rec = Recorder(tmp, "plan")
    rec.start()
    rec.add_log_plan([(b.name, b.period_ms, b.record_variables()) for b in plan.blocks])
    for b in plan.blocks:
        rec.record_log_block(b.name, 1000, {n: 0.0 for n, _ in b.record_variables()})
    path = rec.close()
    assert path is not None
    out: dict[str, set[str]] = {}
    _, messages = read_raw(path)
    for m in messages:
        if m.topic != "/gs/recorder":
            out.setdefault(m.topic, set()).update(
                f"{g}.{k}" for g, d in m.data.items() if isinstance(d, dict) for k in d)
    return out


def test_topic_names_do_not_change_with_the_log_plan(flown, tmp_path: Path):
    """The flight's plan and another (every 10 ms need at 20 ms, 100 ms ones at 50 ms, no
    absorbing): other blocks, the same topics, each with the same variables."""
    _, session = flown
    toc = _toc(session)
    plan_a = plan_logs(FLIGHT_NEEDS, toc)
    slower = [Need(n.name, {10: 20, 100: 50}.get(n.period_ms, n.period_ms), n.resolution,
                   n.max_abs, n.optional) for n in FLIGHT_NEEDS]
    plan_b = plan_logs(slower, toc, absorb=False)
    assert {b.name for b in plan_a.blocks} != {b.name for b in plan_b.blocks}
    a, b = _record(tmp_path / "a", plan_a), _record(tmp_path / "b", plan_b)
    assert a == b
    with FlightLog(flown[0].log_path) as log:
        assert set(a) <= set(log.topics())
    assert a[content.ESTIMATE] >= {"stateEstimate.x", "stateEstimate.pitch"}
    assert a[content.FLOW] == {"range.zrange", "motion.deltaX", "motion.deltaY", "motion.squal"}


def test_a_protobuf_channel_reads_back_as_bytes(flown):
    with FlightLog(flown[0].log_path) as log:
        sample = next(iter(log.messages("/scene")))
        est = next(iter(log.messages(content.ESTIMATE)))
    assert sample.data == {} and sample.raw
    assert orjson.loads(orjson.dumps(est.data))["stateEstimate"]["z"] >= 0.0
    importlib.import_module("foxglove_schemas_protobuf.SceneUpdate_pb2")


def test_a_topic_carried_by_two_blocks_is_one_message_per_sample(raw):
    """The flight's plan sends gyro in one 10 ms block and acc in another: /cf/imu has one
    message a tick with both."""
    _, messages = raw
    imu = [m.data for m in messages if m.topic == content.IMU]
    est = [m for m in messages if m.topic == content.ESTIMATE]
    assert abs(len(imu) - len(est)) <= 2
    assert all(set(d) == {"t_cf_ms", "gyro", "acc"} for d in imu[1:-1])


def test_a_lost_part_sends_what_the_topic_has(tmp_path: Path):
    rec = Recorder(tmp_path, "parts")
    rec.start()
    rec.add_log_block("a", [("gyro.x", "float")])
    rec.add_log_block("b", [("acc.x", "float")])
    rec.record_log_block("a", 10, {"gyro.x": 1.0})
    rec.record_log_block("b", 10, {"acc.x": 2.0})  # complete: one message
    rec.record_log_block("a", 20, {"gyro.x": 3.0})  # its partner lost…
    rec.record_log_block("a", 30, {"gyro.x": 4.0})  # …so the part goes alone
    path = rec.close()  # and the last one at the end
    with FlightLog(path) as log:
        got = [s.data for s in log.messages(content.IMU)]
    assert got == [{"t_cf_ms": 10, "gyro": {"x": 1.0}, "acc": {"x": 2.0}},
                   {"t_cf_ms": 20, "gyro": {"x": 3.0}}, {"t_cf_ms": 30, "gyro": {"x": 4.0}}]


def test_the_reference_carries_the_perch_rotations_theta_rate(raw):
    """``/reference``'s ``theta_dot_rad`` is the reference's θ rate: not zero while the perch
    tilts θd (a misread field once recorded 0 all flight long), and of θd's sign of change."""
    _, messages = raw
    refs = [m.data for m in messages if m.topic == "/reference"]  # decoded
    moving = [(a, b) for a, b in pairwise(refs) if abs(b["theta_dot_rad"]) > 1e-3]
    assert moving
    assert all((b["theta_d_rad"] - a["theta_d_rad"]) * b["theta_dot_rad"] >= 0
               for a, b in moving)
