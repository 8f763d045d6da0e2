"""The shipped missions load, the API behaves as documented, and schema.json keeps in step."""

from __future__ import annotations

import json
import math
from pathlib import Path

import jsonschema
import pytest
import yaml

from groundstation.mission import loader, model, schema
from groundstation.mission.loader import MissionError, Problem, check, check_text, load, summary
from groundstation.mission.model import (
    GUARD_KEYS,
    STEP_KINDS,
    Mission,
    SourcePos,
    StepKind,
    new_step,
)

ROOT = Path(__file__).resolve().parents[2]
MISSIONS = sorted((ROOT / "missions").glob("*.yaml"))
SHIPPED = ("hover", "perch_fixed", "perch_pose_change")


def test_the_three_missions_are_shipped():
    assert {p.stem for p in MISSIONS} >= set(SHIPPED)


@pytest.mark.parametrize("path", MISSIONS, ids=lambda p: p.stem)
def test_a_shipped_mission_checks_clean(path: Path):
    mission, problems = check(path)
    assert [str(p) for p in problems] == []
    assert isinstance(mission, Mission)
    assert mission.steps[0].kind == "takeoff" and mission.steps[-1].kind == "land"


@pytest.mark.parametrize("path", MISSIONS, ids=lambda p: p.stem)
def test_a_shipped_mission_validates_against_the_json_schema(path: Path):
    committed = json.loads((ROOT / "missions" / "schema.json").read_text())
    jsonschema.Draft202012Validator.check_schema(committed)
    jsonschema.validate(yaml.safe_load(path.read_text()), committed,
                        cls=jsonschema.Draft202012Validator)


def test_the_committed_schema_equals_the_generated_one():
    """Regenerate with ``uv run python -m groundstation.mission.schema``."""
    assert (ROOT / "missions" / "schema.json").read_text() == schema.json_schema_text()


def test_the_json_schema_knows_every_step_kind_and_guard_key():
    steps = schema.json_schema()["properties"]["steps"]["items"]["oneOf"]
    kinds = [next(iter(v["properties"])) for v in steps]
    assert tuple(kinds) == STEP_KINDS
    until = steps[0]["properties"]["takeoff"]["properties"]["until"]["properties"]
    assert tuple(until) == GUARD_KEYS


def test_the_json_schema_rejects_what_the_loader_rejects_by_table():
    committed = schema.json_schema()
    bad = {"steps": [{"takeoff": {"heigth": 1.0}}]}
    with pytest.raises(jsonschema.ValidationError):
        jsonschema.validate(bad, committed, cls=jsonschema.Draft202012Validator)


def test_perch_fixed_is_the_papers_case_1():
    m = load(ROOT / "missions" / "perch_fixed.yaml")
    to_point, to_wall = (s for s in m.steps if s.kind == "approach")
    perch = next(s for s in m.steps if s.kind == "perch")
    assert to_point.target_m == (0.6, 0.5, 1.5) and to_point.speed_mps == 0.3
    assert to_wall.standoff_m == 0.25 and to_wall.speed_mps == 0.15
    assert (perch.theta_d_rad, perch.ramp_s, perch.hold_s) == (1.0, 0.1, 5.0)
    assert perch.until.is_empty() and perch.timeout_s == 40  # room for the pauses, 3 touches
    assert m.world.wall_x_m == 1.06 and m.world.friction == "rubber"
    assert m.world.profile == "paper"
    assert m.transmission.mode == "event" and m.transmission.max_interval_s <= 0.25


def test_perch_pose_change_is_the_papers_case_2():
    m = load(ROOT / "missions" / "perch_pose_change.yaml")
    pose = next(s for s in m.steps if s.kind == "pose_change")
    # θ changes about the stuck tip only: z on the wall is not feasible (see the file)
    assert [t.theta_d_rad for t in pose.targets] == [0.9, 1.0]
    assert [t.z_m for t in pose.targets] == [None, None]
    approach = next(s for s in m.steps if s.kind == "approach")
    assert approach.target_m is not None and approach.target_m[1:] == (0.25, 1.0)


def test_hover_is_a_first_flight():
    m = load(ROOT / "missions" / "hover.yaml")
    assert [s.kind for s in m.steps] == ["takeoff", "hover", "land"]
    assert m.steps[0].height_m == 0.5 and m.steps[1].duration_s == 5.0


def test_defaults_fill_what_the_file_leaves_out(tmp_path: Path):
    path = tmp_path / "minimal.yaml"
    path.write_text("steps:\n  - takeoff: {height_m: 1.0}\n  - land:\n")
    m = load(path)
    assert m.name == "minimal" and m.loop_rate_hz == 100.0
    takeoff, land = m.steps
    assert takeoff.duration_s == 2.0 and takeoff.on_failure == "abort"
    assert land.duration_s == 3.0 and land.timeout_s is None
    assert takeoff.name == "1:takeoff"
    assert takeoff.pos == SourcePos(str(path), 2, 5)


def test_approach_duration_is_derived_from_distance_and_speed(tmp_path: Path):
    path = tmp_path / "a.yaml"
    path.write_text("steps:\n  - takeoff: {height_m: 1.0}\n"
                    "  - approach: {target_m: [0.6, 0.8, 1.0], speed_mps: 0.5}\n  - land:\n")
    approach = load(path).steps[1]
    assert approach.duration_s == pytest.approx(1.0 / 0.5)


def test_load_raises_mission_error_with_every_problem(tmp_path: Path):
    path = tmp_path / "bad.yaml"
    path.write_text("loop: {rate_hz: 1}\nsteps:\n  - takeoff: {height_m: 1.0}\n"
                    "  - hover: {duration_s: -1}\n  - land:\n")
    with pytest.raises(MissionError) as caught:
        load(path)
    err = caught.value
    assert isinstance(err, ValueError)
    assert [str(p) for p in err.problems] == [
        f"{path}:1:17: loop.rate_hz must be >= 10, got 1",
        f"{path}:4:25: steps[1].hover.duration_s must be >= 0, got -1",
    ]
    assert str(err) == "\n".join(str(p) for p in err.problems)


def test_a_problem_prints_as_file_line_col_message():
    assert str(Problem(SourcePos("m.yaml", 7, 5), "boom")) == "m.yaml:7:5: boom"


def test_a_missing_file_is_a_problem_not_an_exception(tmp_path: Path):
    mission, problems = check(tmp_path / "nope.yaml")
    assert mission is None and len(problems) == 1 and problems[0].pos.line == 1


def test_the_perch_window_matches_the_physics_doc():
    """The friction window: required μ at the 0.44 N cap is 0.42 at 40 g (θ = 1 rad)."""
    assert loader.perch_thrust_min_n(0.040, 1.0, 0.42) == pytest.approx(0.44, abs=0.005)
    assert loader.perch_thrust_min_n(0.040, 1.0, 0.35) > model.THRUST_CAP_N
    assert loader.perch_thrust_min_n(0.032, 1.0, 0.35) < model.THRUST_CAP_N
    assert pytest.approx(1.047, abs=1e-3) == model.TUMBLE_LIMIT_RAD


def test_a_number_friction_is_accepted():
    text = ("world: {friction: 0.45}\nvehicle: {mass_kg: 0.040}\nsteps:\n"
            "  - takeoff: {height_m: 1.0}\n  - approach: {standoff_m: 0.2}\n"
            "  - perch: {theta_d_rad: 1.0}\n  - release:\n  - land:\n")
    mission, problems = check_text(text, "f.yaml")
    assert problems == [] and mission is not None and mission.world.friction == 0.45


def test_the_summary_fits_one_screen_and_totals_the_plan():
    m = load(ROOT / "missions" / "perch_fixed.yaml")
    text = summary(m)
    lines = text.splitlines()
    assert len(lines) <= 24 and max(map(len, lines)) <= 100
    for kind in ("takeoff", "approach", "perch", "release", "land"):
        assert kind in text
    total = sum(loader.step_time_s(s) or 0.0 for s in m.steps)
    assert f"expected flight time {total:.1f} s" in text
    assert math.isclose(total, 3 + 2.6 + 1.4 + 5.1 + 1.5 + 3, abs_tol=0.1)


def test_the_mission_keeps_its_text_for_the_recording():
    path = ROOT / "missions" / "hover.yaml"
    assert load(path).text == path.read_text()


def test_a_step_kind_is_a_str_enum_and_a_step_answers_every_parameter():
    m = load(ROOT / "missions" / "hover.yaml")
    takeoff, hover, _ = m.steps
    assert takeoff.kind is StepKind.TAKEOFF and takeoff.kind == "takeoff"
    assert hover.height_m is None and hover.targets == ()  # parameters of other kinds
    assert new_step("hover", name="h", pos=hover.pos, duration_s=5.0) == \
        hover.model_copy(update={"name": "h"})


def test_keys_the_loader_fills_are_not_keys_of_a_file():
    text = ("source: x\nsteps:\n  - takeoff: {height_m: 1.0, pos: 1}\n"
            "  - approach: {standoff_m: 0.2, duration_s: 2}\n  - land:\n")
    mission, problems = check_text(text, "f.yaml")
    assert mission is None
    assert [str(p) for p in problems] == [
        "f.yaml:1:1: unknown key 'source' at the top level (expected one of: name, "
        "description, vehicle, controller, shadow_controller, loop, transmission, safety, "
        "world, steps)",
        "f.yaml:3:30: unknown key 'pos' in steps[0].takeoff (expected one of: height_m, "
        "duration_s, name, until, timeout_s, on_failure)",
        "f.yaml:4:33: unknown key 'duration_s' in steps[1].approach (expected one of: "
        "target_m, standoff_m, speed_mps, name, until, timeout_s, on_failure)",
    ]
