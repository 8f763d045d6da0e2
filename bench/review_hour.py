"""Benchmark: summary + metrics of a one-hour recording at full telemetry rate (issue 8).

The recording is written by the real ``Recorder`` with synthetic messages on the real topics
at the session's rates: 100 Hz /reference, /controller/state (4 channels with weights),
/cf/setpoint, /cf/pose, /tf, /loop/timing, /sim/truth, /sim/truth_pose; the three packed log
blocks (two at 100 Hz, one at 10 Hz); /link/quality 1 Hz; a mission event every 30 s.
Then ``review()`` (summary and metrics in one streaming pass) is timed, with peak memory by
tracemalloc (Python allocations) and ru_maxrss (the process).

    uv run python bench/review_hour.py [--seconds 3600] [--keep FILE]
"""

from __future__ import annotations

import argparse
import math
import resource
import tempfile
import time
import tracemalloc
from pathlib import Path

from groundstation.recording.recorder import Recorder
from groundstation.recording.timebase import stamp

RATE_HZ = 100


def _pose(t: int, x: float, y: float, z: float) -> dict:
    return {"timestamp": stamp(t), "frame_id": "world",
            "pose": {"position": {"x": x, "y": y, "z": z},
                     "orientation": {"x": 0.0, "y": 0.01, "z": 0.0, "w": 0.99995}}}


def generate(out_dir: Path, seconds: int) -> Path:
    rec = Recorder(out_dir, "bench_hour", queue_size=200_000,
                   flight_info={"uri": "sim://bench?profile=paper", "controller": "chnn"})
    rec.add_log_block("p10_0", [(f"stateEstimate.{k}", "float") for k in
                                ("x", "y", "z", "vx", "vy", "vz", "roll", "pitch", "yaw")]
                      + [(f"gyro.{k}", "float") for k in "xyz"])
    rec.add_log_block("p10_1", [("acc.x", "float"), ("acc.y", "float"), ("acc.z", "float"),
                                ("motion.deltaX", "int16_t"), ("motion.deltaY", "int16_t"),
                                ("motion.squal", "uint8_t"), ("range.zrange", "uint16_t")])
    rec.add_log_block("p100_0", [("range.front", "uint16_t"), ("pm.vbat", "float")])
    rec.start()
    t0 = rec.timebase.wall0_ns + 10_000_000
    period = 10_000_000
    phases = ("free", "perch")
    for i in range(seconds * RATE_HZ):
        t = t0 + i * period
        s = i / RATE_HZ
        phase = phases[(i // 3000) % 2]
        x, y, z = 0.5 + 0.1 * math.sin(s), 0.5, 1.5 + 0.01 * math.cos(s)
        if i % 3000 == 0:
            rec.record("/mission/event", {"step_index": i // 3000, "step_name": f"{i // 3000}:s",
                                          "event": "start", "detail": phase, "phase": phase}, t)
        rec.record("/reference", {"phase": phase, "theta_d_rad": 1.0 if phase == "perch" else 0.0,
                                  "r": {"x": 0.5, "y": 0.5, "z": 1.5, "yaw": 0.0},
                                  "r_dot": {"x": 0.0, "y": 0.0, "z": 0.0},
                                  "r_ddot": {"x": 0.0, "y": 0.0, "z": 0.0},
                                  "step": f"{i // 3000}:s", "activity": "hold",
                                  "theta_dot_rad": 0.0}, t)
        rec.record("/controller/state", {"controller": "chnn", "channels": {
            c: {"e": 0.01, "e_dot": 0.0, "E": 0.01, "f_hat": 0.1, "w_norm": 0.5 + 1e-6 * i,
                "weights": [0.1] * 7, "u": 0.2, "saturated": i % 97 == 0, "frozen": False}
            for c in ("x", "y", "z", "theta")}, "u1_n": 0.4, "phi_d_rad": 0.0,
            "theta_d_rad": 0.0}, t)
        rec.record("/cf/setpoint", {"kind": "rpyt", "roll_deg": 0.1, "pitch_deg": 0.2,
                                    "yawrate_dps": 0.0, "thrust": 36000, "source": "chnn"}, t)
        rec.record("/cf/pose", _pose(t, x, y, z), t)
        rec.record("/tf", {"timestamp": stamp(t), "parent_frame_id": "world",
                           "child_frame_id": "cf", "translation": {"x": x, "y": y, "z": z},
                           "rotation": {"x": 0.0, "y": 0.01, "z": 0.0, "w": 0.99995}}, t)
        rec.record("/sim/truth", {"x_m": x + 0.01, "y_m": y, "z_m": z, "vx_mps": 0.0,
                                  "vy_mps": 0.0, "vz_mps": 0.0, "roll_rad": 0.0,
                                  "pitch_rad": 0.02, "yaw_rad": 0.0, "wall_normal_n": 0.0,
                                  "wall_friction_n": 0.0, "wall_contact": False,
                                  "wall_sliding": False, "on_floor": False,
                                  "motor_thrust_n": [0.1] * 4}, t)
        rec.record("/sim/truth_pose", _pose(t, x + 0.01, y, z), t)
        rec.record("/loop/timing", {"tick": i, "lateness_ms": 0.05, "compute_ms": 0.3,
                                    "send_ms": 0.1, "telemetry_age_ms": 2.0, "overrun": False,
                                    "overruns": 0}, t)
        cf_ms = 10 * i
        rec.record_log_block("p10_0", cf_ms, {f"stateEstimate.{k}": 0.1 for k in
                                              ("x", "y", "z", "vx", "vy", "vz", "roll", "pitch",
                                               "yaw")} | {"gyro.x": 0.0, "gyro.y": 0.0,
                                                          "gyro.z": 0.0}, t + 2_000_000)
        rec.record_log_block("p10_1", cf_ms, {"acc.x": 0.0, "acc.y": 0.0, "acc.z": 1.0,
                                              "motion.deltaX": 1, "motion.deltaY": 2,
                                              "motion.squal": 80, "range.zrange": 1500},
                             t + 2_000_000)
        if i % 10 == 0:
            rec.record_log_block("p100_0", cf_ms, {"range.front": 400, "pm.vbat": 3.9},
                                 t + 3_000_000)
        if i % 100 == 0:
            rec.record("/link/quality", {"link_quality_pct": 100.0, "uplink_rssi": 40.0,
                                         "uplink_rate_pps": 200.0, "downlink_rate_pps": 210.0,
                                         "latency_ms": 0.6, "connected": True}, t)
            while len(rec._queue) > 100_000:
                time.sleep(0.01)
    path = rec.close("completed", timeout_s=600)
    assert path is not None and rec.stats.dropped == 0, rec.stats
    return path


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seconds", type=int, default=3600)
    ap.add_argument("--keep", type=Path)
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as d:
        t = time.perf_counter()
        path = generate(Path(d), args.seconds)
        gen_s = time.perf_counter() - t
        from groundstation.review import open_recording
        from groundstation.review.summary import review

        rss0 = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
        t = time.perf_counter()
        with open_recording(path) as log:  # timed without tracemalloc (it slows allocation)
            messages = sum(log.message_counts().values())
            summary, metrics = review(log)
        wall = time.perf_counter() - t
        rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
        tracemalloc.start()  # a second pass for the Python-level peak
        with open_recording(path) as log:
            review(log)
        _cur, peak = tracemalloc.get_traced_memory()
        tracemalloc.stop()
        size = path.stat().st_size / 1e6
        print(f"recording: {args.seconds} s, {messages} messages, {size:.0f} MB "
              f"(generated in {gen_s:.0f} s)")
        print(f"summary + metrics: {wall:.2f} s wall (target ≤ 10 s)")
        print(f"peak memory: tracemalloc {peak / 1e6:.0f} MB; process max RSS {rss:.0f} MB "
              f"(before the review {rss0:.0f} MB) (target ≤ 300 MB)")
        print(f"check: {summary['loop']['ticks']} ticks, free z rmse "
              f"{metrics['tracking']['by_phase']['free']['z']['rmse']}")
        if args.keep:
            import shutil

            shutil.copy(path, args.keep)


if __name__ == "__main__":
    main()
