"""The paper's figure of one flight: Gupta & Behera Figs. 4 and 6, from a recording.

Six panels over mission time, as in the paper: (a) x, (b) y, (c) z, (d) pitch with θ_d,
(e) position force (the controller's commanded collective thrust U₁) and (f) pitch torque
(the perch law's: the rate-mode pivot couple it asks of the firmware, or J_y·v_θ).
References are dashed; on ``sim://`` the simulator's ground truth is drawn thin and grey
(the estimate can drift from it, which is worth seeing); the mission's phases are shaded
and its events (touch, perched, failsafes, e-stops, timeouts) marked on every panel, so that
"what happened when" reads at a glance.

The figure is built on a bare :class:`matplotlib.figure.Figure` (the Agg canvas, never
pyplot): no display, no global backend switch in the caller's process. The log is streamed
once over the few topics needed, and long flights are decimated for drawing only.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Patch

from groundstation.recording.reader import FlightLog
from groundstation.review.figure_data import FigureData, load_figure_data

MAX_POINTS = 20_000
"""Samples drawn per line; more only make the PNG slower, not more readable."""

PANEL_TITLES = ("(a) x position", "(b) y position", "(c) z position", "(d) pitch",
                "(e) position force", "(f) pitch torque")

LEGEND_LOC = {"(c) z position": "lower center", "(e) position force": "lower right"}
"""Each panel's legend corner where the lines seldom are (the default: upper right)."""

PHASE_COLOURS = {"free": "#e6f0fa", "perch": "#fde2c4", "ground": "#ececec"}
EVENT_STYLES: dict[str, tuple[str, str, str]] = {
    # event → (colour, line style, legend label)
    "touch": ("#2ca02c", "-", "touch"),
    "perched": ("#9467bd", "-", "perched"),
    "failsafe": ("#d62728", "-", "failsafe"),
    "estop": ("#000000", "-", "e-stop"),
    "timeout": ("#ff7f0e", "--", "timeout"),
    "abort": ("#ff7f0e", "-", "abort"),
}


def _thin(t: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    step = max(1, math.ceil(len(t) / MAX_POINTS))
    return t[::step], v[::step]


def _plot(ax: Axes, data: FigureData, name: str, key: str, **style: Any) -> None:
    t, cols = data.series[name]
    if key in cols and len(t) and np.isfinite(cols[key]).any():
        ax.plot(*_thin(t, cols[key]), **style)


def _decorate(ax: Axes, data: FigureData) -> None:
    for start, end, phase in data.phases:
        ax.axvspan(start, end, color=PHASE_COLOURS.get(phase, "#f5f5f5"), zorder=0, lw=0)
    for t, _name in data.steps:
        ax.axvline(t, color="#b0b0b0", lw=0.6, zorder=1)
    for t, kind, _detail in data.events:
        colour, ls, _label = EVENT_STYLES[kind]
        ax.axvline(t, color=colour, ls=ls, lw=1.2, zorder=2)
    ax.grid(True, color="#d8d8d8", lw=0.5)


def make_figure(log: FlightLog) -> Figure:
    """The six-panel figure of one recording (see the module docstring)."""
    return figure_from_data(load_figure_data(log))


def figure_from_data(data: FigureData) -> Figure:
    # fixed margins, not a layout engine: the constrained layout measured every tick label
    # twice and cost about as much as drawing the figure
    fig = Figure(figsize=(13, 9.5), dpi=100)
    fig.subplots_adjust(left=0.065, right=0.985, top=0.925, bottom=0.105, hspace=0.22,
                        wspace=0.17)
    axes = fig.subplots(3, 2, sharex=True)
    ax_x, ax_y, ax_z, ax_p, ax_f, ax_tau = axes.flat
    truth = {"color": "#7f7f7f", "lw": 0.8, "alpha": 0.8, "label": "truth (sim)"}
    for ax, axis in ((ax_x, "x"), (ax_y, "y"), (ax_z, "z")):
        _plot(ax, data, "truth", axis, **truth)
        _plot(ax, data, "est", axis, color="#1f77b4", lw=1.3, label=f"{axis} estimate")
        _plot(ax, data, "ref", axis, color="#111111", ls="--", lw=1.1, label=f"{axis} reference")
        ax.set_ylabel(f"{axis} (m)")
    _plot(ax_p, data, "truth", "pitch", **truth)
    _plot(ax_p, data, "est", "pitch", color="#1f77b4", lw=1.3, label="θ estimate")
    _plot(ax_p, data, "ref", "theta_d", color="#111111", ls="--", lw=1.1, label="θ_d")
    ax_p.set_ylabel("θ (rad, nose down +)")
    _plot(ax_f, data, "truth", "thrust", **{**truth, "label": "motor thrust (sim)"})
    _plot(ax_f, data, "ctl", "u1", color="#1f77b4", lw=1.3, label="U₁ commanded")
    ax_f.axhline(data.weight_n, color="#111111", ls="--", lw=1.0, label="m·g")
    ax_f.set_ylabel("U₁ (N)")
    _plot(ax_tau, data, "truth", "tau", **{**truth, "label": "motor torque (sim)"})
    _plot(ax_tau, data, "ctl", "tau", color="#1f77b4", lw=1.3, label="commanded (perch law)")
    ax_tau.set_ylabel("τ_θ (N·m)")
    for ax, title in zip(axes.flat, PANEL_TITLES, strict=True):
        ax.set_title(title, loc="left", fontsize=11)
        _decorate(ax, data)
        if ax.get_legend_handles_labels()[0]:  # a fixed corner: "best" scans every point
            ax.legend(loc=LEGEND_LOC.get(title, "upper right"), fontsize=8, framealpha=0.85)
    for ax in axes[-1]:
        ax.set_xlabel("mission time (s)")
    for t, name in data.steps:  # step names once, along the top panels
        for ax in axes[0]:
            ax.annotate(name, (t, 1.0), xycoords=("data", "axes fraction"), xytext=(2, -2),
                        textcoords="offset points", fontsize=7, color="#606060",
                        va="top", rotation=90)
    fig.suptitle(data.title, fontsize=12)
    fig.legend(handles=_timeline_legend(data), loc="lower center", bbox_to_anchor=(0.5, 0.0),
               ncol=8, fontsize=9, frameon=False)
    return fig


def _timeline_legend(data: FigureData) -> list[Any]:
    handles: list[Any] = [Patch(color=PHASE_COLOURS.get(p, "#f5f5f5"), label=f"{p} phase")
                          for p in dict.fromkeys(name for _, _, name in data.phases)]
    for kind in dict.fromkeys(kind for _, kind, _ in data.events):
        colour, ls, label = EVENT_STYLES[kind]
        handles.append(Line2D([], [], color=colour, ls=ls, lw=1.2, label=label))
    if data.steps:
        handles.append(Line2D([], [], color="#b0b0b0", lw=0.6, label="step start"))
    return handles


def write_figure(log: FlightLog, path: str | Path) -> Path:
    """Draw the figure of ``log`` into the PNG ``path`` (parents created); returns the path."""
    return save_figure(load_figure_data(log), path)


def save_figure(data: FigureData, path: str | Path) -> Path:
    """Draw ``data`` into the PNG ``path`` (parents created); returns the path."""
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    figure_from_data(data).savefig(out, format="png")
    return out


__all__ = ["PANEL_TITLES", "FigureData", "figure_from_data", "load_figure_data", "make_figure",
           "save_figure", "write_figure"]
