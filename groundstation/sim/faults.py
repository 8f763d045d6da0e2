"""Fault injection: what can go wrong on the link, in the sensors and in the airframe.

A ``Faults`` object belongs to one vehicle and may be changed at run time by a test or the
operator (plain attribute writes; the simulation thread reads them every tick).

Link faults apply to the *streams* only: setpoints going up, log data, echo pings and console
text coming down. Request/reply traffic (TOC, parameters, memory, platform, log control) is
never lost, because the real Crazyradio retries at the link layer and cflib has no timeouts:
a dropped handshake reply would hang ``open_link`` forever (docs/fake-crazyflie.md, link faults).
A blackout is the exception: while it lasts nothing crosses the link in either direction.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass
class Faults:
    uplink_loss: float = 0.0
    """Probability that a setpoint packet from the host is lost."""
    downlink_loss: float = 0.0
    """Probability that a log-data, echo or console packet to the host is lost."""
    latency_ms: float = 0.0
    """One-way latency added to stream packets in each direction."""
    jitter_ms: float = 0.0
    """Uniform extra one-way latency in [0, jitter_ms); order within a port is kept."""
    blackout_until_s: float = -1.0
    """Simulation time (s) until which the link is dead in both directions."""
    tof_dropout: bool = False
    """All VL53L1x rangers (down and Multi-ranger) report their invalid codes."""
    flow_dropout: bool = False
    """Flow deck reports zero quality and no motion."""
    battery_sag_v: float = 0.0
    """Extra voltage drop of the battery (an old or cold cell)."""
    motor_index: int = 0
    """Degraded motor, 1..4; 0 means none."""
    motor_fraction: float = 1.0
    """Fraction of its thrust that the degraded motor still gives."""

    def validate(self) -> None:
        for name in ("uplink_loss", "downlink_loss"):
            p = getattr(self, name)
            if not 0.0 <= p <= 1.0:
                raise ValueError(f"{name} must be within 0..1, got {p}")
        if self.latency_ms < 0 or self.jitter_ms < 0:
            raise ValueError("latency_ms and jitter_ms must be >= 0")
        if self.motor_index not in (0, 1, 2, 3, 4):
            raise ValueError(f"motor index must be 1..4 (0 for none), got {self.motor_index}")
        if not 0.0 <= self.motor_fraction <= 1.0:
            raise ValueError(f"motor fraction must be within 0..1, got {self.motor_fraction}")
        if self.battery_sag_v < 0:
            raise ValueError("battery_sag_v must be >= 0")

    def motor_scales(self) -> tuple[float, float, float, float]:
        scales = [1.0, 1.0, 1.0, 1.0]
        if self.motor_index:
            scales[self.motor_index - 1] = self.motor_fraction
        return (scales[0], scales[1], scales[2], scales[3])
