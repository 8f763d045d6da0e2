"""A lockstep flight through the real cflib stack: how fast can a closed loop run?

``sim://…?speed=lockstep``: the caller owns time. Each 10 ms step it sends one RPYT setpoint
(``commander.send_setpoint``; a simple altitude-hold PD loop on the received
``stateEstimate.z``/``vz`` around ``profile.hover_thrust_cmd``, climbing to 0.5 m) and then
calls ``vehicle.advance(0.01)``, which with ``sync=True`` returns only after cflib's receive
thread has delivered every log packet. Four 100 Hz log blocks of up to 26 bytes each run
during the flight. Printed: simulated seconds per wall second (median of the runs; target
≥ 20×), the CPU the fake's ``advance`` costs per step (this thread's CPU time inside it), log
packets per block per simulated second (should be 100), and the same flight without
log blocks (altitude from the sim-only ``vehicle.est``, the same onboard estimate the log
would carry) as a comparison.

The machine is shared and noisy: figures are printed, never asserted.

    uv run python bench/lockstep_flight.py [--sim-s 30] [--runs 3]
"""

from __future__ import annotations

import argparse
import logging
import statistics
import time
from dataclasses import dataclass, field

from cflib.crazyflie import Crazyflie
from cflib.crazyflie.log import LogConfig
from cflib.crazyflie.syncCrazyflie import SyncCrazyflie

import groundstation.sim
from groundstation.sim import registry

TARGET_RTF = 20.0
STEP_S = 0.01
Z_REF_M = 0.5
CLIMB_S = 2.0
KP_PER_M = 25000.0  # thrust units per metre of altitude error
KD_PER_MPS = 12000.0  # thrust units per m/s of climb rate

BLOCKS: dict[str, list[tuple[str, str]]] = {
    # 6 floats = 24 bytes
    "pose": [
        ("stateEstimate.x", "float"),
        ("stateEstimate.y", "float"),
        ("stateEstimate.z", "float"),
        ("stateEstimate.vx", "float"),
        ("stateEstimate.vy", "float"),
        ("stateEstimate.vz", "float"),
    ],
    # 6 floats + uint16 = 26 bytes
    "attitude": [
        ("stateEstimate.roll", "float"),
        ("stateEstimate.pitch", "float"),
        ("stateEstimate.yaw", "float"),
        ("acc.z", "float"),
        ("gyro.x", "float"),
        ("gyro.y", "float"),
        ("range.zrange", "uint16_t"),
    ],
    # 6 uint16 + 2 int16 + 2 floats + uint16 = 26 bytes
    "rangers": [
        ("range.front", "uint16_t"),
        ("range.back", "uint16_t"),
        ("range.up", "uint16_t"),
        ("range.left", "uint16_t"),
        ("range.right", "uint16_t"),
        ("range.zrange", "uint16_t"),
        ("motion.deltaX", "int16_t"),
        ("motion.deltaY", "int16_t"),
        ("pm.vbat", "float"),
        ("acc.x", "float"),
        ("motion.shutter", "uint16_t"),
    ],
    # 6 floats + uint16 = 26 bytes
    "misc": [
        ("stateEstimate.qx", "float"),
        ("stateEstimate.qy", "float"),
        ("stateEstimate.qz", "float"),
        ("stateEstimate.qw", "float"),
        ("stabilizer.thrust", "float"),
        ("gyro.z", "float"),
        ("supervisor.info", "uint16_t"),
    ],
}


@dataclass
class FlightResult:
    sim_s: float
    wall_s: float
    cpu_s: float
    connect_s: float
    packets: dict[str, int] = field(default_factory=dict)
    gaps: dict[str, int] = field(default_factory=dict)
    advance_cpu_s: float = 0.0
    """CPU time of this thread inside ``vehicle.advance``: the fake's ticks (physics,
    firmware, sensors, log packing, link) and the hand-over wait's own overhead."""
    final_z_m: float = float("nan")
    z_rms_err_m: float = float("nan")
    downlink_overflow: int = 0

    @property
    def rtf(self) -> float:
        return self.sim_s / self.wall_s


def fly(tag: str, sim_s: float, with_logs: bool) -> FlightResult:
    uri = f"sim://lockstep-{tag}?speed=lockstep&seed=1"
    latest = {"z": 0.0, "vz": 0.0}
    packets = dict.fromkeys(BLOCKS, 0) if with_logs else {}
    gaps = dict.fromkeys(BLOCKS, 0) if with_logs else {}
    last_ts: dict[str, int] = {}

    def make_cb(name: str):
        def cb(timestamp: int, data: dict[str, float], _conf: LogConfig) -> None:
            packets[name] += 1
            prev = last_ts.get(name)
            if prev is not None and timestamp - prev != 10:
                gaps[name] += 1
            last_ts[name] = timestamp
            if name == "pose":
                latest["z"] = data["stateEstimate.z"]
                latest["vz"] = data["stateEstimate.vz"]

        return cb

    t_connect = time.perf_counter()
    cf = Crazyflie(rw_cache=None)
    try:
        with SyncCrazyflie(uri, cf=cf) as scf:
            v = groundstation.sim.get_vehicle(uri)
            configs = []
            if with_logs:
                for name, variables in BLOCKS.items():
                    lc = LogConfig(name=name, period_in_ms=10)
                    for var, typ in variables:
                        lc.add_variable(var, typ)
                    scf.cf.log.add_config(lc)
                    lc.data_received_cb.add_callback(make_cb(name))
                    lc.start()
                    configs.append(lc)
            connect_s = time.perf_counter() - t_connect
            commander = scf.cf.commander
            hover = v.profile.hover_thrust_cmd
            commander.send_setpoint(0.0, 0.0, 0.0, 0)  # unlock the thrust lock
            v.advance(STEP_S)
            # the first advance lets the log blocks start; measure from a clean slate
            for name in packets:
                packets[name] = 0
            steps = round(sim_s / STEP_S)
            err2 = 0.0
            n_err = 0
            advance_cpu = 0.0
            thread_time = time.thread_time
            w0, c0 = time.perf_counter(), time.process_time()
            for k in range(steps):
                t = k * STEP_S
                if with_logs:
                    z, vz = latest["z"], latest["vz"]
                else:
                    e = v.est
                    z, vz = e.z, e.vz
                z_ref = Z_REF_M * min(1.0, t / CLIMB_S)
                thrust = hover + KP_PER_M * (z_ref - z) - KD_PER_MPS * vz
                thrust = int(min(60000.0, max(10001.0, thrust)))
                commander.send_setpoint(0.0, 0.0, 0.0, thrust)
                c_adv = thread_time()
                v.advance(STEP_S)
                advance_cpu += thread_time() - c_adv
                if t >= CLIMB_S + 3.0:
                    err2 += (Z_REF_M - z) ** 2
                    n_err += 1
            wall, cpu = time.perf_counter() - w0, time.process_time() - c0
            counted = dict(packets)
            commander.send_setpoint(0.0, 0.0, 0.0, 0)
            v.advance(STEP_S)
            for lc in configs:
                lc.stop()
            dl = v.downlink
            result = FlightResult(
                sim_s=steps * STEP_S,
                wall_s=wall,
                cpu_s=cpu,
                advance_cpu_s=advance_cpu,
                connect_s=connect_s,
                packets=counted,
                gaps=dict(gaps),
                final_z_m=v.truth().z_m,
                z_rms_err_m=(err2 / n_err) ** 0.5 if n_err else float("nan"),
                downlink_overflow=dl.dropped_overflow if dl is not None else 0,
            )
    finally:
        registry.remove(uri)
    return result


def summarize(label: str, runs: list[FlightResult]) -> float:
    rtfs = [r.rtf for r in runs]
    med = statistics.median(rtfs)
    cpu_rtf = statistics.median(r.sim_s / r.cpu_s for r in runs)
    print(
        f"  {label:<22} RTF median {med:6.1f}x  (runs: {', '.join(f'{x:.1f}' for x in rtfs)}; "
        f"cpu-time RTF {cpu_rtf:.1f}x; target >= {TARGET_RTF:.0f}x)"
    )
    last = runs[-1]
    step_us = statistics.median(r.wall_s for r in runs) / (last.sim_s / STEP_S) * 1e6
    connect_ms = statistics.median(r.connect_s for r in runs) * 1000
    fake_us = statistics.median(r.advance_cpu_s for r in runs) / (last.sim_s / STEP_S) * 1e6
    print(
        f"  {'':<22} per 10 ms step {step_us:7.0f} us (the fake's CPU in advance() "
        f"{fake_us:.0f} us)  connect {connect_ms:.0f} ms  "
        f"final truth z {last.final_z_m:.3f} m, z rms error {last.z_rms_err_m * 1000:.1f} mm"
    )
    return med


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sim-s", type=float, default=30.0, help="simulated seconds per flight")
    ap.add_argument("--runs", type=int, default=3)
    args = ap.parse_args(argv)
    groundstation.sim.register()
    logging.getLogger("cflib.crazyflie.toccache").setLevel(logging.ERROR)  # no cache on purpose

    print(
        f"== lockstep_flight: cflib over sim:// lockstep, 100 Hz RPYT altitude hold, "
        f"{args.sim_s:g} s simulated, {args.runs} runs each =="
    )
    with_logs: list[FlightResult] = []
    without: list[FlightResult] = []
    for i in range(max(1, args.runs)):  # interleaved, so a noisy neighbour hits both alike
        with_logs.append(fly(f"logs{i}", args.sim_s, True))
        without.append(fly(f"nolog{i}", args.sim_s, False))

    med_logs = summarize(f"{len(BLOCKS)} log blocks @100 Hz", with_logs)
    last = with_logs[-1]
    for name, n in last.packets.items():
        size = sum(4 if t == "float" else 2 for _, t in BLOCKS[name])
        print(
            f"  {'':<22} block {name:<9} ({size:2d} B): {n / last.sim_s:6.1f} packets/sim-s "
            f"({n} in {last.sim_s:g} s, {last.gaps[name]} timestamp gaps)"
        )
    print(f"  {'':<22} downlink overflow drops: {last.downlink_overflow}")
    med_none = summarize("no log blocks", without)
    print(f"  ratio with logs / without: {med_logs / med_none:.1%} of the speed")


if __name__ == "__main__":
    main()
