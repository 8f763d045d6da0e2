"""The host's bridge across the onboard filter's down-ranger glitch.

Against the simulator's own onboard estimator (the firmware's measurement models) and flow
sensor: a few ranger readings of the wall make the onboard x, y jump by decimetres and its
velocity go wrong for seconds; the bridged estimate stays within centimetres of the truth.
"""

from __future__ import annotations

import math
import random

import pytest

from groundstation.flight.estimation.bridge import (
    FLOW_FRAME_S,
    FLOW_NPIX,
    FLOW_RES,
    FLOW_THETAPIX_RAD,
    BridgeConfig,
    EstimateBridge,
    flow_velocity,
)
from groundstation.geometry import rotation_from_euler
from groundstation.sim import sensors_kernel as sk
from groundstation.sim.estimator.onboard import OnboardEstimator
from groundstation.sim.sensors.flow import FlowSensor


def test_the_flow_constants_are_the_simulators():
    assert (FLOW_NPIX, FLOW_THETAPIX_RAD, FLOW_RES) == (sk.FLOW_NPIX, sk.FLOW_THETAPIX_RAD,
                                                         sk.FLOW_RES)


def _body(v: tuple[float, float, float], rpy: tuple[float, float, float]):
    """World velocity → body (Rᵀ·v) for the attitude, R row-major as the simulator's."""
    r = rotation_from_euler(*rpy)
    vb = tuple(r[j] * v[0] + r[3 + j] * v[1] + r[6 + j] * v[2] for j in range(3))
    return vb, r


@pytest.mark.parametrize("v, rpy, rates", [
    ((0.3, -0.2, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)),
    ((-0.4, 0.1, 0.05), (0.1, -0.2, 0.6), (0.0, 0.0, 0.0)),
    ((0.2, 0.25, -0.1), (-0.15, 0.25, -1.0), (0.3, -0.4, 0.0)),
])
def test_flow_velocity_inverts_the_flow_sensor(v, rpy, rates):
    """The simulator's PMW3901 (noise off, whole counts with the residual carried) over
    100 frames at 1.2 m: the mean of :func:`flow_velocity` is the world velocity."""
    h = 1.2
    vb, r = _body(v, rpy)
    sensor = FlowSensor(noise_scale=0.0)
    rng = random.Random(1)
    got = []
    for _ in range(100):
        dx, dy, _, _ = sensor.measure(vb, rates, h / r[8], r, FLOW_FRAME_S, rng, False)
        got.append(flow_velocity((dx, dy), h, rates, rpy, v[2]))
    assert all(g is not None for g in got)
    mean = [sum(g[i] for g in got) / len(got) for i in (0, 1)]  # type: ignore[index]
    assert mean == pytest.approx(v[:2], abs=0.01)


def test_flow_velocity_refuses_outliers_and_a_steep_tilt():
    assert flow_velocity((120.0, 0.0), 1.0, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), 0.0) is None
    assert flow_velocity((1.0, 0.0), 1.0, (0.0, 0.0, 0.0), (0.0, 0.9, 0.0), 0.0) is None


WALL_S = 4.0
"""When the ranger sees the wall in :func:`_fly` (the onboard velocity has converged)."""


def _fly(bridge: EstimateBridge | None, wall_from_s: float = WALL_S, wall_s: float = 0.12,
         on_wall_at_s: float | None = None):
    """A level flight at 1.5 m, 0.2 m/s toward +x and -0.1 m/s in y, 8 s: the simulator's
    onboard estimator fed the flow sensor, the ranger (the wall's 0.3 m for ``wall_s`` from
    ``wall_from_s``: the ray on the wall) and a still accelerometer; the bridge beside it.
    Returns per tick (t, truth x, y, raw x, y, bridged x, y, bridging, raw z, bridged z)."""
    est = OnboardEstimator()
    est.reset(0.0, 0.0, 1.5)
    est.set_attitude(0.0, 0.0, 0.0)
    sensor = FlowSensor(noise_scale=0.0)
    rng = random.Random(2)
    v = (0.2, -0.1, 0.0)
    rows = []
    for k in range(800):
        t = (k + 1) * 0.01
        est.predict((0.0, 0.0, 0.0), (0.0, 0.0, 1.0), 0.01)
        vb, r = _body(v, (0.0, 0.0, 0.0))
        dx, dy, _, _ = sensor.measure(vb, (0.0, 0.0, 0.0), 1.5, r, 0.01, rng, False)
        est.update_flow(dx, dy, 0.01, (0.0, 0.0, 0.0))
        wall = wall_from_s <= t < wall_from_s + wall_s
        zr_mm = 300 if wall else 1500
        if k % 4 == 0 or wall:
            est.update_tof(zr_mm)
        o = est.output()
        pos, vel = (o.x, o.y, o.z), (o.vx, o.vy, o.vz)
        bx, by, bz, bridging = pos[0], pos[1], pos[2], False
        if bridge is not None:
            enabled = on_wall_at_s is None or t < on_wall_at_s
            off = bridge.update(t, pos, vel, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 1.0),
                                zr_mm / 1000.0, (float(dx), float(dy)), k, enabled=enabled)
            bx, by, bridging = pos[0] + off.dx_m, pos[1] + off.dy_m, bridge.bridging
            bz = pos[2] + off.dz_m
        rows.append((t, v[0] * t, v[1] * t, pos[0], pos[1], bx, by, bridging, pos[2], bz))
    return rows


def _errors(rows, i: int, before: tuple) -> tuple[float, float]:
    """(raw, bridged) error growth at ``rows[i]`` since ``before`` (m)."""
    _, tx, ty, rx, ry, bx, by, *_ = rows[i]
    _, tx0, ty0, rx0, ry0, bx0, by0, *_ = before
    return (math.hypot(rx - tx - (rx0 - tx0), ry - ty - (ry0 - ty0)),
            math.hypot(bx - tx - (bx0 - tx0), by - ty - (by0 - ty0)))


def test_the_wall_reading_throws_the_onboard_estimate_and_the_bridge_keeps_it():
    """Error growth from just before the glitch: decimetres raw, under 2 cm bridged, on
    every tick after it; the bridge hands back once the onboard filter has healed."""
    bridge = EstimateBridge()
    rows = _fly(bridge)
    k0 = next(i for i, r in enumerate(rows) if r[0] >= WALL_S) - 1
    raw, bridged = _errors(rows, len(rows) - 1, rows[k0])
    assert raw > 0.1, raw  # the glitch is real
    assert bridged < 0.02, bridged
    assert max(_errors(rows, i, rows[k0])[1] for i in range(k0, len(rows))) < 0.02
    assert bridge.bridges == 1 and not bridge.bridging  # healed and handed back
    assert not any(r[7] for r in rows[:k0])  # no bridge before the glitch
    # the height: the onboard one falls by decimetres, the bridged one stays on the 1.5 m
    assert min(r[8] for r in rows[k0:]) < 1.2
    assert max(abs(r[9] - 1.5) for r in rows[k0:]) < 0.02


def test_without_a_glitch_the_bridge_adds_nothing():
    bridge = EstimateBridge()
    rows = _fly(bridge, wall_from_s=99.0)
    assert bridge.bridges == 0
    assert all(r[5] == r[3] and r[6] == r[4] for r in rows)


def test_disabled_on_the_wall_the_bridge_ends_and_keeps_its_offset():
    bridge = EstimateBridge()
    rows = _fly(bridge, on_wall_at_s=WALL_S + 0.3)
    assert bridge.bridges == 1 and not bridge.bridging
    at = next(r for r in rows if r[0] >= WALL_S + 0.3)
    assert not at[7]
    kept = (bridge.kept_x_m, bridge.kept_y_m)
    assert math.hypot(*kept) > 0.0
    # no new bridge while disabled, whatever the estimate does
    assert not any(r[7] for r in rows if r[0] >= WALL_S + 0.3)


def test_max_s_ends_a_bridge_whose_estimate_never_heals():
    bridge = EstimateBridge(BridgeConfig(max_s=0.5, agree_mps=0.0))
    rows = _fly(bridge)
    spans = [r[0] for r in rows if r[7]]
    assert spans and spans[-1] - spans[0] <= 0.5 + 0.011
