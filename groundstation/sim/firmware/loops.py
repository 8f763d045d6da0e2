"""The simulated firmware's periodic loops, run at their exact ticks by ``SimVehicle``.

At 100 Hz: the estimator's prediction and the flow update, the battery and the motors'
thrust limit, gusts, the commander (high-level planner or the host's setpoint), the
supervisor and the position controller. At 40 Hz the down ranger, at 10 Hz the Multi-ranger
and the link statistics. The 500 Hz attitude loop and the 1 kHz physics are compiled
(``inner_loop``), and so are, inside the 100 Hz loop, the flow deck, the battery and the
estimator's predict and flow update (``inner_loop.firmware_100hz``: one call) and the down
ranger (``sensors_kernel.zrange_40hz``), on the state arrays the Python objects view. The
commander, the supervisor, the position controller and the Multi-ranger stay Python; the
paper's onboard attitude laws, when selected, run here at 500 Hz.
"""

from __future__ import annotations

import heapq
import math
from dataclasses import replace
from typing import TYPE_CHECKING

from groundstation.sim import estimator_kernel as ek
from groundstation.sim import inner_loop as il
from groundstation.sim import sensors_kernel as sk
from groundstation.sim.crtp import ports
from groundstation.sim.estimator.output import EstimatorOutput
from groundstation.sim.firmware import supervisor as sv
from groundstation.sim.firmware.setpoint import (
    ABS,
    DISABLE,
    PRIORITY_CRTP,
    PRIORITY_DISABLE,
    PRIORITY_HIGHLEVEL,
    VELOCITY,
)

if TYPE_CHECKING:
    from groundstation.sim.vehicle import SimVehicle

DEG = 180.0 / math.pi
_EST_OUT = slice(ek.E_OUT, ek.E_ACC_MEAN + 3)
"""The estimate's published record, then the mean acceleration (g, world) of the last
predict."""
_N_OUT = ek.N_OUT
_ACC_MEAN = ek.E_ACC_MEAN - ek.E_OUT
_MOT_CMD = slice(il.MOT_CMD, il.MOT_CMD + 4)
_MOT_ALLOWED, _MOT_F_AVAIL = il.MOT_ALLOWED, il.MOT_F_AVAIL
WDT_SHUTDOWN_MS, WARNING_LEVEL_OUT, NO_MOTORS = (
    sv.WDT_SHUTDOWN_MS, sv.WARNING_LEVEL_OUT, sv.NO_MOTORS)


def onboard_attitude(v: SimVehicle) -> None:
    if not v.supervisor.motors_allowed or v.onboard is None:
        return
    ctl = v.controller
    sp = v._active_setpoint
    cmds, forces = v.onboard.motor_forces(
        sp, (ctl.roll_des, ctl.pitch_des), ctl.actuator_thrust,
        v.estimator.attitude_rad(), v.gyro_dps, float(v._mot[il.MOT_F_AVAIL]),
        v._scales_set,
    )
    m = v._mot
    m[il.MOT_CMD : il.MOT_CMD + 4] = cmds
    m[il.MOT_FORCE : il.MOT_FORCE + 4] = forces
    ctl.ctl[il.CTL_OUT_THRUST] = sp.thrust if sp.mode_z == DISABLE else ctl.actuator_thrust


def events_before_physics(v: SimVehicle, t: int) -> None:
    v.now_ms = t
    up = v._up_delayed
    while up and up[0][0] <= t:
        _, _, port, ch, data = heapq.heappop(up)
        ports.dispatch(v, port, ch, data)
    if t % 10 == 0:
        loop_100hz(v, t)
        if t % 100 == 0:
            loop_10hz(v)
    if t % 25 == 0:
        measure_zrange(v)


def loop_100hz(v: SimVehicle, t: int) -> None:
    ph = v.physics
    # the flow deck's frame and the battery (compiled, drawing from the sensors' stream),
    # then the estimator's predict and flow update (compiled)
    f = v.faults
    bat = v.battery
    stream = v._rng_sensors
    stream.ensure(sk.DRAWS_100HZ)
    e = v.estimator.e
    dx, dy, squal, motion, outlier = il.firmware_100hz(
        ph.s, ph.p, v.flow_sensor.f, bat.b, stream.z, stream.at,
        f.flow_dropout or v.flow_disabled, f.battery_sag_v, e, v._imu, v._att)
    v.flow = (dx, dy, squal, motion)
    if outlier:
        v.flow_outliers += 1
    out = e[_EST_OUT].tolist()
    v.est = EstimatorOutput(*out[:_N_OUT])
    ax, ay, az = out[_ACC_MEAN:]
    # thrust limit
    vbat = bat.vbat_v
    a0, a1, a2, a3 = v.profile.motor_cubic
    f_avail = (
        max(0.0, a0 + a1 * vbat + a2 * vbat * vbat + a3 * vbat * vbat * vbat)
        if vbat >= 2.0 else 0.0
    )
    f_avail *= v.profile.thrust_scale
    v._mot[_MOT_F_AVAIL] = f_avail
    v.pm_state = bat.pm_state(v._p_low.value, v._p_critical.value, t / 1000.0)
    scales = f.motor_scales()
    if scales != v._scales_set:
        v._mot[il.MOT_SCALE : il.MOT_SCALE + 4] = scales
        v._scales_set = scales
    ph.update_gusts(0.01)
    # commander: the high-level planner feeds setpoints unless the host has priority
    if v.priority <= PRIORITY_HIGHLEVEL:
        goal = v.planner.evaluate(t / 1000.0)
        if goal is None:
            sp = v._hl_null
            sp.timestamp_ms = t
        else:
            pos, vel, acc = goal
            sp = v._hl_goal
            sp.x, sp.y, sp.z, sp.yaw_deg = pos[0], pos[1], pos[2], pos[3] * DEG
            sp.vx, sp.vy, sp.vz = vel[0], vel[1], vel[2]
            sp.ax, sp.ay, sp.az = acc[0], acc[1], acc[2]
            sp.timestamp_ms = t
        v.priority = PRIORITY_HIGHLEVEL
        if goal is not None or sp is not v._active_setpoint:
            v.active_setpoint = sp  # the goal's yaw moves: refresh the inner loop's copy
    sp = v._active_setpoint
    age = t - sp.timestamp_ms
    sup = v.supervisor
    sup.update(
        t,
        age,
        max(v._mot[_MOT_CMD].tolist()),
        az,
        math.sqrt(ax * ax + ay * ay + az * az),
    )
    state = sup.state
    if state != v._sup_state_seen:
        on_supervisor_change(v, v._sup_state_seen, state)
        v._sup_state_seen = state = sup.state
    if v.priority == PRIORITY_CRTP and age > WDT_SHUTDOWN_MS:
        v.priority = PRIORITY_DISABLE
        v.rpyt.thrust_locked = True
    if state == WARNING_LEVEL_OUT:  # sup.level_out
        sp = replace(
            sp,
            mode_x=DISABLE,
            mode_y=DISABLE,
            mode_roll=ABS,
            mode_pitch=ABS,
            roll_deg=0.0,
            pitch_deg=0.0,
            mode_yaw=VELOCITY,
            yaw_rate_dps=0.0,
        )
        v.active_setpoint = sp
    allowed = state not in NO_MOTORS  # sup.motors_allowed
    v._mot[_MOT_ALLOWED] = 1.0 if allowed else 0.0
    if allowed:
        e = v.est
        v.controller.position_update(sp, (e.x, e.y, e.z), (e.vx, e.vy, e.vz), e.yaw * DEG)


def on_supervisor_change(
    v: SimVehicle, old: sv.SupervisorState, new: sv.SupervisorState
) -> None:
    """What the firmware does and prints when the supervisor changes state."""
    if new == sv.LOCKED:
        v._motors_off()
        v.planner.stop()
        v.priority = PRIORITY_DISABLE
        v.rpyt.thrust_locked = True
        v._console(f"SUP: locked: {v.supervisor.lock_reason}\n")
    elif new == sv.CRASHED:
        v._console("SUP: crashed (tumbled), motors stopped\n")
    elif new == sv.WARNING_LEVEL_OUT:
        v._console("SUP: no setpoint for 0.5 s, levelling out\n")
    elif new == sv.LANDED:
        v._console("SUP: landed\n")


def ranger_inputs(v: SimVehicle) -> tuple:
    """What every VL53L1x ray-cast needs: position, attitude, wall, noise, dropout."""
    ph = v.physics
    x, y, z = ph.s[0:3].tolist()
    return (
        x, y, z, ph.rotation(), v.scene.wall_x_m, v._rng_sensors,
        v.faults.tof_dropout,
    )


def measure_zrange(v: SimVehicle) -> None:
    ph = v.physics
    stream = v._rng_sensors
    stream.ensure(1)
    z = sk.zrange_40hz(ph.s, ph.p, v.zranger.noise_scale, stream.z, stream.at,
                       v.faults.tof_dropout)
    v.zrange_mm = z
    if z < 5000:
        v.estimator.update_tof(z)


def loop_10hz(v: SimVehicle) -> None:
    v.ranges_mm = list(v.multiranger.measure(*ranger_inputs(v)))
    w = v._stats_window
    up, up_lost, down, down_lost = w
    total = up + down
    quality = 100.0 if total == 0 else 100.0 * (1.0 - (up_lost + down_lost) / total)
    if v._blacked_out():
        quality = 0.0
    v.rssi_dbm = 40 + int(v._rng_side.random() * 4)
    v.pending_link_stats = {
        "link_quality": quality,
        "uplink_rssi": float(v.rssi_dbm),
        "uplink_rate": (up - up_lost) * 10.0,
        "downlink_rate": (down - down_lost) * 10.0,
    }
    v._stats_window = [0, 0, 0, 0]
