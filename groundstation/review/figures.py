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
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Patch

from groundstation.recording.reader import FlightLog
from groundstation.review.recorded import flight_info, vehicle_model

G = 9.81
MAX_POINTS = 20_000
"""Samples drawn per line; more only make the PNG slower, not more readable."""

TOPICS = ("/cf/pose", "/reference", "/controller/state", "/mission/event", "/safety/estop",
          "/sim/truth")

PANEL_TITLES = ("(a) x position", "(b) y position", "(c) z position", "(d) pitch",
                "(e) position force", "(f) pitch torque")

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


@dataclass
class _Series:
    """One time series being streamed in: host times (ns) and values."""

    t_ns: list[int] = field(default_factory=list)
    values: dict[str, list[float]] = field(default_factory=dict)

    def add(self, t_ns: int, **values: float) -> None:
        self.t_ns.append(t_ns)
        for key, value in values.items():
            self.values.setdefault(key, []).append(value)

    def arrays(self, t0_ns: int) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        t = (np.asarray(self.t_ns, dtype=np.int64) - t0_ns) / 1e9
        return t, {k: np.asarray(v, dtype=np.float64) for k, v in self.values.items()}


@dataclass
class FigureData:
    """Everything the figure draws, in seconds of mission time."""

    t0_ns: int
    series: dict[str, tuple[np.ndarray, dict[str, np.ndarray]]]
    phases: list[tuple[float, float, str]]
    steps: list[tuple[float, str]]
    events: list[tuple[float, str, str]]
    """(t, kind, detail) for the kinds of :data:`EVENT_STYLES`."""
    title: str
    weight_n: float


def _num(value: Any) -> float:
    return float(value) if isinstance(value, int | float) and not isinstance(value, bool) \
        else math.nan


def _pitch_from_quaternion(q: dict[str, Any]) -> float:
    """The project's pitch (nose down > 0) of a Foxglove (x, y, z, w) quaternion, the inverse
    of ``groundstation.geometry.quaternion_from_euler`` (Z-Y-X)."""
    x, y, z, w = (_num(q.get(k)) for k in ("x", "y", "z", "w"))
    s = 2.0 * (w * y - z * x)
    return math.asin(max(-1.0, min(1.0, s)))


def load_figure_data(log: FlightLog) -> FigureData:
    """Stream the figure's topics once; t = 0 is the mission's first event (the first step's
    start), else the first message."""
    vehicle = vehicle_model(log)
    jy = float(vehicle.inertia_kgm2[1])
    arm_axis = float(vehicle.arm_m) / math.sqrt(2.0)
    est, ref, ctl, truth = _Series(), _Series(), _Series(), _Series()
    raw_events: list[tuple[int, dict[str, Any]]] = []
    estops: list[tuple[int, str]] = []
    first_ns: int | None = None
    last_ns = 0
    for sample in log.messages(list(TOPICS)):
        t, d = sample.log_time_ns, sample.data
        first_ns = t if first_ns is None else first_ns
        last_ns = max(last_ns, t)
        if sample.topic == "/cf/pose":
            pose = d.get("pose", {})
            p = pose.get("position", {})
            est.add(t, x=_num(p.get("x")), y=_num(p.get("y")), z=_num(p.get("z")),
                    pitch=_pitch_from_quaternion(pose.get("orientation", {})))
        elif sample.topic == "/reference":
            r = d.get("r", {})
            ref.add(t, x=_num(r.get("x")), y=_num(r.get("y")), z=_num(r.get("z")),
                    theta_d=_num(d.get("theta_d_rad", 0.0)))
        elif sample.topic == "/controller/state":
            theta = d.get("channels", {}).get("theta")
            tau = jy * _num(theta.get("u")) if isinstance(theta, dict) else math.nan
            couple = _num(d.get("pivot_couple_nm", 0.0))
            if couple == couple and couple != 0.0:  # the rate-mode pivot law's couple
                tau = couple
            ctl.add(t, u1=_num(d.get("u1_n")), tau=tau)
        elif sample.topic == "/sim/truth":
            f = d.get("motor_thrust_n") or [math.nan] * 4
            tau = arm_axis * (-f[0] + f[1] + f[2] - f[3]) if len(f) == 4 else math.nan
            truth.add(t, x=_num(d.get("x_m")), y=_num(d.get("y_m")), z=_num(d.get("z_m")),
                      pitch=_num(d.get("pitch_rad")), tau=_num(tau),
                      thrust=_num(sum(f)) if len(f) == 4 else math.nan)
        elif sample.topic == "/mission/event":
            raw_events.append((t, d))
        elif sample.topic == "/safety/estop":
            estops.append((t, f"{d.get('source', '')}: {d.get('reason', '')}"))
    t0 = next((t for t, _ in raw_events), first_ns or 0)
    phases, steps, events = _timeline(raw_events, estops, t0, last_ns)
    info = flight_info(log)
    end = log.metadata().get("flight_end", {}).get("reason", "")
    title = (f"{info.get('mission', log.path.stem)} · {info.get('controller', '?')} · "
             f"{_short_uri(info.get('uri', ''))}"
             + (f" · seed {info['seed']}" if info.get("seed") else "")
             + (f" · {end}" if end else ""))
    return FigureData(
        t0_ns=t0,
        series={"est": est.arrays(t0), "ref": ref.arrays(t0), "ctl": ctl.arrays(t0),
                "truth": truth.arrays(t0)},
        phases=phases, steps=steps, events=events, title=title,
        weight_n=float(vehicle.mass_kg) * G,
    )


def _short_uri(uri: str) -> str:
    """``sim://flight-123-abc?profile=paper&…`` → ``sim://?profile=paper&…`` (the vehicle id
    is a per-process name, noise in a title)."""
    if uri.startswith("sim://") and "?" in uri:
        return "sim://?" + uri.split("?", 1)[1].replace("&speed=lockstep", "")
    return uri


def _timeline(raw: list[tuple[int, dict[str, Any]]], estops: list[tuple[int, str]],
              t0: int, last_ns: int
              ) -> tuple[list[tuple[float, float, str]], list[tuple[float, str]],
                         list[tuple[float, str, str]]]:
    """Phase spans (from each event's ``phase``), step starts and the marked events."""
    def sec(t: int) -> float:
        return (t - t0) / 1e9

    phases: list[tuple[float, float, str]] = []
    steps: list[tuple[float, str]] = []
    events: list[tuple[float, str, str]] = []
    current, since = "", t0
    for t, d in raw:
        phase = str(d.get("phase") or "")
        if phase and phase != current:
            if current:
                phases.append((sec(since), sec(t), current))
            current, since = phase, t
        kind = str(d.get("event", ""))
        if kind == "start" and d.get("step_name"):
            steps.append((sec(t), str(d["step_name"])))
        if kind in EVENT_STYLES:
            events.append((sec(t), kind, str(d.get("detail", ""))))
    if current:
        phases.append((sec(since), sec(max(last_ns, since)), current))
    events.extend((sec(t), "estop", why) for t, why in estops)
    events.sort()
    return phases, steps, events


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
    fig = Figure(figsize=(13, 9.5), dpi=100, layout="constrained")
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
        if ax.get_legend_handles_labels()[0]:
            ax.legend(loc="best", fontsize=8, framealpha=0.85)
    for ax in axes[-1]:
        ax.set_xlabel("mission time (s)")
    for t, name in data.steps:  # step names once, along the top panels
        for ax in axes[0]:
            ax.annotate(name, (t, 1.0), xycoords=("data", "axes fraction"), xytext=(2, -2),
                        textcoords="offset points", fontsize=7, color="#606060",
                        va="top", rotation=90)
    fig.suptitle(data.title, fontsize=12)
    fig.legend(handles=_timeline_legend(data), loc="outside lower center",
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
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig = make_figure(log)
    fig.savefig(out, format="png")
    return out
