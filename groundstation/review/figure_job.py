"""``review --png`` drawn beside the text review, not after it.

Importing matplotlib costs about as much CPU as the whole text review (≈ 1.1 s). Where the
platform can ``fork``, a child process (a copy of this one: nothing imported so far is
imported again) imports matplotlib and waits, while this process computes the summary and
then reads the figure's series (:func:`~groundstation.review.figures.load_figure_data`, one
streaming pass) and hands them over; the child draws and writes the PNG. On two cores the
import and the text review overlap. Without ``fork`` the figure is drawn here, in turn.
A write that fails is an :class:`~groundstation.review.outputs.OutputPathError` (one line).
"""

from __future__ import annotations

import multiprocessing as mp
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Any

from groundstation.recording.reader import FlightLog
from groundstation.review.outputs import OutputPathError, write_error

if TYPE_CHECKING:
    from groundstation.review.figure_data import FigureData


def _child(png: Path, conn: Any) -> None:
    """Import the drawing side first (the long part), then draw what the parent sends."""
    try:
        from groundstation.review.figures import save_figure

        data = conn.recv()
        conn.send(("ok", str(save_figure(data, png))))
    except EOFError:  # the parent gave up
        pass
    except OSError as exc:
        conn.send(("error", str(write_error("--png", png, exc))))
    except Exception as exc:  # the parent reports it, as one line
        conn.send(("error", f"--png {png}: the figure failed: {type(exc).__name__}: {exc}"))
    finally:
        conn.close()


class FigureJob:
    """The figure into ``png`` (its path checked already): a drawing process started at
    once where ``fork`` exists; :meth:`result` gives it the data and waits for the file."""

    def __init__(self, png: Path) -> None:
        self.png = png
        self._proc: Any = None
        if "fork" in mp.get_all_start_methods():
            for stream in (sys.stdout, sys.stderr):  # the child must not repeat their buffers
                stream.flush()
            ctx = mp.get_context("fork")
            self._conn, child_conn = ctx.Pipe()
            self._proc = ctx.Process(target=_child, args=(png, child_conn),
                                     name="review-figure", daemon=True)
            self._proc.start()
            child_conn.close()

    def result(self, log: FlightLog, data: FigureData | None = None) -> Path:
        """Draw ``log``'s figure (from ``data`` if the review's pass gathered it already, see
        :class:`~groundstation.review.figure_data.FigureAcc`); the PNG's path once written.
        Raises :class:`OutputPathError` if it was not."""
        if data is None:
            from groundstation.review.figure_data import load_figure_data

            data = load_figure_data(log)
        if self._proc is None:
            from groundstation.review.figures import save_figure

            try:
                return save_figure(data, self.png)
            except OSError as exc:
                raise write_error("--png", self.png, exc) from None
        try:
            self._conn.send(data)
            kind, text = self._conn.recv()
        except (EOFError, BrokenPipeError):
            kind, text = "error", f"--png {self.png}: the figure's process ended without it"
        finally:
            self._conn.close()
            self._proc.join()
            self._proc = None
        if kind != "ok":
            raise OutputPathError(text)
        return Path(text)

    def cancel(self) -> None:
        """Stop a job whose result is no longer wanted."""
        if self._proc is not None:
            self._conn.close()
            self._proc.terminate()
            self._proc.join()
            self._proc = None
