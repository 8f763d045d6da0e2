"""The review screen: pick a recording in the log folder, see its summary and its traces.

It shows :mod:`groundstation.tui.recording_summary`, which is :mod:`groundstation.review`'s
summary and metrics (the same as ``groundstation review``): duration, outcome, the steps'
starts and ends and failed criteria, failsafes and e-stops, tracking / perch / controller
metrics, and z / x / pitch against their references over the whole flight. Reading a
recording takes a moment (tens of thousands of messages), so it runs in a thread worker
that only hands the finished summary back.
"""

from __future__ import annotations

from pathlib import Path

from rich.text import Text
from textual import on, work
from textual.app import ComposeResult
from textual.containers import Horizontal, Vertical, VerticalScroll
from textual.screen import Screen
from textual.widgets import Footer, OptionList, Static
from textual.widgets.option_list import Option

from groundstation.tui.keys import REVIEW_BINDINGS
from groundstation.tui.recording_summary import (
    RecordingSummary,
    list_recordings,
    summarise_recording,
)
from groundstation.tui.widgets.plot import TracePlot


class ReviewScreen(Screen[None]):
    """See the module docstring."""

    BINDINGS = REVIEW_BINDINGS

    def __init__(self, log_dir: Path, select: str | None = None) -> None:
        super().__init__()
        self.log_dir = log_dir
        self._select = select
        self.summary: RecordingSummary | None = None

    def compose(self) -> ComposeResult:
        with Horizontal(id="review-body"):
            yield OptionList(id="recordings")
            with Vertical(id="review-right"):
                with VerticalScroll(id="review-summary-box"):
                    yield Static("Pick a recording.", id="review-summary")
                yield TracePlot("z (m) vs reference", id="review-z")
                yield TracePlot("x (m) vs reference", id="review-x")
                yield TracePlot("pitch (°) vs θd", id="review-pitch")
        yield Footer()

    def on_mount(self) -> None:
        self.query_one("#recordings").border_title = f"recordings in {self.log_dir}/"
        self.query_one("#review-summary-box").border_title = "summary"
        self.action_reload()

    def action_reload(self) -> None:
        ol = self.query_one("#recordings", OptionList)
        ol.clear_options()
        files = list_recordings(self.log_dir)
        ol.add_options([Option(p.name, id=str(p)) for p in files])
        if not files:
            self.query_one("#review-summary", Static).update(
                f"No recordings in {self.log_dir}/ yet: fly one.")
            return
        target = self._select or str(files[0])
        self._select = None
        idx = next((i for i, p in enumerate(files) if str(p) == target), 0)
        ol.highlighted = idx
        self.load(str(files[idx]))

    @on(OptionList.OptionSelected, "#recordings")
    def _picked(self, event: OptionList.OptionSelected) -> None:
        self.load(str(event.option.id))

    def load(self, path: str) -> None:
        self.query_one("#review-summary", Static).update(f"reading {Path(path).name} ...")
        self._read(path)

    @work(thread=True, exclusive=True, exit_on_error=False, group="review")
    def _read(self, path: str) -> None:
        summary = summarise_recording(path)
        self.app.call_from_thread(self.show, summary)

    def show(self, summary: RecordingSummary) -> None:
        """Draw a summary (the tests call this directly with a prepared one)."""
        self.summary = summary
        text = Text("\n".join(summary.lines()),
                    style="" if summary.ok else "red")
        self.query_one("#review-summary", Static).update(text)
        s = summary.series
        t = s.get("t", [])
        self.query_one("#review-z", TracePlot).set_data(
            t, [(s.get("z", []), "bold green"), (s.get("z_ref", []), "bright_black")], 0.1)
        self.query_one("#review-x", TracePlot).set_data(
            t, [(s.get("x", []), "bold cyan"), (s.get("x_ref", []), "bright_black")], 0.1)
        self.query_one("#review-pitch", TracePlot).set_data(
            t, [(s.get("pitch", []), "bold magenta"), (s.get("pitch_ref", []), "bright_black")],
            5.0)
