"""``make_controller``: one call from a mission's ``controller:`` section to a controller.

``chnn`` and ``fl`` are the same two-phase controller (translational in free flight, perch in
the perch phase) with and without the networks, so that their difference is the network and
nothing else; ``pid`` is the firmware cascade. All three share one output stage per instance,
so their limits are identical and a phase switch does not make the angles jump.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

from controllers.base import Controller, OutputStage
from controllers.config import KINDS, ControllerConfig, as_config
from controllers.perch import PerchController
from controllers.pid import PidController
from controllers.stages import Phase
from controllers.translational import TranslationalController
from controllers.types import Command, Reference, VehicleModel, VehicleState

_PERCH = Phase.PERCH


class PhasedController:
    """Free flight → :class:`TranslationalController`, perch → :class:`PerchController`.

    Each phase keeps its own channels and weights (the perch z channel learns a different
    residual from the hover z channel: wall friction carries part of the weight); entering the
    perch phase restarts the pitch ramp from the pitch being commanded.
    """

    def __init__(
        self,
        name: str,
        free: TranslationalController,
        perch: PerchController,
        stage: OutputStage,
    ) -> None:
        self.name = name
        self.free = free
        self.perch = perch
        self.stage = stage
        self._active: TranslationalController | PerchController = free
        self.weight_n: float | None = None
        """The weight the free-flight thrust carried, U1·cos φ·cos θ low-passed over
        ``WEIGHT_TAU_S`` (None before the first free command): the perch's weight. One
        command's value would carry the transient of the touch, and the in-contact pitch-up
        is sensitive to a 2 % thrust error."""

    WEIGHT_TAU_S = 1.0

    def reset(self) -> None:
        self.free.reset_channels()
        self.perch.reset_channels()
        self.stage.reset()
        self._active = self.free
        self.weight_n = None

    def update(self, state: VehicleState, reference: Reference, dt_s: float) -> Command:
        ctrl = self.perch if reference.phase is _PERCH else self.free
        if ctrl is not self._active:
            if ctrl is self.perch:
                self.perch.enter(self.weight_n)
            self._active = ctrl
        cmd = ctrl.update(state, reference, dt_s)
        if ctrl is self.free:
            self._note_weight(dt_s)
        return cmd

    def _note_weight(self, dt_s: float) -> None:
        st = self.stage
        if st.last_phi is None or st.last_theta is None:
            return
        w = st.last_u1 * math.cos(st.last_phi) * math.cos(st.last_theta)
        if not math.isfinite(w):
            return
        if self.weight_n is None or not math.isfinite(dt_s) or dt_s < 0.0:
            self.weight_n = w
            return
        a = dt_s / self.WEIGHT_TAU_S
        a = a if a < 1.0 else 1.0  # min(1, a)
        self.weight_n += a * (w - self.weight_n)

    def internals(self) -> dict[str, Any]:
        """The active phase's record (a fresh dict each call), under this controller's name."""
        rec = self._active.internals()
        rec["controller"] = self.name
        return rec


def make_controller(
    kind: str,
    config: ControllerConfig | Mapping[str, Any] | None = None,
    model: VehicleModel | None = None,
) -> Controller:
    """A controller of ``kind`` ("chnn" | "fl" | "pid") from a ``controller:`` mapping.

    ``kind`` wins over the mapping's ``type`` (the command line's ``--controller`` overrides
    the mission); the mapping is validated either way. Raises ``ValueError`` for an unknown
    kind or a bad config (naming the key path).
    """
    if kind not in KINDS:
        raise ValueError(f"controller kind must be one of {', '.join(KINDS)}, got {kind!r}")
    cfg = as_config(config)
    model = model or VehicleModel()
    stage = OutputStage(model, cfg.limits, cfg.yaw)
    if kind == "pid":
        return PidController(cfg, model, stage)
    adaptive = kind == "chnn"
    return PhasedController(
        kind,
        TranslationalController(cfg, model, adaptive, stage),
        PerchController(cfg, model, adaptive, stage),
        stage,
    )


__all__ = ["ControllerConfig", "PhasedController", "make_controller"]
