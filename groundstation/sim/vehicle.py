"""One simulated Crazyflie 2.1: physics, sensors, onboard firmware and its CRTP services,
put together and clocked (docs/fake-crazyflie.md).

Time is an integer millisecond tick (the firmware's 1 kHz stabilizer tick) so that log
timestamps, rates and the watchdogs are exact and a seeded run repeats bit for bit. Stepping
is done either by the caller (lockstep: ``advance``) or by a real-time runner thread.

Request/reply traffic from the host is answered at once, inside ``host_packet``, so a
lockstep client can connect without anyone advancing the clock; everything that depends on
time (setpoints taking effect, log data, watchdogs) happens on ticks.

"""

from __future__ import annotations

import heapq
import logging
import math
import random
import threading
from dataclasses import replace

import numpy as np

from groundstation.sim import inner_loop as il
from groundstation.sim.config import SimConfig
from groundstation.sim.crtp import ports
from groundstation.sim.crtp.commander import FlightModes, RpytDecoder
from groundstation.sim.crtp.log_service import LogService
from groundstation.sim.crtp.param_service import ParamService
from groundstation.sim.crtp.ports import (
    PORT_COMMANDER,
    PORT_GENERIC,
    PORT_PARAM,
)
from groundstation.sim.crtp.toc import LogToc, ParamToc
from groundstation.sim.downlink import Downlink
from groundstation.sim.estimator import EstimatorOutput, OnboardEstimator
from groundstation.sim.firmware import loops
from groundstation.sim.firmware import planner as pl
from groundstation.sim.firmware import supervisor as sv
from groundstation.sim.firmware.controller import PidController
from groundstation.sim.firmware.paper_attitude import PaperAttitude
from groundstation.sim.firmware.setpoint import (
    ABS,
    PRIORITY_DISABLE,
    PRIORITY_HIGHLEVEL,
    Setpoint,
    null_setpoint,
)
from groundstation.sim.link_draws import LinkCounters, LinkDraws
from groundstation.sim.physics import RigidBodyPhysics, TruthState
from groundstation.sim.realtime import RealtimeRunner
from groundstation.sim.scene import FrictionProfile, Wind
from groundstation.sim.sensors import (
    Battery,
    FlowSensor,
    Imu,
    MultiRanger,
    ZRanger,
)
from groundstation.sim.sensors.gauss_stream import GaussStream
from groundstation.sim.toc_definitions import build_log_vars, build_params
from groundstation.sim.vehicle_downlink import DownlinkSender

_log = logging.getLogger(__name__)

DEG = 180.0 / math.pi
LOCKSTEP_DRAIN_TIMEOUT_S = 10.0
NOISE_BLOCK = 1 << 15
"""Standard normal samples drawn at a time for the IMU (numpy is fast in bulk)."""

class SimVehicle(DownlinkSender):
    """A simulated Crazyflie; thread-safe, all state changes under one lock.

    Size: it is the one object cflib's driver, the UDP server, the registry, the TOC bindings and
    the tests talk to, so it keeps more than the house's 25 methods (properties included):
    its sim-only public API (truth, placement, params, scene, faults, lockstep
    and real-time stepping), the link's two paths (reliable request/reply, lossy delayed
    streams) and the tick scheduler. The jobs themselves live elsewhere: the CRTP handlers
    in ``crtp.ports``, the firmware's loops in ``firmware.loops`` and ``param_hooks``, the
    link's fault draws and counters in ``link_draws``, the real-time pacing in ``realtime``,
    the 500 Hz / 1 kHz tick in ``inner_loop``.
    """

    TICK_S = 0.001

    def __init__(self, config: SimConfig | None = None, vehicle_id: str = "0") -> None:
        self.config = config or SimConfig()
        self.vehicle_id = vehicle_id
        self.faults = self.config.faults
        self.profile = self.config.profile
        self.scene = self.config.scene
        self._lock = threading.RLock()
        seed = self.config.seed
        self._rng_sensors = GaussStream(random.Random(seed * 7919 + 1))
        """Every sensor's noise, in one seeded sequence (``sensors.gauss_stream``)."""
        self._link = LinkDraws(seed, self.faults)
        """Link faults draw from (seed, direction, sim time, packet): ``link_draws``."""
        self._rng_side = random.Random(seed * 7919 + 4)
        self.modes = FlightModes()
        self.counters = LinkCounters()
        self.downlink: Downlink | None = None
        self._realtime = RealtimeRunner(f"sim-{vehicle_id}", self.config.speed,
                                        lambda: self.now_ms, self._run_ticks, self._lock)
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
        fw = self._fw = np.zeros(il.N_FW)  # the compiled tick's arrays, as slices of one
        self.physics = RigidBodyPhysics(self.profile, self.scene, self._rng_sensors,
                                        fw[il.FW_S : il.FW_P], fw[il.FW_P : il.FW_CTL])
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
        self.controller = PidController(fw[il.FW_CTL : il.FW_SP])
        self.controller.reset(math.degrees(cfg.start.yaw_rad))
        self.planner = pl.Planner()
        self.supervisor = sv.Supervisor()
        self.rpyt = RpytDecoder(self.modes)
        self.priority = PRIORITY_DISABLE
        self._sp = fw[il.FW_SP : il.FW_ATT]
        # the high-level commander's two setpoints, updated in place at 100 Hz
        self._hl_null = null_setpoint(0, PRIORITY_HIGHLEVEL)
        self._hl_goal = Setpoint(
            mode_x=ABS, mode_y=ABS, mode_z=ABS, mode_yaw=ABS, priority=PRIORITY_HIGHLEVEL
        )
        self.active_setpoint = null_setpoint(0, PRIORITY_DISABLE)
        self._att = fw[il.FW_ATT : il.FW_IMU]
        self._imu = fw[il.FW_IMU : il.FW_MOT]
        self._imu[il.IMU_ACC_BIAS : il.IMU_ACC_BIAS + 3] = self.imu.acc_bias_g
        self._imu[il.IMU_GYRO_BIAS : il.IMU_GYRO_BIAS + 3] = self.imu.gyro_bias_dps
        self._imu[il.IMU_ACC_STD] = self.imu.acc_noise_g
        self._imu[il.IMU_GYRO_STD] = self.imu.gyro_noise_dps
        self._imu[il.IMU_ACC + 2] = 1.0
        self._noise_rng = np.random.Generator(np.random.PCG64(self.config.seed * 7919 + 5))
        self._noise = self._noise_rng.standard_normal(NOISE_BLOCK)
        self._noise_at = np.zeros(1, dtype=np.int64)
        self._mot = fw[il.FW_MOT : il.N_FW]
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
            window = self._stats_window
            window[0] += 1
            now = self.now_ms
            f = self.faults
            if now / 1000.0 < f.blackout_until_s:  # _blacked_out()
                self.counters.up_lost += 1
                window[1] += 1
                return
            self._last_uplink_ms = now
            if (hdr & 0xF3) == 0xF3:
                return  # null packet
            port = (hdr >> 4) & 0x0F
            channel = hdr & 0x03
            data = bytes(data)
            if port == PORT_COMMANDER or (port == PORT_GENERIC and channel == 0):  # a stream
                if f.uplink_loss and self._link.draw(0, hdr, data, now) < f.uplink_loss:
                    self.counters.up_lost += 1
                    window[1] += 1
                    return
                delay = self._link.delay_ms(1, hdr, data, now) if f.latency_ms or f.jitter_ms else 0
                if delay:
                    self._seq += 1
                    heapq.heappush(self._up_delayed, (now + delay, self._seq, port, channel, data))
                    return
            ports.dispatch(self, port, channel, data)

    def _emergency_stop(self, reason: str) -> None:
        """Motors off from the next physics step and locked until reboot."""
        self.supervisor.emergency_stop(reason)
        self._motors_off()
        self.planner.stop()

    def console_print(self, text: str) -> None:
        """Print on the Crazyflie's console (CRTP port 0, in 30-byte packets, as the firmware's
        consolePrintf does): for scenarios and tests."""
        with self._lock:
            self._console(text)

    # -- time ----------------------------------------------------------------------------
    def advance(self, seconds: float, sync: bool = True) -> None:
        """Lockstep: run the vehicle for ``seconds`` of simulated time.

        With ``sync`` the call returns only once the host has consumed every packet the
        vehicle sent (its callbacks have run), which makes closed loops deterministic.
        """
        if self._realtime.running:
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
        """Run ticks on a thread, paced to wall time × ``speed`` (:mod:`.realtime`); a
        lockstep vehicle ignores it."""
        if not self.config.lockstep:
            self._realtime.start()

    def stop_realtime(self) -> None:
        self._realtime.stop()

    @property
    def realtime_overruns(self) -> int:
        """Times the real-time pace fell behind and re-anchored."""
        return self._realtime.overruns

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
        delayed link packets) run here at their exact tick.

        What no event replaces (the state arrays, the controller's gains, the delay heaps,
        the log service) is read once; only a reboot builds them anew, and a reboot comes
        from a param write, which is answered in ``host_packet``, never inside a run."""
        end = self.now_ms + n
        ph = self.physics
        log = self.log
        fw = self._fw
        contacts = ph.contacts
        gains = self.controller.gains
        noise_at = self._noise_at
        up = self._up_delayed
        down = self._down_delayed
        run = il.run_ticks_fw
        per_tick = il.NOISE_PER_TICK
        events = loops.events_before_physics
        t = self.now_ms + 1
        while t <= end:
            t10, t25 = t % 10, t % 25
            if t10 == 0 or t25 == 0 or (up and up[0][0] <= t):
                events(self, t)
            # the last tick u of this run: no event before physics in (t, u], none after in [t, u)
            u = min(end, t + 9 - t10, t + 24 - t25)
            if up:
                u = min(u, max(up[0][0] - 1, t))
            due = log.next_due_ms
            if due < u:
                u = max(int(due), t)
            if down:
                u = min(u, max(down[0][0], t))
            if self.onboard is not None:
                # the paper's laws run here in Python at every even tick, before its physics
                if t % 2 == 0:
                    loops.onboard_attitude(self)
                    u = min(u, t + 1)
                else:
                    u = t
            count = u - t + 1
            if noise_at.item(0) + per_tick * count > self._noise.size:
                self._noise = self._noise_rng.standard_normal(NOISE_BLOCK)
                noise_at[0] = 0
            g = ph.gust
            run(count, t, fw, contacts, ph.anchors, gains, g[0], g[1], g[2], self._noise, noise_at)
            self.now_ms = u
            if u >= log.next_due_ms:
                self._stream_log(log.due(u))
            if down and down[0][0] <= u and self.downlink is not None:
                dl = self.downlink
                while down and down[0][0] <= u:
                    _, _, hdr, data = heapq.heappop(down)
                    dl.put(hdr, data)
            t = u + 1
