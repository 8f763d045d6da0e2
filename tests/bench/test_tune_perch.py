"""The perch's tuning study (bench/tune_perch.py and its parts, bench/tune_parts.py): the
tunables found on PerchConfig and from ``--param``, their injection into a mission that the
loader then checks, the refusals, the pruning path, the pool, and one tiny study end to end."""

from __future__ import annotations

import importlib.util
import json
import sys
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any

import optuna
import pytest
import yaml
from pydantic import BaseModel, Field

from controllers.config import PerchConfig, load_config
from groundstation.evaluate.failure_modes import FailureMode
from groundstation.evaluate.scenarios import sample
from groundstation.mission import loader

ROOT = Path(__file__).resolve().parents[2]
FIXED = "missions/perch_fixed.yaml"


def _load_script() -> Any:
    spec = importlib.util.spec_from_file_location("tune_perch", ROOT / "bench" / "tune_perch.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules["tune_perch"] = module
    spec.loader.exec_module(module)
    return module


tune = _load_script()
parts = sys.modules["tune_parts"]  # imported by the script, from beside it


class Marked(BaseModel):
    """A config shaped as PerchConfig (a float ``mu``, a mapping ``channels``) with two fields
    marked as PerchConfig marks its tunables."""

    mu: float = 0.5
    channels: dict[str, float] = Field(default_factory=dict)
    brake_gain: float = Field(1.0, json_schema_extra={"tune": [0.25, 4.0], "log": True})
    touches: int = Field(3, json_schema_extra={"tune": [1, 5]})
    unmarked: float | None = Field(2.0)


def _text() -> str:
    return (ROOT / FIXED).read_text(encoding="utf-8")


# ---------------------------------------------------------------------------- the tunables


def test_the_marked_fields_are_the_tunables_with_their_kind() -> None:
    space = parts.marked_params(Marked)
    assert list(space) == ["brake_gain", "touches"]
    assert space["brake_gain"] == parts.Param("brake_gain", 0.25, 4.0, log=True, integer=False)
    assert space["touches"] == parts.Param("touches", 1.0, 5.0, log=False, integer=True)
    for name, p in parts.marked_params().items():  # whatever PerchConfig marks, in range
        assert name in PerchConfig.model_fields
        assert p.lo <= getattr(PerchConfig(), name) <= p.hi, name


def test_a_bad_mark_is_an_error_naming_the_field() -> None:
    class Short(BaseModel):
        k: float = Field(1.0, json_schema_extra={"tune": [1.0]})

    class Text(BaseModel):
        label: str = Field("a", json_schema_extra={"tune": [0, 1]})

    with pytest.raises(parts.ParamError, match=r"controller\.perch\.k: .*\[lo, hi\]"):
        parts.marked_params(Short)
    with pytest.raises(parts.ParamError, match=r"controller\.perch\.label is not a number"):
        parts.marked_params(Text)


def test_param_adds_or_overrides_a_range() -> None:
    space = parts.param_space(["mu=0.4:0.9", "brake_gain=0.1:10:log"], Marked)
    assert space["mu"] == parts.Param("mu", 0.4, 0.9)
    assert space["brake_gain"] == parts.Param("brake_gain", 0.1, 10.0, log=True)
    assert space["touches"].integer  # still the mark's


@pytest.mark.parametrize(("text", "why"), [
    ("mu=0.9:0.4", r"lo < hi"),
    ("mu=0.5:0.5", r"lo < hi"),
    ("mu=0:1:log", r"log-uniform range needs lo > 0"),
    ("mu=a:b", r"LO and HI must be numbers"),
    ("mu=0.1:0.2:cubic", r"expected NAME=LO:HI"),
    ("mu0.1:0.2", r"expected NAME=LO:HI"),
    ("mux=0.1:0.2", r"controller\.perch\.mux is not a field of PerchConfig"),
    ("channels=0:1", r"controller\.perch\.channels is not a number field"),
    ("touches=1.5:4", r"integer: its range needs integer ends"),
    ("mu=0:inf", r"finite"),
])
def test_a_bad_range_is_a_clear_error(text: str, why: str) -> None:
    with pytest.raises(parts.ParamError, match=why):
        parts.param_space([text], Marked)


def test_nothing_to_tune_is_an_error() -> None:
    class Bare(BaseModel):
        mu: float = 0.5

    with pytest.raises(parts.ParamError, match="nothing to tune"):
        parts.param_space([], Bare)


# ----------------------------------------------------------------------------- injection


def test_values_land_in_the_yaml_and_load_through_the_loader() -> None:
    text = _text()
    out = parts.inject(text, {"mu": 0.7})
    before, after = yaml.safe_load(text), yaml.safe_load(out)
    assert after["controller"]["perch"] == {"mu": 0.7}
    after["controller"].pop("perch")
    assert after == before  # every other key as it was
    mission = parts.checked(out, FIXED, {"mu": 0.7})
    assert load_config(mission.controller).perch.mu == 0.7
    assert parts.current_values({FIXED: out}, {"mu": None}) == {FIXED: {"mu": 0.7}}


def test_injection_keeps_the_other_perch_keys_and_makes_a_missing_section() -> None:
    data = yaml.safe_load(_text())
    data["controller"] = {"type": "chnn", "perch": {"channels": {"theta": {"rho": 2.0}}}}
    out = yaml.safe_load(parts.inject(yaml.safe_dump(data), {"mu": 0.6}))
    assert out["controller"]["perch"] == {"channels": {"theta": {"rho": 2.0}}, "mu": 0.6}
    del data["controller"]
    out = yaml.safe_load(parts.inject(yaml.safe_dump(data), {"mu": 0.6}))
    assert out["controller"] == {"perch": {"mu": 0.6}}


def test_a_value_the_loader_refuses_fails_loudly() -> None:
    bad = parts.inject(_text(), {"mu": -0.2})
    with pytest.raises(loader.MissionError, match=r"controller\.perch\.mu must be >= 0"):
        parts.checked(bad, FIXED, {"mu": -0.2})
    space = parts.param_space(["mu=-0.5:0.9"])
    with pytest.raises(loader.MissionError, match=r"mu=-0\.5"):  # the message says which end
        parts.check_ranges({FIXED: _text()}, space, {"mu": 0.5})


# -------------------------------------------------------------------------------- refusals


def test_equal_train_and_test_seeds_are_refused(capsys: pytest.CaptureFixture[str]) -> None:
    code = tune.main(["--param", "mu=0.4:0.9", "--train-seed", "7", "--test-seed", "7"])
    assert code == 2
    assert "--test-seed must differ from --train-seed" in capsys.readouterr().err


def test_a_bad_param_on_the_command_line_exits_2(capsys: pytest.CaptureFixture[str]) -> None:
    assert tune.main(["--param", "mu=0.9:0.1"]) == 2
    assert "controller.perch.mu: the range must be finite with lo < hi" in capsys.readouterr().err
    assert tune.main(["--param", "mu=0.4:0.9", "--controllers", "lqr"]) == 2
    assert "unknown controller 'lqr'" in capsys.readouterr().err


# ------------------------------------------------------------------------- score, pruning


def _run(ok: bool, failure: FailureMode, wall: bool) -> dict[str, Any]:
    return {"ok": ok, "failure": failure, "truth": {"perched_but_y": wall}, "controller": "chnn",
            "index": 0}


def test_the_value_counts_ok_then_the_wall_then_tumbles() -> None:
    runs = [_run(True, FailureMode.OK, True), _run(False, FailureMode.SLIDE_DOWN, True),
            _run(False, FailureMode.TUMBLE_CUT, False), _run(False, FailureMode.GEOFENCE, False)]
    t = parts.tally(runs)
    assert (t.runs, t.ok, t.on_wall, t.tumble) == (4, 1, 2, 1)
    assert list(t.modes) == ["ok", "tumble cut", "geofence", "slide-down"]  # FailureMode order
    assert t.value() == pytest.approx((1 + parts.WALL_WEIGHT * 2 - parts.TUMBLE_WEIGHT) / 4)
    assert t.value(0.0, 0.0) == 0.25


class FakeFlyer:
    """Runs that fail (a tumble cut each) without flying; remembers how many it handed out."""

    workers = "fake"

    def __init__(self) -> None:
        self.flown = 0

    def fly(self, tasks: Sequence[Any]) -> Iterator[tuple[int, dict[str, Any]]]:
        for i, _ in enumerate(tasks):
            self.flown += 1
            yield i, _run(False, FailureMode.TUMBLE_CUT, False)


class AlwaysPrune(optuna.pruners.BasePruner):
    def prune(self, study: Any, trial: Any) -> bool:
        return True


def test_a_trial_reports_each_batch_and_stops_flying_when_pruned() -> None:
    flyer = FakeFlyer()
    texts = {FIXED: _text()}
    objective = tune.Objective(texts, ["chnn"], parts.param_space(["mu=0.4:0.9"]),
                               sample(5, 1000), 2, flyer, parts.Display(quiet=True),
                               tune.Weights())
    study = optuna.create_study(direction="maximize", sampler=optuna.samplers.TPESampler(seed=1))
    study.optimize(objective, n_trials=1)
    t = study.trials[0]
    assert t.state == optuna.trial.TrialState.COMPLETE and flyer.flown == 5
    assert sorted(t.intermediate_values) == [0, 1, 2]  # batches of 2, 2 and 1 scenarios
    assert t.value == pytest.approx(-parts.TUMBLE_WEIGHT)
    pruned = optuna.create_study(direction="maximize", pruner=AlwaysPrune())
    flyer.flown = 0
    pruned.optimize(objective, n_trials=1)
    t = pruned.trials[0]
    assert t.state == optuna.trial.TrialState.PRUNED
    assert flyer.flown == 2 and list(t.intermediate_values) == [0]
    assert t.user_attrs["tally"]["runs"] == 2


def test_the_pool_flies_tasks_and_stays_up_between_calls() -> None:
    flyer = parts.Flyer(1, pool=True)
    try:
        text = _text().replace("hold_s: 5", "hold_s: 0.5")
        tasks = parts.make_tasks({FIXED: text}, ["chnn"], sample(1, 1000))
        tasks = [{**t, "max_duration_s": 3.0} for t in tasks]
        first = dict(flyer.fly(tasks))
        again = dict(flyer.fly(tasks))
        assert first[0]["index"] == 0 and "error" not in first[0], first[0].get("error")
        assert again[0]["failure"] == first[0]["failure"]  # the same flight, the same verdict
    finally:
        flyer.close()


# ----------------------------------------------------------------------------- end to end


def test_a_tiny_study_end_to_end(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "tune.json"
    code = tune.main(["--param", "mu=0.4:0.9", "--missions", FIXED, "--trials", "2",
                      "--train-runs", "1", "--test-runs", "1", "--jobs", "1", "--quiet",
                      "--out", str(out)])
    assert code == 0
    text = capsys.readouterr().out
    assert "## Best: trial" in text and "## Top 5 trials" in text and "## Held out" in text
    report = json.loads(out.read_text())
    trials = report["trials"]
    assert [t["state"] for t in trials] == ["COMPLETE", "COMPLETE"]
    space = parts.param_space(["mu=0.4:0.9"])  # mu, and whatever PerchConfig marks
    perch = load_config(loader.load(ROOT / FIXED).controller).perch
    assert trials[0]["baseline"]
    assert trials[0]["params"] == {name: getattr(perch, name) for name in space}
    for name, p in space.items():
        value = trials[1]["params"][name]
        assert p.lo <= value <= p.hi and value == float(f"{value:.4g}"), name
    assert all(t["tally"]["runs"] == 1 for t in trials)
    best = report["best"]
    assert best["value"] == max(t["value"] for t in trials)
    rows = report["held_out"]["rows"]
    assert {r["variant"] for r in rows} == (
        {"defaults"} if report["held_out"]["best_is_baseline"] else {"defaults", "best"})
    assert all(r["runs"] == 1 and len(r["ok_ci95"]) == 2 for r in rows)
    assert yaml.safe_load(out.with_suffix(".yaml").read_text()) == best["params"]
    assert yaml.safe_load(report["best_yaml"]) == best["params"]


def test_a_stored_study_resumes_only_with_the_same_settings(tmp_path: Path) -> None:
    storage = f"sqlite:///{tmp_path / 'study.db'}"
    args = tune.parse_args(["--param", "mu=0.4:0.9", "--storage", storage])
    space = parts.param_space(args.param)
    study = tune.make_study(args, space, {"mu": 0.5})
    assert [t.state for t in study.trials] == [optuna.trial.TrialState.WAITING]
    study.optimize(lambda trial: trial.suggest_float("mu", 0.4, 0.9), n_trials=2)
    baseline = study.trials[0]
    assert baseline.params == {"mu": 0.5} and baseline.user_attrs["baseline"]
    again = tune.make_study(args, space, {"mu": 0.5})
    assert len(again.trials) == 2  # resumed, no second baseline
    other = tune.parse_args(["--param", "mu=0.4:0.9", "--storage", storage, "--train-runs", "9"])
    with pytest.raises(ValueError, match=r"other settings \(train_runs\)"):
        tune.make_study(other, space, {"mu": 0.5})
