"""The log variables and params that clients read beyond what a flight needs, with the
firmware's names and types (crazyflie-firmware 2025.02; docs/fake-crazyflie.md, the TOCs).

The Bitcraze client's tabs and its bundled log configurations, and cflib's examples, read
these by name; a name missing from the TOC raises ``KeyError`` in the client or drops a whole
log configuration. Each value comes from the simulator's state where the fake has the
quantity (the controller's commands and gains, the position loop's targets, the altitude),
and is the firmware's constant otherwise (the LED ring's settings, the sensors a CF2.1 does
not carry). Gains written here change the simulated controller; the settings of hardware the
fake does not have (the LED ring, the LEDs) are kept and read back, as the firmware keeps them
with no deck attached.
"""

from __future__ import annotations

import math
from functools import partial
from typing import TYPE_CHECKING

from groundstation.sim import inner_loop as il
from groundstation.sim.crtp.toc import (
    LOG_FLOAT,
    LOG_UINT8,
    P_FLOAT,
    P_UINT8,
    P_UINT16,
    P_UINT32,
    LogVar,
    ParamVar,
)
from groundstation.sim.firmware import param_hooks as hooks
from groundstation.sim.firmware.setpoint import ABS

if TYPE_CHECKING:
    from groundstation.sim.firmware.pid import Pid
    from groundstation.sim.vehicle import SimVehicle

SEA_LEVEL_HPA = 1013.25
BARO_TEMP_C = 25.0
NO_DECK_NEFFECT = 0
"""``ring.neffect``, ``sound.neffect``: the drivers count their effects when their deck
initialises; with no LED ring and no buzzer attached they stay 0."""
LEDRING_DEFAULT_EFFECT = 6
"""``CONFIG_DECK_LEDRING_DEFAULT_EFFECT``: "Double spinner"."""


def _pressure_hpa(altitude_m: float) -> float:
    """The international standard atmosphere's pressure at an altitude (the BMP388's model)."""
    return SEA_LEVEL_HPA * (1.0 - 2.25577e-5 * altitude_m) ** 5.25588


def _target_velocity(pid: Pid, mode: int, position_target: float, velocity_sp: float) -> float:
    """position_controller_pid.c's velocity target on one axis: the position PID's output
    (recomputed from its state after its last update) in position mode, else the setpoint's."""
    if mode != ABS:
        return velocity_sp
    out = pid.kp * (position_target - pid.prev) + pid.ki * pid.integ
    lim = pid.output_limit
    return max(-lim, min(lim, out)) if lim else out


def _posctl_logs(v: SimVehicle) -> list[LogVar]:
    """The ``posCtl`` group: the position loop's targets and state in the yaw-aligned body
    frame (m, m/s), as position_controller_pid.c logs them."""

    def body(x: float, y: float) -> tuple[float, float]:
        yaw = v.est.yaw  # rad
        c, s = math.cos(yaw), math.sin(yaw)
        return x * c + y * s, -x * s + y * c

    def target(axis: int) -> float:
        sp = v.active_setpoint
        return (*body(sp.x, sp.y), sp.z)[axis]

    def target_v(axis: int) -> float:
        sp, ctl = v.active_setpoint, v.controller
        if axis == 2:
            return _target_velocity(ctl.pid_z, sp.mode_z, sp.z, sp.vz)
        vel = (sp.vx, sp.vy) if sp.velocity_body else body(sp.vx, sp.vy)
        pid = ctl.pid_x if axis == 0 else ctl.pid_y
        return _target_velocity(pid, sp.mode_x, target(axis), vel[axis])

    L = LogVar
    out = [L("posCtl", f"target{c}", LOG_FLOAT, partial(target_v, i), "m/s")
           for i, c in enumerate(("VX", "VY", "VZ"))]
    out += [L("posCtl", f"target{c}", LOG_FLOAT, partial(target, i), "m")
            for i, c in enumerate("XYZ")]
    out += [
        L("posCtl", "bodyVX", LOG_FLOAT, lambda: body(v.est.vx, v.est.vy)[0], "m/s"),
        L("posCtl", "bodyVY", LOG_FLOAT, lambda: body(v.est.vx, v.est.vy)[1], "m/s"),
        L("posCtl", "bodyX", LOG_FLOAT, lambda: body(v.est.x, v.est.y)[0], "m"),
        L("posCtl", "bodyY", LOG_FLOAT, lambda: body(v.est.x, v.est.y)[1], "m"),
    ]
    return out


def build_client_log_vars(v: SimVehicle) -> list[LogVar]:
    L = LogVar
    ctl = lambda: v.controller  # noqa: E731  (a reboot builds a new controller)
    gyro = lambda i: v._imu.item(il.IMU_GYRO + i)  # noqa: E731
    out = [
        # controller_pid.c: the commands to the mixer, the body rates, the rate targets
        L("controller", "cmd_thrust", LOG_FLOAT, lambda: ctl().out_thrust),
        L("controller", "cmd_roll", LOG_FLOAT, lambda: ctl().out_roll),
        L("controller", "cmd_pitch", LOG_FLOAT, lambda: ctl().out_pitch),
        L("controller", "cmd_yaw", LOG_FLOAT, lambda: ctl().out_yaw),
        L("controller", "r_roll", LOG_FLOAT, lambda: math.radians(gyro(0)), "rad/s"),
        L("controller", "r_pitch", LOG_FLOAT, lambda: -math.radians(gyro(1)), "rad/s, legacy"),
        L("controller", "r_yaw", LOG_FLOAT, lambda: math.radians(gyro(2)), "rad/s"),
        L("controller", "accelz", LOG_FLOAT, lambda: v._imu.item(il.IMU_ACC + 2), "g"),
        L("controller", "actuatorThrust", LOG_FLOAT, lambda: ctl().actuator_thrust),
        L("controller", "rollRate", LOG_FLOAT, lambda: ctl().ctl.item(il.CTL_RATE_DES), "deg/s"),
        L("controller", "pitchRate", LOG_FLOAT, lambda: ctl().ctl.item(il.CTL_RATE_DES + 1),
          "deg/s, legacy"),
        L("controller", "yawRate", LOG_FLOAT, lambda: ctl().ctl.item(il.CTL_RATE_DES + 2),
          "deg/s"),
    ]
    out += _posctl_logs(v)
    out += [
        # the BMP388, from the true altitude above the start (the fake has no weather)
        L("baro", "asl", LOG_FLOAT, lambda: v.physics.pz, "m"),
        L("baro", "temp", LOG_FLOAT, lambda: BARO_TEMP_C, "degC"),
        L("baro", "pressure", LOG_FLOAT, lambda: _pressure_hpa(v.physics.pz), "hPa"),
        # health.c's results: 0 until a test has passed (the fake runs neither test)
        L("health", "motorPass", LOG_UINT8, lambda: 0),
        L("health", "batteryPass", LOG_UINT8, lambda: 0),
    ]
    return out


def _gain_params(v: SimVehicle) -> list[ParamVar]:
    """``pid_attitude``, ``pid_rate`` (the compiled inner loop's gain rows), ``posCtlPid``
    and ``velCtlPid`` (the position loop's PIDs): read from and written to the controller;
    persistent, as the firmware's."""

    def set_row(row: int, col: int, x: float) -> None:
        v.controller.gains[row, col] = x

    def set_pid(name: str, attr: str, x: float) -> None:
        setattr(getattr(v.controller, name), attr, x)

    out: list[ParamVar] = []
    for group, first in (("pid_attitude", il.PID_ROLL), ("pid_rate", il.PID_ROLL_RATE)):
        for i, axis in enumerate(("roll", "pitch", "yaw")):
            for col, k in enumerate(("kp", "ki", "kd")):
                out.append(ParamVar(group, f"{axis}_{k}", P_FLOAT,
                                    float(il.DEFAULT_GAINS[first + i][col]), core=False,
                                    persistent=True, on_set=partial(set_row, first + i, col)))
    for group, prefix, axes in (("posCtlPid", "", "xyz"), ("velCtlPid", "v", "xyz")):
        for axis in axes:
            pid = getattr(v.controller, f"pid_{prefix}{axis}")
            for k in ("Kp", "Ki", "Kd"):
                attr = k.lower()
                out.append(ParamVar(group, f"{prefix}{axis}{k}", P_FLOAT, float(getattr(pid, attr)),
                                    core=False, persistent=True,
                                    on_set=partial(set_pid, f"pid_{prefix}{axis}", attr)))
    # the velocity feed-forward gains: kept, and 0 is all the fake's PIDs can do
    out += [ParamVar("velCtlPid", f"v{axis}KFF", P_FLOAT, 0.0, core=False, persistent=True,
                     on_set=partial(hooks.not_simulated, v, f"velCtlPid.v{axis}KFF",
                                    "the simulated velocity PID has no feed-forward"))
            for axis in "xyz"]
    return out


def build_client_params(v: SimVehicle) -> list[ParamVar]:
    P = ParamVar
    out = [
        # a CF2.1: BMI088 + BMP388; the CF2.0's MPU9250/LPS25H driver is compiled in, absent
        P("imu_sensors", "BMP3XX", P_UINT8, 1, readonly=True, core=False),
        P("imu_sensors", "AK8963", P_UINT8, 0, readonly=True, core=False),
        P("imu_sensors", "LPS25H", P_UINT8, 0, readonly=True, core=False),
        P("imu_tests", "MPU6500", P_UINT8, 0, readonly=True, core=False),
        P("imu_tests", "AK8963", P_UINT8, 0, readonly=True, core=False),
        P("imu_tests", "LPS25H", P_UINT8, 0, readonly=True, core=False),
        # ledring12.c: compiled in, kept with no ring attached (deck.bcLedRing = 0)
        P("ring", "effect", P_UINT8, LEDRING_DEFAULT_EFFECT, persistent=True),
        P("ring", "neffect", P_UINT32, NO_DECK_NEFFECT, readonly=True),
        P("ring", "solidRed", P_UINT8, 20),
        P("ring", "solidGreen", P_UINT8, 20),
        P("ring", "solidBlue", P_UINT8, 20),
        P("ring", "headlightEnable", P_UINT8, 0),
        P("ring", "emptyCharge", P_FLOAT, 3.1),
        P("ring", "fullCharge", P_FLOAT, 4.2),
        P("ring", "fadeColor", P_UINT32, 0),
        P("ring", "fadeTime", P_FLOAT, 0.5),
        # sound_cf2.c (the buzzer deck's): kept with no buzzer attached (deck.bcBuzzer = 0)
        P("sound", "effect", P_UINT8, 0, persistent=True),
        P("sound", "neffect", P_UINT32, NO_DECK_NEFFECT, readonly=True),
        P("sound", "freq", P_UINT16, 0),
        P("sound", "ratio", P_UINT8, 0),
        P("led", "bitmask", P_UINT8, 0, core=False),
        # the console tab's buttons: each write prints the firmware's answer on the console
        P("system", "highlight", P_UINT8, 0),
        P("system", "taskDump", P_UINT8, 0, on_set=partial(hooks.task_dump, v)),
        P("system", "assertInfo", P_UINT8, 0, core=False, on_set=partial(hooks.assert_info, v)),
        P("system", "storageStats", P_UINT8, 0, core=False,
          on_set=partial(hooks.storage_stats, v)),
        P("health", "startPropTest", P_UINT8, 0, on_set=partial(hooks.health_test, v, "propeller")),
        P("health", "startBatTest", P_UINT8, 0, on_set=partial(hooks.health_test, v, "battery")),
    ]
    return out + _gain_params(v)
