"""One simulated Crazyflie 2.1: physics, sensors, onboard firmware and its CRTP services.

Time is an integer millisecond tick (the firmware's 1 kHz stabilizer tick) so that log
timestamps, rates and the watchdogs are exact and a seeded run repeats bit for bit. Stepping
is done either by the caller (lockstep: ``advance``) or by a real-time runner thread.

Request/reply traffic from the host is answered at once, inside ``host_packet``, so a
lockstep client can connect without anyone advancing the clock; everything that depends on
time (setpoints taking effect, log data, watchdogs) happens on ticks.
"""

from __future__ import annotations

import hashlib
import heapq
import logging
import math
import random
import struct
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import ClassVar

import numpy as np

from groundstation.sim import inner_loop as il
from groundstation.sim.config import SimConfig
from groundstation.sim.crtp.commander import FlightModes, RpytDecoder, decode_generic
from groundstation.sim.crtp.log_service import LogService
from groundstation.sim.crtp.param_service import ParamService
from groundstation.sim.crtp.toc import LogToc, ParamToc
from groundstation.sim.downlink import Downlink
from groundstation.sim.estimator import EstimatorOutput, OnboardEstimator
from groundstation.sim.firmware import planner as pl
from groundstation.sim.firmware import supervisor as sv
from groundstation.sim.firmware.controller import PidController
from groundstation.sim.firmware.paper_attitude import CONTROLLER_PAPER, PaperAttitude
from groundstation.sim.firmware.setpoint import (
    ABS,
    DISABLE,
    PRIORITY_CRTP,
    PRIORITY_DISABLE,
    PRIORITY_HIGHLEVEL,
    VELOCITY,
    Setpoint,
    null_setpoint,
)
from groundstation.sim.physics import RigidBodyPhysics, TruthState
from groundstation.sim.scene import FrictionProfile, Wind
from groundstation.sim.sensors import (
    Battery,
    FlowSensor,
    Imu,
    MultiRanger,
    ZRanger,
    down_ray_hits_m,
)
from groundstation.sim.toc_definitions import build_log_vars, build_params

_log = logging.getLogger(__name__)

PROTOCOL_VERSION = 12
HL_SIZES = {0: 2, 3: 2, 4: 23, 5: 9, 6: 9, 7: 15, 8: 15, 11: 24, 12: 24, 13: 10}
"""Exact payload size of each high-level commander command (cflib's struct formats)."""
FIRMWARE_TAG = b"2025.02"
DEVICE_TYPE = b"Crazyflie 2.1"
SOURCE_REPLY = b"Bitcraze Crazyflie".ljust(30, b"\0")
DEG = 180.0 / math.pi
LOCKSTEP_DRAIN_TIMEOUT_S = 10.0
NOISE_BLOCK = 1 << 15
"""Standard normal samples drawn at a time for the IMU (numpy is fast in bulk)."""

PORT_CONSOLE, PORT_PARAM, PORT_COMMANDER, PORT_MEM, PORT_LOG = 0, 2, 3, 4, 5
PORT_LOCALIZATION, PORT_GENERIC, PORT_HL, PORT_SUPERVISOR = 6, 7, 8, 9
PORT_PLATFORM, PORT_LINK = 13, 15


def header(port: int, channel: int) -> int:
    return ((port & 0x0F) << 4) | (channel & 0x03)


@dataclass
class LinkCounters:
    """What crossed the simulated link, for tests and link-health displays."""

    up_packets: int = 0
    up_lost: int = 0
    down_packets: int = 0
    down_lost: int = 0
    ignored: int = 0
    """Unknown, short or malformed packets: dropped without any effect."""
    setpoints: int = 0


class SimVehicle:
    """A simulated Crazyflie; thread-safe, all state changes under one lock."""

    TICK_S = 0.001

    def __init__(self, config: SimConfig | None = None, vehicle_id: str = "0") -> None:
        self.config = config or SimConfig()
        self.vehicle_id = vehicle_id
        self.faults = self.config.faults
        self.profile = self.config.profile
        self.scene = self.config.scene
        self._lock = threading.RLock()
        seed = self.config.seed
        self._rng_sensors = random.Random(seed * 7919 + 1)
        self._link_seed = seed
        """Link faults draw from (seed, direction, sim time, packet), see :meth:`_link_draw`."""
        self._draw_ms = -1
        self._draw_seen: dict[bytes, int] = {}
        self._rng_side = random.Random(seed * 7919 + 4)
        self.modes = FlightModes()
        self.counters = LinkCounters()
        self.downlink: Downlink | None = None
        self._runner: threading.Thread | None = None
        self._running = False
        self.realtime_overruns = 0
        self._build()
        self.log = LogService(LogToc(build_log_vars(self)))
        self.params = ParamService(ParamToc(build_params(self)))
        self._param_index = self.params.toc.by_name
        self._p_low = self.params.toc.params[self._param_index["pm.lowVoltage"]]
        self._p_critical = self.params.toc.params[self._param_index["pm.criticalLowVoltage"]]

    # -- construction and reboot ---------------------------------------------------------
    def _build(self) -> None:
        """Everything a power cycle resets."""
        cfg = self.config
        self.now_ms = 0
        self._frac_ms = 0.0
        self.physics = RigidBodyPhysics(self.profile, self.scene, self._rng_sensors)
        self.physics.reset(cfg.start.x_m, cfg.start.y_m, cfg.start.yaw_rad)
        noise = cfg.sensor_noise_scale
        self.imu = Imu(self._rng_sensors, noise_scale=noise)
        self.flow_sensor = FlowSensor(noise_scale=noise)
        self.zranger = ZRanger(noise_scale=noise)
        self.multiranger = MultiRanger(noise_scale=noise)
        self.battery = Battery(self._rng_sensors, noise_scale=noise)
        self.estimator = OnboardEstimator()
        self.estimator.reset(cfg.start.x_m, cfg.start.y_m, 0.0, cfg.start.yaw_rad)
        self.est: EstimatorOutput = self.estimator.output()
        self.controller = PidController()
        self.controller.reset(math.degrees(cfg.start.yaw_rad))
        self.planner = pl.Planner()
        self.supervisor = sv.Supervisor()
        self.rpyt = RpytDecoder(self.modes)
        self.priority = PRIORITY_DISABLE
        self._sp = np.zeros(il.N_SP)
        # the high-level commander's two setpoints, updated in place at 100 Hz
        self._hl_null = null_setpoint(0, PRIORITY_HIGHLEVEL)
        self._hl_goal = Setpoint(
            mode_x=ABS, mode_y=ABS, mode_z=ABS, mode_yaw=ABS, priority=PRIORITY_HIGHLEVEL
        )
        self.active_setpoint = null_setpoint(0, PRIORITY_DISABLE)
        self._att = np.zeros(3)
        self._imu = np.zeros(il.N_IMU)
        self._imu[il.IMU_ACC_BIAS : il.IMU_ACC_BIAS + 3] = self.imu.acc_bias_g
        self._imu[il.IMU_GYRO_BIAS : il.IMU_GYRO_BIAS + 3] = self.imu.gyro_bias_dps
        self._imu[il.IMU_ACC_STD] = self.imu.acc_noise_g
        self._imu[il.IMU_GYRO_STD] = self.imu.gyro_noise_dps
        self._imu[il.IMU_ACC + 2] = 1.0
        self._noise_rng = np.random.Generator(np.random.PCG64(self.config.seed * 7919 + 5))
        self._noise = self._noise_rng.standard_normal(NOISE_BLOCK)
        self._noise_at = np.zeros(1, dtype=np.int64)
        self._mot = np.zeros(il.N_MOT)
        k_thrust = self.profile.thrust_scale
        self._mot[il.MOT_N_PER_CMD] = self.profile.thrust_max_per_motor_n * k_thrust / 65535.0
        self._mot[il.MOT_F_MIN] = self.profile.thrust_min_per_motor_n * k_thrust
        self._mot[il.MOT_F_AVAIL] = self.profile.thrust_max_per_motor_n * k_thrust
        self._mot[il.MOT_SCALE : il.MOT_SCALE + 4] = 1.0
        self._mot[il.MOT_ALLOWED] = 1.0
        self._scales_set = (1.0, 1.0, 1.0, 1.0)
        self.onboard: PaperAttitude | None = None
        """The paper's attitude laws when ``stabilizer.controller`` = 7, else None (PID)."""
        self.ranges_mm = [32767] * 5
        self.zrange_mm = 8190
        self.flow = (0, 0, 0, 0)
        self.flow_outliers = 0
        self.flow_disabled = False
        self.pm_state = 0
        self._up_delayed: list[tuple[int, int, int, int, bytes]] = []
        self._down_delayed: list[tuple[int, int, int, bytes]] = []
        self._down_last_release: dict[int, int] = {}
        self._seq = 0
        self._last_uplink_ms = -(10**9)
        self._sup_state_seen = self.supervisor.state
        self._stats_window = [0, 0, 0, 0]  # up, up_lost, down, down_lost in this window
        self.pending_link_stats: dict[str, float] | None = None
        self.rssi_dbm = 40

    def reboot(self) -> None:
        """Power cycle: flight state, battery and the drone's own params go back to boot.

        The link and its log blocks survive, unlike a real power cycle, so that a connected
        client (a test, the operator) can go on after a lock without reconnecting.
        """
        with self._lock:
            self._build()
            self.log.reschedule(self.now_ms)
            for i, p in enumerate(self.params.toc.params):
                if p.group != "sim" and p.value != p.default and not p.readonly:
                    p.value = p.default
                    if p.on_set is not None:
                        p.on_set(p.value)
                    self._reply(PORT_PARAM, 3, self.params.value_updated(i))
            self.modes.__init__()  # type: ignore[misc]
            self._console("SYS: reboot (simulated power cycle)\n")

    # -- public sim-only API -------------------------------------------------------------
    @property
    def now_s(self) -> float:
        return self.now_ms / 1000.0

    def truth(self) -> TruthState:
        """Ground truth (never seen by the onboard estimator)."""
        with self._lock:
            return self.physics.truth()

    def supervisor_bits(self) -> int:
        p = self.planner
        return self.supervisor.bitfield(
            hl_active=p.state in (pl.FLYING, pl.LANDING),
            hl_finished=p.finished,
            hl_disabled=p.state == pl.DISABLED,
        )

    @property
    def link_connected(self) -> bool:
        return self.now_ms - self._last_uplink_ms < 1000

    def set_param(self, name: str, value: float) -> None:
        """Change a param from the simulator side; connected clients get VALUE_UPDATED."""
        with self._lock:
            index = self._param_index[name]
            self.params._apply(index, value)
            self._reply(PORT_PARAM, 3, self.params.value_updated(index))

    def get_param(self, name: str) -> float:
        return self.params.toc.params[self._param_index[name]].value

    def set_scene_value(self, key: str, value: float) -> None:
        s = self.scene
        if key == "wall_x":
            s = replace(s, wall_x_m=None if value < 0 else float(value))
        elif key in ("mu_static", "mu_kinetic"):
            fr = s.friction
            mu_s = value if key == "mu_static" else fr.mu_static
            mu_k = value if key == "mu_kinetic" else fr.mu_kinetic
            s = replace(s, friction=FrictionProfile(f"mu={mu_s:g}", max(0.0, mu_s), max(0.0, mu_k)))
        elif key in ("wind_x", "wind_y", "wind_z"):
            mean = list(s.wind.mean_mps)
            mean["xyz".index(key[-1])] = float(value)
            s = replace(s, wind=replace(s.wind, mean_mps=(mean[0], mean[1], mean[2])))
        elif key == "gust":
            s = replace(s, wind=Wind(s.wind.mean_mps, max(0.0, float(value)), s.wind.gust_tau_s))
        self.scene = s
        self.physics.scene = s

    def place(
        self, x_m: float, y_m: float, z_m: float, roll_rad: float = 0.0,
        pitch_rad: float = 0.0, yaw_rad: float = 0.0, motor_thrust_n: float = 0.0,
    ) -> None:
        """Test API: put the vehicle at a pose, at rest, motors spinning at a thrust each,
        with the onboard estimator told the same pose (as after a Kalman reset there)."""
        with self._lock:
            self.physics.place(x_m, y_m, z_m, roll_rad, pitch_rad, yaw_rad, motor_thrust_n)
            self.estimator.reset(x_m, y_m, z_m, yaw_rad)
            self.estimator.set_attitude(roll_rad, pitch_rad, yaw_rad)
            self.est = self.estimator.output()
            self._attitude_estimate_to_inner_loop()

    @property
    def active_setpoint(self) -> Setpoint:
        return self._active_setpoint

    @active_setpoint.setter
    def active_setpoint(self, sp: Setpoint) -> None:
        """The commander's current setpoint; its attitude part goes to the inner loop."""
        self._active_setpoint = sp
        self._sp[:] = (  # in the order of inner_loop.SP_*
            sp.mode_x, sp.mode_y, sp.mode_z, sp.mode_roll, sp.mode_pitch, sp.mode_yaw,
            sp.roll_deg, sp.pitch_deg, sp.yaw_deg, sp.roll_rate_dps, sp.pitch_rate_dps,
            sp.yaw_rate_dps, sp.thrust,
        )

    @property
    def motor_cmd(self) -> list[int]:
        """The four 16-bit motor commands after the mixer (``motor.m1`` … ``m4``)."""
        return [int(x) for x in self._mot[il.MOT_CMD : il.MOT_CMD + 4].tolist()]

    @property
    def _force_req(self) -> tuple[float, float, float, float]:
        f = self._mot[il.MOT_FORCE : il.MOT_FORCE + 4].tolist()
        return (f[0], f[1], f[2], f[3])

    @property
    def acc_g(self) -> tuple[float, float, float]:
        """Latest accelerometer sample (g, body)."""
        a = self._imu[il.IMU_ACC : il.IMU_ACC + 3].tolist()
        return (a[0], a[1], a[2])

    @property
    def gyro_dps(self) -> tuple[float, float, float]:
        """Latest gyro sample (deg/s, body)."""
        g = self._imu[il.IMU_GYRO : il.IMU_GYRO + 3].tolist()
        return (g[0], g[1], g[2])

    def _attitude_estimate_to_inner_loop(self) -> None:
        roll, pitch, yaw = self.estimator.attitude_rad()
        self._att[0] = roll * DEG
        self._att[1] = -pitch * DEG  # the firmware's legacy pitch sign
        self._att[2] = yaw * DEG

    def blackout(self, duration_s: float) -> None:
        """Kill the link in both directions for ``duration_s`` of simulation time."""
        self.faults.blackout_until_s = self.now_s + duration_s

    # -- param hooks ---------------------------------------------------------------------
    def on_reset_estimation(self, value: float) -> None:
        if value:
            gp = self.get_param
            self.estimator.reset(
                gp("kalman.initialX"),
                gp("kalman.initialY"),
                gp("kalman.initialZ"),
                gp("kalman.initialYaw"),
            )
            self.est = self.estimator.output()

    def on_stabilizer_stop(self, value: float) -> None:
        if value:
            self._emergency_stop("stabilizer.stop param")

    def on_controller_select(self, value: float) -> None:
        """1 (and any firmware value) selects the firmware PID; 7 the paper's attitude laws."""
        if int(value) == CONTROLLER_PAPER:
            if self.onboard is None:
                self.onboard = PaperAttitude(self.profile)
                self.onboard.reset(self.estimator.attitude_rad()[2])
            self._mot[il.MOT_DIRECT] = 1.0
        else:
            self.onboard = None
            self._mot[il.MOT_DIRECT] = 0.0

    def on_reboot(self, value: float) -> None:
        if value:
            self.params.toc.params[self._param_index["sim.reboot"]].value = 0
            self.reboot()

    # -- link: host -> vehicle -----------------------------------------------------------
    def attach_link(self) -> Downlink:
        """A new client takes the link; the previous one (if any) is cut off."""
        with self._lock:
            if self.downlink is not None:
                self.downlink.close()
            self.downlink = Downlink()
            return self.downlink

    def detach_link(self, downlink: Downlink) -> None:
        with self._lock:
            downlink.close()
            if self.downlink is downlink:
                self.downlink = None

    def _blacked_out(self) -> bool:
        return self.now_s < self.faults.blackout_until_s

    def host_packet(self, hdr: int, data: bytes) -> None:
        """One CRTP packet from the host (any thread)."""
        with self._lock:
            self.counters.up_packets += 1
            self._stats_window[0] += 1
            if self._blacked_out():
                self.counters.up_lost += 1
                self._stats_window[1] += 1
                return
            self._last_uplink_ms = self.now_ms
            if (hdr & 0xF3) == 0xF3:
                return  # null packet
            port = (hdr >> 4) & 0x0F
            channel = hdr & 0x03
            data = bytes(data)
            stream = port == PORT_COMMANDER or (port == PORT_GENERIC and channel == 0)
            if stream:
                f = self.faults
                if f.uplink_loss and self._link_draw(0, hdr, data) < f.uplink_loss:
                    self.counters.up_lost += 1
                    self._stats_window[1] += 1
                    return
                delay = self._delay_ms(1, hdr, data)
                if delay:
                    self._seq += 1
                    heapq.heappush(
                        self._up_delayed, (self.now_ms + delay, self._seq, port, channel, data)
                    )
                    return
            self._dispatch(port, channel, data)

    def _delay_ms(self, direction: int, hdr: int, data: bytes) -> int:
        f = self.faults
        if not f.latency_ms and not f.jitter_ms:
            return 0
        jitter = self._link_draw(direction, hdr, data) * f.jitter_ms if f.jitter_ms else 0.0
        return round(f.latency_ms + jitter)

    def _link_draw(self, direction: int, hdr: int, data: bytes) -> float:
        """A uniform draw in [0, 1) for one packet's loss or jitter, from the seed, the
        direction (0/1 up loss/jitter, 2/3 down), the sim time, the packet's bytes and how
        many identical packets came before it in this millisecond: not from the order in
        which packets reach the fake. A sequential RNG per direction made a lossy lockstep
        run differ from one process to the next (the host's threads interleave cflib's own
        packets with the loop's differently each time, and every later draw shifted)."""
        if self._draw_ms != self.now_ms:
            self._draw_ms = self.now_ms
            self._draw_seen.clear()
        key = struct.pack("<qBqB", self._link_seed, direction, self.now_ms, hdr & 0xFF) + data
        n = self._draw_seen.get(key, 0)
        self._draw_seen[key] = n + 1
        digest = hashlib.blake2b(key + n.to_bytes(4, "little"), digest_size=8).digest()
        return int.from_bytes(digest, "little") / 18446744073709551616.0

    def _ignored(self) -> None:
        self.counters.ignored += 1

    def _dispatch(self, port: int, ch: int, data: bytes) -> None:
        try:
            handler = self._handlers.get(port)
            if handler is None or not handler(self, ch, data):
                self._ignored()
        except (struct.error, IndexError, ValueError, OverflowError):
            self._ignored()  # malformed: ignored and counted, as the firmware does
        except Exception:  # a bug here must never take the link down with it
            self._ignored()
            _log.exception("sim: packet on port %d channel %d raised; ignored", port, ch)

    # each handler returns True if it understood the packet
    def _on_link(self, ch: int, data: bytes) -> bool:
        if ch == 0:
            self._stream(PORT_LINK, 0, data)
            return True
        if ch == 1:
            self._reply(PORT_LINK, 1, SOURCE_REPLY)
            return True
        return ch == 2

    def _on_platform(self, ch: int, data: bytes) -> bool:
        if not data:
            return False
        if ch == 1:
            if data[0] == 0:
                self._reply(PORT_PLATFORM, 1, struct.pack("<Bi", 0, PROTOCOL_VERSION))
            elif data[0] == 1:
                self._reply(PORT_PLATFORM, 1, b"\x01" + FIRMWARE_TAG)
            elif data[0] == 2:
                self._reply(PORT_PLATFORM, 1, b"\x02" + DEVICE_TYPE)
            else:
                return False
            return True
        if ch == 0:
            cmd = data[0]
            if cmd == 0 and len(data) >= 2:
                self._reply(PORT_PLATFORM, 0, data[:2])
            elif cmd == 1 and len(data) >= 2:
                self._reply(PORT_PLATFORM, 0, bytes([1, 1, 1]))
            elif cmd == 2:
                ok = self.supervisor.crash_recovery()
                self._reply(PORT_PLATFORM, 0, bytes([2, int(ok), int(ok)]))
            elif cmd == 3:
                self._reply(PORT_PLATFORM, 0, b"")
            else:
                return False
            return True
        return False

    def _on_mem(self, ch: int, data: bytes) -> bool:
        if ch == 0 and data and data[0] == 1:
            self._reply(PORT_MEM, 0, bytes([1, 0]))
            return True
        return False

    def _on_log(self, ch: int, data: bytes) -> bool:
        if ch == 0:
            reply = self.log.toc_request(data)
        elif ch == 1:
            reply = self.log.control(data, self.now_ms)
        else:
            return False
        if reply is None:
            return False
        self._reply(PORT_LOG, ch, reply)
        return True

    def _on_param(self, ch: int, data: bytes) -> bool:
        if ch == 0:
            reply = self.params.toc_request(data)
        elif ch == 1:
            reply = self.params.read(data)
        elif ch == 2:
            reply, _ = self.params.write(data)
        else:
            reply, _ = self.params.misc(data)
        if reply is None:
            return False
        self._reply(PORT_PARAM, ch, reply)
        return True

    def _on_commander(self, ch: int, data: bytes) -> bool:
        if ch != 0:
            return False
        sp = self.rpyt.decode(data, self.now_ms)
        if sp is None:
            return False
        self._accept_crtp_setpoint(sp)
        return True

    def _on_generic(self, ch: int, data: bytes) -> bool:
        if ch == 0:
            sp = decode_generic(data, self.now_ms)
            if sp is None:
                return False
            self._accept_crtp_setpoint(sp)
            return True
        if ch == 1 and len(data) == 5 and data[0] == 0:  # notify setpoint stop
            if self.priority == PRIORITY_CRTP:
                self.priority = PRIORITY_HIGHLEVEL
            return True
        return False

    def _accept_crtp_setpoint(self, sp: Setpoint) -> None:
        self.counters.setpoints += 1
        if self.supervisor.state == sv.LOCKED:
            return
        self.planner.stop()
        self.priority = PRIORITY_CRTP
        self.active_setpoint = sp

    def _on_hl(self, ch: int, data: bytes) -> bool:
        if ch != 0 or not data:
            return False
        cmd = data[0]
        t = self.now_s
        result = 0
        est = self.est
        if len(data) != HL_SIZES.get(cmd, -1):
            return False  # unknown command or wrong size: ignored
        if cmd in (7, 8):  # TAKEOFF_2 / LAND_2
            _, _mask, height, yaw, use_current, duration = struct.unpack_from("<BBff?f", data)
            if not all(math.isfinite(v) for v in (height, yaw, duration)) or duration <= 0:
                return False
            target_yaw = est.yaw if use_current else yaw
            if cmd == 7:
                result = self.planner.takeoff(
                    (est.x, est.y, est.z), est.yaw, height, target_yaw, duration, t
                )
            else:
                result = self.planner.land(height, target_yaw, duration, t)
        elif cmd == 3:
            self.planner.stop()
        elif cmd in (12, 4):  # GO_TO_2 / GO_TO
            if cmd == 12:
                _, _mask, rel, linear, x, y, z, yaw, duration = struct.unpack_from(
                    "<BBBBfffff", data
                )
            else:
                _, _mask, rel, x, y, z, yaw, duration = struct.unpack_from("<BBBfffff", data)
                linear = 0
            if not all(math.isfinite(v) for v in (x, y, z, yaw, duration)) or duration <= 0:
                return False
            result = self.planner.go_to((x, y, z), yaw, duration, t, bool(rel), bool(linear))
        elif cmd == 0:
            pass  # SET_GROUP_MASK: deprecated, accepted
        else:
            result = 8  # ENOEXEC: trajectories and spirals are not emulated (yet)
        self._reply(PORT_HL, 0, bytes([cmd, 0, 0, result]))
        return True

    def _on_supervisor(self, ch: int, data: bytes) -> bool:
        if not data:
            return False
        cmd = data[0]
        if ch == 0:
            if cmd == 0x0C and len(data) == 1:
                self._reply(PORT_SUPERVISOR, 0, struct.pack("<BH", 0x8C, self.supervisor_bits()))
                return True
            if 0x01 <= cmd <= 0x0B:
                bit = (self.supervisor_bits() >> (cmd - 1)) & 1
                self._reply(PORT_SUPERVISOR, 0, bytes([cmd | 0x80, bit]))
                return True
            return False
        if ch == 1:
            if cmd == 0x01 and len(data) >= 2:
                ok = self.supervisor.state != sv.LOCKED
                self._reply(PORT_SUPERVISOR, 1, bytes([0x81, int(ok), int(ok)]))
            elif cmd == 0x02:
                ok = self.supervisor.crash_recovery()
                self._reply(PORT_SUPERVISOR, 1, bytes([0x82, int(ok), int(ok)]))
            elif cmd == 0x03 and len(data) == 1:
                self._emergency_stop("emergency stop request")
            elif cmd == 0x04 and len(data) == 1:
                self.supervisor.feed_estop_watchdog(self.now_ms)
            else:
                return False
            return True
        return False

    def _on_localization(self, ch: int, data: bytes) -> bool:
        if ch == 1 and len(data) == 1:
            if data[0] == 0x03:
                self._emergency_stop("emergency stop request (legacy)")
                return True
            if data[0] == 0x04:
                self.supervisor.feed_estop_watchdog(self.now_ms)
                return True
        return False  # external position etc. is not used by this fake: ignored

    _handlers: ClassVar[dict[int, Callable[[SimVehicle, int, bytes], bool]]] = {
        PORT_LINK: _on_link,
        PORT_PLATFORM: _on_platform,
        PORT_MEM: _on_mem,
        PORT_LOG: _on_log,
        PORT_PARAM: _on_param,
        PORT_COMMANDER: _on_commander,
        PORT_GENERIC: _on_generic,
        PORT_HL: _on_hl,
        PORT_SUPERVISOR: _on_supervisor,
        PORT_LOCALIZATION: _on_localization,
    }

    def _emergency_stop(self, reason: str) -> None:
        """Motors off from the next physics step and locked until reboot."""
        self.supervisor.emergency_stop(reason)
        self._motors_off()
        self.planner.stop()

    # -- link: vehicle -> host -----------------------------------------------------------
    def _reply(self, port: int, ch: int, data: bytes) -> None:
        """Request/reply traffic: reliable (link-layer retries), immediate."""
        dl = self.downlink
        if dl is None or self._blacked_out():
            return
        self.counters.down_packets += 1
        dl.put(header(port, ch), data)

    def _stream(self, port: int, ch: int, data: bytes) -> None:
        """Stream traffic: subject to downlink loss and latency."""
        dl = self.downlink
        if dl is None:
            return
        self.counters.down_packets += 1
        self._stats_window[2] += 1
        if self._blacked_out() or (
            self.faults.downlink_loss
            and self._link_draw(2, header(port, ch), data) < self.faults.downlink_loss
        ):
            self.counters.down_lost += 1
            self._stats_window[3] += 1
            return
        delay = self._delay_ms(3, header(port, ch), data)
        if delay:
            hdr = header(port, ch)
            release = max(self.now_ms + delay, self._down_last_release.get(hdr, 0))
            self._down_last_release[hdr] = release
            self._seq += 1
            heapq.heappush(self._down_delayed, (release, self._seq, hdr, data))
            return
        dl.put(header(port, ch), data)

    def console_print(self, text: str) -> None:
        """Print on the Crazyflie's console (CRTP port 0, in 30-byte packets, as the firmware's
        consolePrintf does): for scenarios and tests."""
        with self._lock:
            self._console(text)

    def _console(self, text: str) -> None:
        raw = text.encode()
        for i in range(0, len(raw), 30):
            self._stream(PORT_CONSOLE, 0, raw[i : i + 30])

    # -- time ----------------------------------------------------------------------------
    def advance(self, seconds: float, sync: bool = True) -> None:
        """Lockstep: run the vehicle for ``seconds`` of simulated time.

        With ``sync`` the call returns only once the host has consumed every packet the
        vehicle sent (its callbacks have run), which makes closed loops deterministic.
        """
        if self._running:
            raise RuntimeError("advance() is for lockstep vehicles; this one runs in real time")
        with self._lock:
            self._frac_ms += seconds * 1000.0
            n = int(self._frac_ms + 1e-9)
            self._frac_ms -= n
            self._run_ticks(n)
            dl = self.downlink
        if sync and dl is not None and not dl.wait_drained(LOCKSTEP_DRAIN_TIMEOUT_S):
            raise TimeoutError(
                f"lockstep: the host did not drain the downlink within {LOCKSTEP_DRAIN_TIMEOUT_S} s"
                " (a callback blocked?); the run would no longer be deterministic"
            )

    def run_until(self, t_s: float, sync: bool = True) -> None:
        self.advance(max(0.0, t_s - self.now_s), sync)

    def start_realtime(self) -> None:
        """Run ticks on a thread, paced to wall time × ``speed``."""
        with self._lock:
            if self._running or self.config.lockstep:
                return
            self._running = True
            self._runner = threading.Thread(
                target=self._realtime_loop, name=f"sim-{self.vehicle_id}", daemon=True
            )
            self._runner.start()

    def stop_realtime(self) -> None:
        with self._lock:
            self._running = False
            runner = self._runner
            self._runner = None
        if runner is not None and runner is not threading.current_thread():
            runner.join(timeout=2.0)

    def _realtime_loop(self) -> None:
        speed = self.config.speed
        t0 = time.perf_counter()
        sim0 = self.now_ms
        while self._running:
            if self.now_ms < sim0:  # rebooted: the clock started again from zero
                t0, sim0 = time.perf_counter(), self.now_ms
            target = sim0 + int((time.perf_counter() - t0) * 1000.0 * speed)
            behind = target - self.now_ms
            if behind > 100:  # could not keep up: re-anchor, count it, never burst
                self.realtime_overruns += 1
                t0 = time.perf_counter()
                sim0 = self.now_ms
                behind = 10
            if behind > 0:
                with self._lock:
                    self._run_ticks(behind)
            time.sleep(0.001)

    # -- the 1 kHz stabilizer tick -------------------------------------------------------
    def _motors_off(self) -> None:
        """Motors stop from the next physics step on (e-stop, lock, crash)."""
        m = self._mot
        m[il.MOT_ALLOWED] = 0.0
        m[il.MOT_CMD : il.MOT_CMD + 4] = 0.0
        m[il.MOT_FORCE : il.MOT_FORCE + 4] = 0.0

    def _run_ticks(self, n: int) -> None:
        """Run ``n`` 1 kHz ticks. Runs of ticks with nothing for Python to do go to the
        compiled inner loop in one call; events (100 Hz firmware loop, rangers, log data,
        delayed link packets) run here at their exact tick."""
        end = self.now_ms + n
        ph = self.physics
        while self.now_ms < end:
            t = self.now_ms + 1
            up = self._up_delayed
            if t % 10 == 0 or t % 25 == 0 or (up and up[0][0] <= t):
                self._events_before_physics(t)
            # the last tick u of this run: no event before physics in (t, u], none after in [t, u)
            u = min(end, t + 9 - t % 10, t + 24 - t % 25)
            if up:
                u = min(u, max(up[0][0] - 1, t))
            u = min(u, max(int(min(self.log.next_due_ms, 1e15)), t))
            down = self._down_delayed
            if down:
                u = min(u, max(down[0][0], t))
            if self.onboard is not None:
                # the paper's laws run here in Python at every even tick, before its physics
                if t % 2 == 0:
                    self._onboard_attitude()
                    u = min(u, t + 1)
                else:
                    u = t
            count = u - t + 1
            if self._noise_at[0] + il.NOISE_PER_TICK * count > len(self._noise):
                self._noise = self._noise_rng.standard_normal(NOISE_BLOCK)
                self._noise_at[0] = 0
            g = ph.gust
            il.run_ticks(
                count, t, ph.s, ph.p, ph.contacts, ph.anchors, g[0], g[1], g[2],
                self.controller.ctl, self.controller.gains, self._sp, self._att, self._imu,
                self._noise, self._noise_at, self._mot,
            )
            self.now_ms = u
            if u >= self.log.next_due_ms:
                for payload in self.log.due(u):
                    self._stream(PORT_LOG, 2, payload)
            if down and down[0][0] <= u and self.downlink is not None:
                dl = self.downlink
                while down and down[0][0] <= u:
                    _, _, hdr, data = heapq.heappop(down)
                    dl.put(hdr, data)

    def _onboard_attitude(self) -> None:
        if not self.supervisor.motors_allowed or self.onboard is None:
            return
        ctl = self.controller
        sp = self._active_setpoint
        cmds, forces = self.onboard.motor_forces(
            sp, (ctl.roll_des, ctl.pitch_des), ctl.actuator_thrust,
            self.estimator.attitude_rad(), self.gyro_dps, float(self._mot[il.MOT_F_AVAIL]),
            self._scales_set,
        )
        m = self._mot
        m[il.MOT_CMD : il.MOT_CMD + 4] = cmds
        m[il.MOT_FORCE : il.MOT_FORCE + 4] = forces
        ctl.ctl[il.CTL_OUT_THRUST] = sp.thrust if sp.mode_z == DISABLE else ctl.actuator_thrust

    def _events_before_physics(self, t: int) -> None:
        self.now_ms = t
        up = self._up_delayed
        while up and up[0][0] <= t:
            _, _, port, ch, data = heapq.heappop(up)
            self._dispatch(port, ch, data)
        if t % 10 == 0:
            self._loop_100hz(t)
            if t % 100 == 0:
                self._loop_10hz()
        if t % 25 == 0:
            self._measure_zrange()

    def _loop_100hz(self, t: int) -> None:
        ph = self.physics
        imu = self._imu
        sums = imu[il.IMU_GYRO_SUM : il.IMU_N + 1].tolist()
        k = 1.0 / (sums[6] or 1.0)
        gyro_mean = (sums[0] * k, sums[1] * k, sums[2] * k)
        acc_mean = (sums[3] * k, sums[4] * k, sums[5] * k)
        imu[il.IMU_GYRO_SUM : il.IMU_N + 1] = 0.0
        est = self.estimator
        est.predict(gyro_mean, acc_mean, 0.01)
        # flow deck
        st = ph.s[0:17].tolist()
        R = ph.rotation()
        height, wall_hit = down_ray_hits_m(st[0], st[1], st[2], R, self.scene.wall_x_m)
        vx, vy, vz = st[3], st[4], st[5]
        v_body = (
            R[0] * vx + R[3] * vy + R[6] * vz,
            R[1] * vx + R[4] * vy + R[7] * vz,
            R[2] * vx + R[5] * vy + R[8] * vz,
        )
        flow = self.flow_sensor.measure(
            v_body,
            (st[10], st[11], st[12]),
            height,
            R,
            0.01,
            self._rng_sensors,
            self.faults.flow_dropout or self.flow_disabled,
            wall_hit,
        )
        self.flow = flow
        if flow[3] == 0xB0:
            if abs(flow[0]) >= 100 or abs(flow[1]) >= 100:
                self.flow_outliers += 1
            else:
                est.update_flow(flow[0], flow[1], 0.01, gyro_mean)
        self.est = est.output()
        self._attitude_estimate_to_inner_loop()
        # battery and thrust limit
        f = self.faults
        bat = self.battery
        bat.step(st[13] + st[14] + st[15] + st[16], 0.01, f.battery_sag_v)
        v = bat.vbat_v
        a0, a1, a2, a3 = self.profile.motor_cubic
        f_avail = max(0.0, a0 + a1 * v + a2 * v * v + a3 * v * v * v) if v >= 2.0 else 0.0
        f_avail *= self.profile.thrust_scale
        self._mot[il.MOT_F_AVAIL] = f_avail
        self.pm_state = bat.pm_state(self._p_low.value, self._p_critical.value, t / 1000.0)
        scales = f.motor_scales()
        if scales != self._scales_set:
            self._mot[il.MOT_SCALE : il.MOT_SCALE + 4] = scales
            self._scales_set = scales
        ph.update_gusts(0.01)
        # commander: the high-level planner feeds setpoints unless the host has priority
        if self.priority <= PRIORITY_HIGHLEVEL:
            goal = self.planner.evaluate(t / 1000.0)
            if goal is None:
                sp = self._hl_null
                sp.timestamp_ms = t
            else:
                pos, vel, acc = goal
                sp = self._hl_goal
                sp.x, sp.y, sp.z, sp.yaw_deg = pos[0], pos[1], pos[2], pos[3] * DEG
                sp.vx, sp.vy, sp.vz = vel[0], vel[1], vel[2]
                sp.ax, sp.ay, sp.az = acc[0], acc[1], acc[2]
                sp.timestamp_ms = t
            self.priority = PRIORITY_HIGHLEVEL
            if goal is not None or sp is not self._active_setpoint:
                self.active_setpoint = sp  # the goal's yaw moves: refresh the inner loop's copy
        sp = self.active_setpoint
        age = t - sp.timestamp_ms
        acc = acc_mean
        sup = self.supervisor
        sup.update(
            t,
            age,
            max(self._mot[il.MOT_CMD : il.MOT_CMD + 4].tolist()),
            acc[2],
            math.sqrt(acc[0] * acc[0] + acc[1] * acc[1] + acc[2] * acc[2]),
        )
        if sup.state != self._sup_state_seen:
            self._on_supervisor_change(self._sup_state_seen, sup.state)
            self._sup_state_seen = sup.state
        if self.priority == PRIORITY_CRTP and age > sv.WDT_SHUTDOWN_MS:
            self.priority = PRIORITY_DISABLE
            self.rpyt.thrust_locked = True
        if sup.level_out:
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
            self.active_setpoint = sp
        self._mot[il.MOT_ALLOWED] = 1.0 if sup.motors_allowed else 0.0
        if sup.motors_allowed:
            e = self.est
            self.controller.position_update(sp, (e.x, e.y, e.z), (e.vx, e.vy, e.vz), e.yaw * DEG)

    def _on_supervisor_change(self, old: str, new: str) -> None:
        if new == sv.LOCKED:
            self._motors_off()
            self.planner.stop()
            self.priority = PRIORITY_DISABLE
            self.rpyt.thrust_locked = True
            self._console(f"SUP: locked: {self.supervisor.lock_reason}\n")
        elif new == sv.CRASHED:
            self._console("SUP: crashed (tumbled), motors stopped\n")
        elif new == sv.WARNING_LEVEL_OUT:
            self._console("SUP: no setpoint for 0.5 s, levelling out\n")
        elif new == sv.LANDED:
            self._console("SUP: landed\n")

    def _ranger_inputs(self) -> tuple:
        """What every VL53L1x ray-cast needs: position, attitude, wall, noise, dropout."""
        ph = self.physics
        x, y, z = ph.s[0:3].tolist()
        return (
            x, y, z, ph.rotation(), self.scene.wall_x_m, self._rng_sensors,
            self.faults.tof_dropout,
        )

    def _measure_zrange(self) -> None:
        z = self.zranger.measure(*self._ranger_inputs())
        self.zrange_mm = z
        if z < 5000:
            self.estimator.update_tof(z)

    def _loop_10hz(self) -> None:
        self.ranges_mm = list(self.multiranger.measure(*self._ranger_inputs()))
        w = self._stats_window
        up, up_lost, down, down_lost = w
        total = up + down
        quality = 100.0 if total == 0 else 100.0 * (1.0 - (up_lost + down_lost) / total)
        if self._blacked_out():
            quality = 0.0
        self.rssi_dbm = 40 + int(self._rng_side.random() * 4)
        self.pending_link_stats = {
            "link_quality": quality,
            "uplink_rssi": float(self.rssi_dbm),
            "uplink_rate": (up - up_lost) * 10.0,
            "downlink_rate": (down - down_lost) * 10.0,
        }
        self._stats_window = [0, 0, 0, 0]
