"""The paper's figure (the file is produced and has the six panels) from a
recording made by a real lockstep flight of case 1 on the fake."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from groundstation.recording.reader import FlightLog
from groundstation.review.figures import PANEL_TITLES, load_figure_data, make_figure, write_figure

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


@pytest.fixture
def perch_log(case1_log: Path) -> Path:
    """The session's recorded flight of case 1 (perch_fixed.yaml, seed 0; tests/review/
    conftest.py)."""
    return case1_log


def test_write_figure_makes_a_png(perch_log: Path, tmp_path: Path) -> None:
    out = tmp_path / "sub" / "case1.png"
    with FlightLog(perch_log) as log:
        assert write_figure(log, out) == out
    data = out.read_bytes()
    assert data.startswith(PNG_MAGIC)
    assert len(data) > 50_000  # six panels of lines, not an empty canvas


def test_figure_has_the_six_panels_of_the_paper(perch_log: Path) -> None:
    with FlightLog(perch_log) as log:
        fig = make_figure(log)
    assert len(fig.axes) == 6
    assert [ax.get_title(loc="left") for ax in fig.axes] == list(PANEL_TITLES)
    for ax in fig.axes:
        assert ax.lines, f"{ax.get_title(loc='left')}: nothing drawn"
        assert ax.get_ylabel().endswith(")"), "every y axis carries its unit"
    # references dashed: x, y, z, pitch (θ_d) and the weight line on the force panel
    for ax in fig.axes[:5]:
        assert any(line.get_linestyle() == "--" for line in ax.lines)


def test_figure_data_follows_the_recording(perch_log: Path) -> None:
    with FlightLog(perch_log) as log:
        data = load_figure_data(log)
        n_pose = log.message_counts()["/cf/pose"]
    t, est = data.series["est"]
    assert len(t) == n_pose and t[0] >= 0.0
    assert np.all(np.diff(t) >= 0)
    # the perch phase is shaded, and the touch and the perched events are marked
    assert "perch" in [name for _, _, name in data.phases]
    kinds = {kind for _, kind, _ in data.events}
    assert "touch" in kinds
    # θ_d of case 1 is 1 rad, and the estimate reaches it on the wall
    _, ref = data.series["ref"]
    assert np.nanmax(ref["theta_d"]) == pytest.approx(1.0)
    assert np.nanmax(est["pitch"]) > 0.8
    # the perch law's pitch torque exists while on the wall, nowhere else
    _, ctl = data.series["ctl"]
    assert np.isfinite(ctl["tau"]).any() and np.isnan(ctl["tau"]).any()


def test_the_evaluation_figure_gives_each_meaning_its_own_colour() -> None:
    """evaluation.png: "truth perched" and an outcome such as "tumble cut" once shared the
    default cycle's orange. The success bars and the outcomes have fixed colours, one per
    meaning (mission ok and an ok run are the same meaning, and the same green)."""
    from groundstation.evaluate.failure_modes import FailureMode
    from groundstation.evaluate.report import MODE_COLOURS, SUCCESS_COLOURS

    assert set(MODE_COLOURS) == set(FailureMode)  # every outcome has one (no KeyError)
    assert len(set(MODE_COLOURS.values())) == len(MODE_COLOURS)
    assert len(set(SUCCESS_COLOURS.values())) == len(SUCCESS_COLOURS)
    shared = set(SUCCESS_COLOURS.values()) & set(MODE_COLOURS.values())
    assert shared == {SUCCESS_COLOURS["mission_ok"]} == {MODE_COLOURS[FailureMode.OK]}
