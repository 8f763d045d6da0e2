"""What ``groundstation evaluate`` shows while it flies: one line per finished run, and at a
terminal a progress bar under them (done/total, elapsed, ETA, the workers in use).

At a terminal the bar is drawn with rich (it comes with Textual) and redrawn in place; the
run lines are printed above it, whole. Anywhere else (a pipe, a file, CI logs) the same run
lines are printed plainly, with no control codes and no bar: a log should read as text.
"""

from __future__ import annotations

import sys
import time
from typing import Any, TextIO

from groundstation.evaluate.runner import RunSummary

REFRESH_PER_S = 4
"""Redraws of the bar a second: an ETA does not need more, and the CLI shares the cores
with the workers."""


def runs_bar(stream: TextIO, tail: str = "") -> Any:
    """A started rich bar of flights on ``stream``: its task's description, the bar, done of
    total, elapsed and ETA, then ``tail``; add the task with ``add_task(label, total=n)``."""
    from rich.console import Console
    from rich.progress import (
        BarColumn,
        MofNCompleteColumn,
        Progress,
        TextColumn,
        TimeElapsedColumn,
        TimeRemainingColumn,
    )

    bar = Progress(
        TextColumn("[bold]{task.description}[/]"), BarColumn(), MofNCompleteColumn(),
        TextColumn("runs"), TimeElapsedColumn(), TextColumn("elapsed, ETA"),
        TimeRemainingColumn(), TextColumn(tail),
        console=Console(file=stream), refresh_per_second=REFRESH_PER_S, transient=False)
    bar.start()
    return bar


def run_line(done: int, total: int, run: RunSummary) -> str:
    """``  7/60  chnn  s3   tumble cut   11.2 s flown  1.4 s wall``: which run, its failure
    mode (``ok`` for a run that met everything), its simulated and its wall duration."""
    width = len(str(total))
    flown = run.get("duration_s")
    flown_text = f"{flown:5.1f} s flown" if isinstance(flown, (int, float)) else " " * 13
    return (f"{done:>{width}}/{total}  {run['controller']:<5} s{run['index']:<4} "
            f"{run.get('failure', '?')!s:<16} {flown_text}  {run.get('wall_s', 0.0):5.1f} s wall")


class EvaluateProgress:
    """The display of one evaluation: :meth:`started` once, :meth:`finished` per run,
    :meth:`close` at the end (also after an error). ``quiet``: shows nothing."""

    def __init__(self, stream: TextIO | None = None, quiet: bool = False,
                 live: bool | None = None) -> None:
        self.stream = stream if stream is not None else sys.stderr
        self.quiet = quiet
        self.live = self.stream.isatty() if live is None else live
        self.total = 0
        self.done = 0
        self.workers = ""
        self._t0 = time.monotonic()
        self._bar: Any = None
        self._task: Any = None
        self._closed = False

    def started(self, total: int, workers: str) -> None:
        self.total, self.workers, self._t0 = total, workers, time.monotonic()
        if self.quiet:
            return
        if not self.live:
            self._plain(f"{total} runs on {workers}")
            return
        self._bar = runs_bar(self.stream, f"· {workers}")
        self._task = self._bar.add_task("evaluate", total=total)

    def finished(self, run: RunSummary) -> None:
        self.done += 1
        if self.quiet:
            return
        line = run_line(self.done, self.total, run)
        if self._bar is not None:
            self._bar.console.print(line, highlight=False, markup=False)
            self._bar.advance(self._task)
        else:
            self._plain(line)

    def close(self) -> None:
        """End the display (the bar stays on screen, complete); once, later calls do nothing."""
        if self._closed:
            return
        self._closed = True
        if self._bar is not None:
            self._bar.stop()
            self._bar = None
        elif not self.quiet and self.total:
            self._plain(f"{self.done}/{self.total} runs in {time.monotonic() - self._t0:.0f} s "
                        f"on {self.workers}")

    def _plain(self, line: str) -> None:
        print(line, file=self.stream, flush=True)
