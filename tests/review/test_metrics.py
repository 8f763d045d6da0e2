"""The metrics against values computed here, independently, from the raw messages."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from groundstation.review import open_recording
from groundstation.review.metrics import compute


def _pitch(q: dict) -> float:
    return math.asin(max(-1.0, min(1.0, 2 * (q["w"] * q["y"] - q["z"] * q["x"]))))


def _independent(log) -> dict:
    pose = {s.log_time_ns: s.data["pose"] for s in log.messages("/cf/pose")}
    err: dict[tuple[str, str], list[float]] = {}
    for s in log.messages("/reference"):
        p = pose.get(s.log_time_ns)
        if p is None:
            continue
        ph = s.data["phase"]
        for ax in "xyz":
            err.setdefault((ph, ax), []).append(s.data["r"][ax] - p["position"][ax])
        if ph == "perch":
            err.setdefault((ph, "pitch"), []).append(s.data["theta_d_rad"]
                                                     - _pitch(p["orientation"]))
    return err


@pytest.mark.parametrize("case", ["case1_log", "case2_log"])
def test_tracking_matches_the_raw_messages(case, request):
    path = request.getfixturevalue(case)
    with open_recording(path) as log:
        m = compute(log)
        err = _independent(log)
    for (phase, ax), e in err.items():
        got = m["tracking"]["by_phase"][phase][ax]
        a = np.asarray(e)
        assert got["n"] == len(a)
        assert got["rmse"] == pytest.approx(math.sqrt(np.mean(a * a)), abs=1e-4)
        assert got["max"] == pytest.approx(np.max(np.abs(a)), abs=1e-4)


def test_perch_controller_and_truth_match_the_raw_messages(case1_log):
    with open_recording(case1_log) as log:
        m = compute(log)
        t0 = log.summary.statistics.message_start_time
        ev = [(round((s.log_time_ns - t0) / 1e9, 6), s.data)
              for s in log.messages("/mission/event")]
        ctl = list(log.messages("/controller/state"))
        truth = {s.log_time_ns: s.data for s in log.messages("/sim/truth")}
        pose = {s.log_time_ns: s.data["pose"] for s in log.messages("/cf/pose")}
    (perch,) = [p for p in m["perch"] if p["kind"] == "perch"]
    start = next(t for t, d in ev if d.get("event") == "start" and d.get("detail") == "perch")
    end = next(t for t, d in ev if d.get("event") == "complete" and d.get("step_name")
               == perch["step"])
    contact = next(t for t, d in ev if d.get("event") == "contact" and start <= t)
    perched = next(t for t, d in ev if d.get("event") == "perched")
    lost = [t for t, d in ev if d.get("event") == "contact_lost" and start <= t <= end]
    assert perch["time_to_contact_s"] == pytest.approx(contact - start, abs=1e-3)
    assert perch["contact_losses"] == len(lost)
    assert perch["hold_s"] == pytest.approx(min([end, *[x for x in lost if x > perched]])
                                            - perched, abs=1e-3)
    # controller: time saturated on z, each flag held until the next sample
    t = np.array([s.log_time_ns for s in ctl]) / 1e9
    sat = np.array([bool(s.data["channels"].get("z", {}).get("saturated")) for s in ctl])
    dt = np.append(np.diff(t), 0.0)
    assert m["controller"]["channels"]["z"]["saturated_s"] == pytest.approx(
        float(np.sum(dt[sat])), abs=2e-3)
    w = [s.data["channels"]["z"]["w_norm"] for s in ctl if "z" in s.data["channels"]]
    assert m["controller"]["channels"]["z"]["w_norm_max"] == pytest.approx(max(w), abs=1e-4)
    # estimate vs truth
    e = np.array([pose[k]["position"]["x"] - truth[k]["x_m"] for k in pose if k in truth])
    assert m["estimate_vs_truth"]["x"]["rmse"] == pytest.approx(
        math.sqrt(np.mean(e * e)), abs=1e-4)


def test_controller_figures_do_not_depend_on_where_the_chunks_split() -> None:
    """A phased controller's channels change mid-flight; the file's chunks (and so the
    review's batches) follow the recorder's wall-clock flushes. Any split gives the same."""
    from groundstation.review.metrics import ControllerAcc
    from groundstation.review.scan import Batch

    def rec(i: int) -> dict:
        chans = {"x": {"w_norm": 1.0, "saturated": False, "frozen": i % 2 == 0}}
        if 3 <= i < 8:  # the perch's θ channel, from the 4th sample to the 8th
            chans["theta"] = {"w_norm": 0.5, "saturated": i == 5, "frozen": True}
        return {"controller": "chnn", "channels": chans}

    records = [rec(i) for i in range(10)]
    times = np.arange(10, dtype=np.int64) * 10_000_000  # 10 ms apart

    def figures(cuts: list[int]) -> dict:
        acc = ControllerAcc()
        bounds = [0, *cuts, 10]
        for a, b in itertools.pairwise(bounds):
            acc.feed(Batch("/controller/state", times[a:b], records[a:b]))
        return acc.result()["channels"]

    whole = figures([])
    assert whole["theta"]["frozen_s"] == pytest.approx(0.05)
    assert whole["theta"]["saturated_s"] == pytest.approx(0.01)
    for cuts in ([2], [5], [1, 4, 9], [7]):
        assert figures(cuts) == whole, cuts
