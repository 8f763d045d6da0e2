"""``make_controller``: one call from a mission's ``controller:`` section to a controller.

``chnn`` and ``fl`` are the same two-phase controller (translational in free flight, perch in
the perch phase) with and without the networks, so that their difference is the network and
nothing else; ``pid`` is the firmware cascade. All three share one output stage per instance,
so their limits are identical and a phase switch does not make the angles jump.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from controllers.base import Controller, OutputStage, internals_record
from controllers.config import KINDS, ControllerConfig, as_config
from controllers.perch import PerchController
from controllers.pid import PidController
from controllers.translational import TranslationalController
from controllers.types import Command, Reference, VehicleModel, VehicleState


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

    def reset(self) -> None:
        self.free.reset_channels()
        self.perch.reset_channels()
        self.stage.reset()
        self._active = self.free

    def update(self, state: VehicleState, reference: Reference, dt_s: float) -> Command:
        ctrl = self.perch if reference.phase == "perch" else self.free
        if ctrl is not self._active:
            if ctrl is self.perch:
                self.perch.enter()
            self._active = ctrl
        return ctrl.update(state, reference, dt_s)

    def internals(self) -> dict[str, Any]:
        inner = self._active.internals()
        return internals_record(
            self.name, inner["channels"], inner["u1_n"], inner["phi_d_rad"], inner["theta_d_rad"]
        )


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
