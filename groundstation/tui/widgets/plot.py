"""A cheap live trace: braille dots drawn by ``render_line``, one Segment per colour run.

Why not a plotting library: a chart of this size costs a good part of a core at 10 Hz, and
the flight screen has three (docs/tui.md, frames, not queues). This widget
computes its dot grid with numpy only when new data arrives (the screen sends it at ≤ 10 Hz)
and otherwise just hands back the cached strips (Memray's ``MemoryGraph`` pattern).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from rich.segment import Segment
from rich.style import Style
from textual.strip import Strip
from textual.widget import Widget

# braille dot bits by (column 0/1, row 0..3 from the top)
_BITS = np.array([[0x01, 0x02, 0x04, 0x40], [0x08, 0x10, 0x20, 0x80]], dtype=np.int32)
AXIS_WIDTH = 7


class TracePlot(Widget):
    """Series against time; the first series wins a cell it shares with another.

    ``set_data(t, [(values, colour), ...], floor_span)``: the y range is the data's, widened
    to at least ``floor_span`` so a still signal does not fill the plot with noise.
    """

    DEFAULT_CSS = """
    TracePlot { height: 8; }
    """

    def __init__(self, title: str, unit: str = "", *, id: str | None = None,
                 classes: str | None = None) -> None:
        super().__init__(id=id, classes=classes)
        self.border_title = title
        self.unit = unit
        self._t: np.ndarray = np.zeros(0)
        self._series: list[tuple[np.ndarray, str]] = []
        self._floor_span = 0.1
        self._strips: list[Strip] = []
        self._drawn_size: tuple[int, int] = (0, 0)

    def set_data(self, t: Sequence[float] | np.ndarray,
                 series: list[tuple[Sequence[float] | np.ndarray, str]],
                 floor_span: float = 0.1) -> None:
        self._t = np.asarray(t, dtype=float)
        self._series = [(np.asarray(v, dtype=float), c) for v, c in series]
        self._floor_span = floor_span
        self._strips = []
        self.refresh()

    def render_line(self, y: int) -> Strip:
        w, h = self.content_size.width, self.content_size.height
        if (w, h) != self._drawn_size or not self._strips:
            self._drawn_size = (w, h)
            self._strips = self._draw(w, h)
        return self._strips[y] if 0 <= y < len(self._strips) else Strip.blank(w)

    def _range(self) -> tuple[float, float]:
        vals = [v[np.isfinite(v)] for v, _ in self._series if len(v)]
        vals = [v for v in vals if len(v)]
        if not vals:
            return -self._floor_span / 2, self._floor_span / 2
        lo = float(min(v.min() for v in vals))
        hi = float(max(v.max() for v in vals))
        if hi - lo < self._floor_span:
            mid = (hi + lo) / 2
            lo, hi = mid - self._floor_span / 2, mid + self._floor_span / 2
        pad = (hi - lo) * 0.05
        return lo - pad, hi + pad

    def _draw(self, w: int, h: int) -> list[Strip]:
        axis_style = Style(dim=True)
        pw = max(1, w - AXIS_WIDTH)
        if h <= 0:
            return []
        lo, hi = self._range()
        labels = {0: f"{hi:+.2f}", h - 1: f"{lo:+.2f}"}
        if h > 2:
            labels[h // 2] = f"{(hi + lo) / 2:+.2f}"
        cells = np.zeros((h, pw), dtype=np.int32)
        owner = np.full((h, pw), -1, dtype=np.int32)
        t = self._t
        if len(t) >= 1:
            t0, t1 = float(t[0]), float(t[-1])
            span = max(t1 - t0, 1e-9)
            xs = np.clip(((t - t0) / span * (2 * pw - 1)).round().astype(int), 0, 2 * pw - 1)
            for si in range(len(self._series) - 1, -1, -1):  # the first series drawn last
                v = self._series[si][0]
                n = min(len(v), len(xs))
                ok = np.isfinite(v[:n])
                if not ok.any():
                    continue
                ys = ((hi - v[:n][ok]) / (hi - lo) * (4 * h - 1)).round().astype(int)
                ys = np.clip(ys, 0, 4 * h - 1)
                x = xs[:n][ok]
                bits = np.zeros((h, pw), dtype=np.int32)
                np.bitwise_or.at(bits, (ys // 4, x // 2), _BITS[x % 2, ys % 4])
                hit = bits != 0
                cells[hit] |= bits[hit]
                owner[hit] = si
        colours = [Style.parse(c) for _, c in self._series]
        strips: list[Strip] = []
        for row in range(h):
            segs = [Segment(labels.get(row, "").rjust(AXIS_WIDTH - 1)[: AXIS_WIDTH - 1] + "│",
                            axis_style)]
            run = ""
            run_owner = -2
            for col in range(pw):
                o = int(owner[row, col]) if cells[row, col] else -1
                ch = chr(0x2800 | int(cells[row, col])) if cells[row, col] else " "
                if o != run_owner and run:
                    segs.append(Segment(run, colours[run_owner] if run_owner >= 0 else None))
                    run = ""
                run_owner = o
                run += ch
            if run:
                segs.append(Segment(run, colours[run_owner] if run_owner >= 0 else None))
            strips.append(Strip(segs, w))
        return strips


def finite_or(value: float, default: float = 0.0) -> float:
    return value if math.isfinite(value) else default
