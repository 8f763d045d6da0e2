"""Operator and failsafe commands on a running mission: hold, resume, land.

:class:`CommandedExecutor` is the :class:`MissionExecutor` the flight session drives: the
mission's own steps plus what a UI or a failsafe asks for mid-flight. Every command starts
from the current reference sample, so the reference stays continuous (the executor's rule).
"""

from __future__ import annotations

from groundstation.mission import executor as ex
from groundstation.mission.executor import MissionEvent, MissionExecutor


class CommandedExecutor(MissionExecutor):
    _resume_mode: str = ex._STEPS
    _held_at_s: float | None = None

    def _t(self, t_s: float) -> float:
        return max(float(t_s), self._last_t_s or 0.0)

    def hold(self, t_s: float, why: str = "operator") -> list[MissionEvent]:
        """Stop smoothly where the reference is and stay until :meth:`resume`; the step's
        clock stops too, so a held step does not time out."""
        t = self._t(t_s)
        events: list[MissionEvent] = []
        if self._mode in (ex._FINISHED, ex._HELD) or self._segment is None:
            return events
        self._resume_mode = self._mode
        self._held_at_s = t
        self._mode = ex._HELD
        self._set_stages([self._hold_stage("held")], t, events)
        self._emit(events, t, "hold", why)
        return events

    def resume(self, t_s: float) -> list[MissionEvent]:
        """Continue after :meth:`hold`: the current step starts again from the held reference
        (a landing continues as a landing)."""
        t = self._t(t_s)
        events: list[MissionEvent] = []
        if self._mode != ex._HELD or self._held_at_s is None:
            return events
        self._held_at_s = None
        self._emit(events, t, "resume", "")
        if self._resume_mode == ex._LANDING:
            self._mode = ex._LANDING
            self._set_stages(self._landing_stages(None), t, events)
        else:
            self._mode = ex._STEPS
            self._start_step(self._step_i, t, events)
        return events

    def land(self, t_s: float, why: str, fail: bool = True) -> list[MissionEvent]:
        """Land from wherever the vehicle is (off the wall first when perched); with ``fail``
        the mission ends failed once down. A landing under way is left alone."""
        t = self._t(t_s)
        events: list[MissionEvent] = []
        if self._mode in (ex._FINISHED, ex._LANDING):
            return events
        self._emit(events, t, "abort" if fail else "land", why)
        self._mode = ex._LANDING
        self._fail_after_landing = fail
        self._held_at_s = None
        if self._airborne:
            self._set_stages(self._landing_stages(None), t, events)
        else:
            self._finish(t, fail, events)
        return events
