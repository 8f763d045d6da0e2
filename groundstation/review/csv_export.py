"""CSV export: one file per topic, flattened fields, for spreadsheets and scripts.

Columns: ``log_time_ns`` (host time, the recording's common axis), ``t_s`` (seconds from the
recording's start), then every field flattened with ``.`` (``stateEstimate.x``, as ``mcap
cat`` names them); the log blocks' ``t_cf_ms`` is the Crazyflie's own clock. Arrays become
``name[i]`` columns. Streamed: each chunk's rows are written as they are decoded, and a topic
whose columns grow later (a channel appearing) gets its header from a first pass over keys.
"""

from __future__ import annotations

import csv
import re
from pathlib import Path
from typing import Any

from groundstation.recording.reader import FlightLog
from groundstation.review.scan import iter_batches, start_time_ns


def flatten(value: Any, prefix: str = "", out: dict[str, Any] | None = None) -> dict[str, Any]:
    out = {} if out is None else out
    if isinstance(value, dict):
        for k, v in value.items():
            flatten(v, f"{prefix}.{k}" if prefix else str(k), out)
    elif isinstance(value, list):
        for i, v in enumerate(value):
            flatten(v, f"{prefix}[{i}]", out)
    else:
        out[prefix] = value
    return out


def file_name(topic: str) -> str:
    """``/cf/estimate`` → ``cf_estimate.csv``."""
    return re.sub(r"[^A-Za-z0-9_]+", "_", topic.strip("/")) + ".csv"


def csv_names(log: FlightLog) -> list[str]:
    """The file names :func:`export_csv` writes for ``log``: one per topic with messages."""
    return [file_name(t) for t, n in log.message_counts().items() if n]


def export_csv(log: FlightLog, out_dir: str | Path) -> list[Path]:
    """Write one CSV per topic with messages into ``out_dir`` (created; files there of the
    same names are replaced: the command line refuses them first without ``--force``);
    returns the files written."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    topics = [t for t, n in log.message_counts().items() if n]
    t0 = start_time_ns(log)
    keys: dict[str, dict[str, None]] = {t: {} for t in topics}
    for batch in iter_batches(log, topics):  # pass 1: the union of the columns
        k = keys[batch.topic]
        for d in batch.data:
            k.update(dict.fromkeys(flatten(d)))
    files: dict[str, tuple[Any, csv.writer]] = {}
    paths: list[Path] = []
    try:
        for topic in topics:
            path = out / file_name(topic)
            f = open(path, "w", newline="")  # noqa: SIM115 - closed below
            w = csv.writer(f)
            w.writerow(["log_time_ns", "t_s", *keys[topic]])
            files[topic] = (f, w)
            paths.append(path)
        for batch in iter_batches(log, topics):  # pass 2: the rows
            _, w = files[batch.topic]
            cols = list(keys[batch.topic])
            for t, d in zip(batch.times.tolist(), batch.data, strict=True):
                flat = flatten(d)
                w.writerow([t, f"{(t - t0) / 1e9:.6f}", *(_cell(flat.get(c)) for c in cols)])
    finally:
        for f, _ in files.values():
            f.close()
    return paths


def _cell(v: Any) -> Any:
    if v is None:
        return ""
    if isinstance(v, bool):
        return int(v)
    if isinstance(v, float):
        return repr(v)
    return v
