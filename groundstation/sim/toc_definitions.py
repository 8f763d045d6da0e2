"""The log variables and params the simulated firmware exposes, with the firmware's names,
types and units (docs/fake-crazyflie.md, log and param tables), bound to a ``SimVehicle``.

The legacy pitch sign of ``stateEstimate.pitch`` / ``stabilizer.pitch`` (> 0 nose up) is
applied here, once, when reading the estimator's right-handed angles.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from functools import partial
from operator import attrgetter
from typing import TYPE_CHECKING

from groundstation.sim import inner_loop as il
from groundstation.sim.crtp.toc import (
    LOG_FLOAT,
    LOG_INT8,
    LOG_INT16,
    LOG_UINT8,
    LOG_UINT16,
    LOG_UINT32,
    P_FLOAT,
    P_INT8,
    P_UINT8,
    P_UINT16,
    P_UINT32,
    LogVar,
    ParamVar,
)
from groundstation.sim.decks import deck_params
from groundstation.sim.encoding import compress_quaternion
from groundstation.sim.firmware import param_hooks as hooks
from groundstation.sim.toc_client import build_client_log_vars, build_client_params

if TYPE_CHECKING:
    from groundstation.sim.vehicle import SimVehicle

DEG = 180.0 / math.pi
FIRMWARE_REVISION0 = 0x5A1E0012


def build_log_vars(v: SimVehicle) -> list[LogVar]:
    def est(name: str) -> Callable[[], float]:
        """The reader of one field of the latest estimate (C calls only: read at 100 Hz)."""
        return partial(attrgetter(f"est.{name}"), v)

    L = LogVar
    out: list[LogVar] = []
    for axis in "xyz":
        out.append(L("stateEstimate", axis, LOG_FLOAT, est(axis), "m"))
    for axis in ("vx", "vy", "vz"):
        out.append(L("stateEstimate", axis, LOG_FLOAT, est(axis), "m/s"))
    for axis in ("ax", "ay", "az"):
        out.append(L("stateEstimate", axis, LOG_FLOAT, est(axis), "g"))
    out += [
        L("stateEstimate", "roll", LOG_FLOAT, lambda: v.est.roll * DEG, "deg"),
        L("stateEstimate", "pitch", LOG_FLOAT, lambda: -v.est.pitch * DEG,
          "deg, legacy: >0 nose up"),
        L("stateEstimate", "yaw", LOG_FLOAT, lambda: v.est.yaw * DEG, "deg"),
    ]
    for c in ("qx", "qy", "qz", "qw"):
        out.append(L("stateEstimate", c, LOG_FLOAT, est(c)))
    for axis in "xyz":
        out.append(
            L("stateEstimateZ", axis, LOG_INT16, lambda a=axis: getattr(v.est, a) * 1000, "mm")
        )
    for axis in ("vx", "vy", "vz"):
        out.append(
            L("stateEstimateZ", axis, LOG_INT16, lambda a=axis: getattr(v.est, a) * 1000, "mm/s")
        )
    for axis in ("ax", "ay", "az"):
        out.append(
            L("stateEstimateZ", axis, LOG_INT16, lambda a=axis: getattr(v.est, a) * 9810.0,
              "mm/s^2")
        )
    out += [
        L(
            "stateEstimateZ",
            "quat",
            LOG_UINT32,
            lambda: compress_quaternion(v.est.qx, v.est.qy, v.est.qz, v.est.qw),
        ),
        L(
            "stateEstimateZ",
            "rateRoll",
            LOG_INT16,
            lambda: math.radians(v._imu.item(il.IMU_GYRO)) * 1000,
            "mrad/s",
        ),
        L(
            "stateEstimateZ",
            "ratePitch",
            LOG_INT16,
            lambda: -math.radians(v._imu.item(il.IMU_GYRO + 1)) * 1000,
            "mrad/s",
        ),
        L(
            "stateEstimateZ",
            "rateYaw",
            LOG_INT16,
            lambda: math.radians(v._imu.item(il.IMU_GYRO + 2)) * 1000,
            "mrad/s",
        ),
        L("stabilizer", "roll", LOG_FLOAT, lambda: v.est.roll * DEG, "deg"),
        L("stabilizer", "pitch", LOG_FLOAT, lambda: -v.est.pitch * DEG, "deg, legacy: >0 nose up"),
        L("stabilizer", "yaw", LOG_FLOAT, lambda: v.est.yaw * DEG, "deg"),
        L("stabilizer", "thrust", LOG_FLOAT, lambda: v.controller.out_thrust),
        L("stabilizer", "rtStab", LOG_FLOAT, lambda: 1000.0, "Hz"),
        L("stabilizer", "intToOut", LOG_UINT32, lambda: 0),
    ]
    # Multi-ranger + Flow deck rangers, in the firmware's TOC order
    names = ("front", "back", "up", "left", "right")
    for i, n in enumerate(names):
        out.append(L("range", n, LOG_UINT16, lambda i=i: v.ranges_mm[i], "mm"))
    out.append(L("range", "zrange", LOG_UINT16, lambda: v.zrange_mm, "mm"))
    out += [
        L("motion", "motion", LOG_UINT8, lambda: v.flow[3]),
        L("motion", "deltaX", LOG_INT16, lambda: v.flow[0], "flow/fr"),
        L("motion", "deltaY", LOG_INT16, lambda: v.flow[1], "flow/fr"),
        L("motion", "shutter", LOG_UINT16, lambda: 400 if v.flow[3] else 0),
        L("motion", "squal", LOG_UINT8, lambda: v.flow[2]),
        L("motion", "outlierCount", LOG_UINT8, lambda: v.flow_outliers & 0xFF),
    ]
    for i, axis in enumerate("xyz"):
        out.append(L("acc", axis, LOG_FLOAT, lambda i=i: v._imu.item(il.IMU_ACC + i), "g"))
    for i, axis in enumerate("xyz"):
        out.append(L("gyro", axis, LOG_FLOAT, lambda i=i: v._imu.item(il.IMU_GYRO + i), "deg/s"))
    out += [
        L("pm", "vbat", LOG_FLOAT, lambda: v.battery.vbat_v, "V"),
        L("pm", "vbatMV", LOG_UINT16, lambda: v.battery.vbat_v * 1000, "mV"),
        L("pm", "state", LOG_INT8, lambda: v.pm_state),
        L("pm", "batteryLevel", LOG_UINT8, lambda: v.battery.level_percent(), "%"),
        L("supervisor", "info", LOG_UINT16, v.supervisor_bits),
        L("sys", "canfly", LOG_UINT8, lambda: int(bool(v.supervisor_bits() & 0x08))),
        L("sys", "isFlying", LOG_UINT8, lambda: int(bool(v.supervisor_bits() & 0x10))),
        L("sys", "isTumbled", LOG_UINT8, lambda: int(v.supervisor.tumbled)),
        L("radio", "rssi", LOG_UINT8, lambda: v.rssi_dbm),
        L("radio", "isConnected", LOG_UINT8, lambda: int(v.link_connected)),
        L("kalman", "varPX", LOG_FLOAT, est("var_px"), "m^2"),
        L("kalman", "varPY", LOG_FLOAT, est("var_py"), "m^2"),
        L("kalman", "varPZ", LOG_FLOAT, est("var_pz"), "m^2"),
        L("kalman", "stateX", LOG_FLOAT, est("x"), "m"),
        L("kalman", "stateY", LOG_FLOAT, est("y"), "m"),
        L("kalman", "stateZ", LOG_FLOAT, est("z"), "m"),
    ]
    sp = lambda: v.active_setpoint  # noqa: E731
    for field, unit in (
        ("x", "m"),
        ("y", "m"),
        ("z", "m"),
        ("vx", "m/s"),
        ("vy", "m/s"),
        ("vz", "m/s"),
        ("ax", "m/s^2"),
        ("ay", "m/s^2"),
        ("az", "m/s^2"),
    ):
        out.append(L("ctrltarget", field, LOG_FLOAT, lambda f=field: getattr(sp(), f), unit))
    out += [
        L("ctrltarget", "roll", LOG_FLOAT, lambda: v.controller.roll_des, "deg"),
        L("ctrltarget", "pitch", LOG_FLOAT, lambda: v.controller.pitch_des, "deg, legacy"),
        L("ctrltarget", "yaw", LOG_FLOAT, lambda: sp().yaw_rate_dps, "deg/s"),
        L("ctrltarget", "thrust", LOG_FLOAT, lambda: sp().thrust),
    ]
    # controller_pid.c's desired attitude and attitude_pid_controller.c's rate-PID integrals;
    # read through the vehicle each time: a reboot builds a new controller
    out += [
        L("controller", "roll", LOG_FLOAT, lambda: v.controller.roll_des, "deg"),
        L("controller", "pitch", LOG_FLOAT, lambda: v.controller.pitch_des, "deg, legacy"),
        L("controller", "yaw", LOG_FLOAT, lambda: v.controller.yaw_des, "deg"),
    ]
    for axis, pid in (("roll", il.PID_ROLL_RATE), ("pitch", il.PID_PITCH_RATE),
                      ("yaw", il.PID_YAW_RATE)):
        out.append(L("pid_rate", f"{axis}_outI", LOG_FLOAT,
                     lambda p=pid: v.controller.rate_integral_out(p), "mixer units"))
    for i in range(4):
        out.append(L("motor", f"m{i + 1}", LOG_UINT16, lambda i=i: v.motor_cmd[i]))
    out += [
        L("sim", "truthX", LOG_FLOAT, lambda: v.physics.px, "m (ground truth, sim only)"),
        L("sim", "truthY", LOG_FLOAT, lambda: v.physics.py, "m (ground truth, sim only)"),
        L("sim", "truthZ", LOG_FLOAT, lambda: v.physics.pz, "m (ground truth, sim only)"),
        L("sim", "wallNormal", LOG_FLOAT, lambda: v.physics.wall_normal, "N"),
    ]
    return [*out, *build_client_log_vars(v)]


def build_params(v: SimVehicle) -> list[ParamVar]:
    P = ParamVar
    f = v.faults
    scene_set = v.set_scene_value
    return [
        *deck_params(),
        P("motion", "disable", P_UINT8, 0, core=False,
          on_set=lambda x: setattr(v, "flow_disabled", bool(x))),
        P("motion", "adaptive", P_UINT8, 0, core=False),
        P("multiranger", "filterMask", P_UINT16, 0, core=False),
        P("kalman", "resetEstimation", P_UINT8, 0, on_set=partial(hooks.reset_estimation, v)),
        P("kalman", "initialX", P_FLOAT, 0.0),
        P("kalman", "initialY", P_FLOAT, 0.0),
        P("kalman", "initialZ", P_FLOAT, 0.0),
        P("kalman", "initialYaw", P_FLOAT, 0.0),
        P("stabilizer", "estimator", P_UINT8, 2),
        P("stabilizer", "controller", P_UINT8, 1, on_set=partial(hooks.controller_select, v)),
        P("stabilizer", "stop", P_UINT8, 0, on_set=partial(hooks.stabilizer_stop, v)),
        P("commander", "enHighLevel", P_UINT8, 1),
        P(
            "flightmode",
            "althold",
            P_UINT8,
            0,
            on_set=lambda x: setattr(v.modes, "althold", int(x)),
        ),
        P(
            "flightmode",
            "poshold",
            P_UINT8,
            0,
            on_set=lambda x: setattr(v.modes, "poshold", int(x)),
        ),
        P("flightmode", "posSet", P_UINT8, 0, on_set=lambda x: setattr(v.modes, "pos_set", int(x))),
        P(
            "flightmode",
            "yawMode",
            P_UINT8,
            2,
            core=False,
            on_set=lambda x: setattr(v.modes, "yaw_mode", int(x)),
        ),
        P(
            "flightmode",
            "stabModeRoll",
            P_UINT8,
            1,
            on_set=lambda x: setattr(v.modes, "stab_mode_roll", int(x)),
        ),
        P(
            "flightmode",
            "stabModePitch",
            P_UINT8,
            1,
            on_set=lambda x: setattr(v.modes, "stab_mode_pitch", int(x)),
        ),
        P(
            "flightmode",
            "stabModeYaw",
            P_UINT8,
            0,
            on_set=lambda x: setattr(v.modes, "stab_mode_yaw", int(x)),
        ),
        P("posCtlPid", "thrustBase", P_UINT16, 36000, persistent=True, core=False,
          on_set=lambda x: setattr(v.controller, "thrust_base", float(x))),
        P("hlCommander", "vtoff", P_FLOAT, 0.5),
        P("hlCommander", "vland", P_FLOAT, 0.2),
        P("hlCommander", "groupmask", P_UINT8, 0),
        P("pm", "lowVoltage", P_FLOAT, 3.2, persistent=True),
        P("pm", "criticalLowVoltage", P_FLOAT, 3.0, persistent=True),
        P(
            "supervisor",
            "tmblChckEn",
            P_UINT8,
            1,
            persistent=True,
            core=False,
            on_set=lambda x: setattr(v.supervisor, "tumble_check_enabled", bool(x)),
        ),
        P("firmware", "revision0", P_UINT32, FIRMWARE_REVISION0, readonly=True),
        P("firmware", "revision1", P_UINT16, 0x0012, readonly=True),
        P("firmware", "modified", P_UINT8, 0, readonly=True),
        P("cpu", "flash", P_UINT16, 1024, readonly=True),
        P("cpu", "id0", P_UINT32, 0x00470031, readonly=True),
        P("cpu", "id1", P_UINT32, 0x30345118, readonly=True),
        P("cpu", "id2", P_UINT32, 0x36383233, readonly=True),
        P("system", "selftestPassed", P_INT8, 1, readonly=True),
        P("crtpsrv", "echoDelay", P_UINT16, 0, core=False),
        # the simulator's own settings: world and faults, changeable by a test or operator
        P(
            "sim",
            "reboot",
            P_UINT8,
            0,
            core=False,
            on_set=partial(hooks.reboot, v),
            doc="write 1: power-cycle the vehicle (flight state, battery), keep the link",
        ),
        P(
            "sim",
            "wallX",
            P_FLOAT,
            v.scene.wall_x_m if v.scene.wall_x_m is not None else -1.0,
            core=False,
            on_set=lambda x: scene_set("wall_x", x),
            doc="m; < 0 removes the wall",
        ),
        P(
            "sim",
            "muStatic",
            P_FLOAT,
            v.scene.friction.mu_static,
            core=False,
            on_set=lambda x: scene_set("mu_static", x),
        ),
        P(
            "sim",
            "muKinetic",
            P_FLOAT,
            v.scene.friction.mu_kinetic,
            core=False,
            on_set=lambda x: scene_set("mu_kinetic", x),
        ),
        P(
            "sim",
            "windX",
            P_FLOAT,
            v.scene.wind.mean_mps[0],
            core=False,
            on_set=lambda x: scene_set("wind_x", x),
        ),
        P(
            "sim",
            "windY",
            P_FLOAT,
            v.scene.wind.mean_mps[1],
            core=False,
            on_set=lambda x: scene_set("wind_y", x),
        ),
        P(
            "sim",
            "windZ",
            P_FLOAT,
            v.scene.wind.mean_mps[2],
            core=False,
            on_set=lambda x: scene_set("wind_z", x),
        ),
        P(
            "sim",
            "gust",
            P_FLOAT,
            v.scene.wind.gust_std_mps,
            core=False,
            on_set=lambda x: scene_set("gust", x),
        ),
        P(
            "sim",
            "lossUp",
            P_FLOAT,
            f.uplink_loss,
            core=False,
            on_set=lambda x: setattr(f, "uplink_loss", min(1.0, max(0.0, x))),
        ),
        P(
            "sim",
            "lossDown",
            P_FLOAT,
            f.downlink_loss,
            core=False,
            on_set=lambda x: setattr(f, "downlink_loss", min(1.0, max(0.0, x))),
        ),
        P(
            "sim",
            "latencyMs",
            P_FLOAT,
            f.latency_ms,
            core=False,
            on_set=lambda x: setattr(f, "latency_ms", max(0.0, x)),
        ),
        P(
            "sim",
            "jitterMs",
            P_FLOAT,
            f.jitter_ms,
            core=False,
            on_set=lambda x: setattr(f, "jitter_ms", max(0.0, x)),
        ),
        P(
            "sim",
            "tofDropout",
            P_UINT8,
            int(f.tof_dropout),
            core=False,
            on_set=lambda x: setattr(f, "tof_dropout", bool(x)),
        ),
        P(
            "sim",
            "flowDropout",
            P_UINT8,
            int(f.flow_dropout),
            core=False,
            on_set=lambda x: setattr(f, "flow_dropout", bool(x)),
        ),
        P(
            "sim",
            "batterySagV",
            P_FLOAT,
            f.battery_sag_v,
            core=False,
            on_set=lambda x: setattr(f, "battery_sag_v", max(0.0, x)),
        ),
        P(
            "sim",
            "motorIndex",
            P_UINT8,
            f.motor_index,
            core=False,
            on_set=lambda x: setattr(f, "motor_index", int(x) if 0 <= x <= 4 else 0),
        ),
        P(
            "sim",
            "motorFraction",
            P_FLOAT,
            f.motor_fraction,
            core=False,
            on_set=lambda x: setattr(f, "motor_fraction", min(1.0, max(0.0, x))),
        ),
        *build_client_params(v),
    ]
