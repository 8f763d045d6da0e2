"""The flight recorder: one thread owns the MCAP ``Writer``; producers never wait.

Producers (the control loop, cflib's telemetry callback, the UI, logging) call ``record()``,
which stamps the host time and puts the item on a bounded queue, or counts a drop when the
queue is full. The writer thread serialises, writes, flushes every second and after every
critical event, fsyncs every two seconds, and at the end finishes the file and renames it from
``.mcap.part`` to ``.mcap`` (docs/recording.md, the writer). If the disk fails (full, removed), the
recorder says so in ``stats.error``, counts every later message as dropped and keeps draining
the queue, so the flight itself never notices.

"""

from __future__ import annotations

import contextlib
import os
import threading
import time
import uuid
from collections import deque
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

from mcap.writer import CompressionType, IndexType

from groundstation import __version__
from groundstation.recording import naming
from groundstation.recording import topics as content
from groundstation.recording.durability import fsync_dir
from groundstation.recording.encoder import ChannelEncoder, RecorderStats
from groundstation.recording.fast_writer import FastWriter
from groundstation.recording.flight_metadata import flight_metadata
from groundstation.recording.log_handler import LOG_LEVELS
from groundstation.recording.schemas import SCHEMAS, TOPICS, BinarySchema, Schema
from groundstation.recording.timebase import TimeBase, stamp

CHUNK_SIZE = 1024 * 1024
FLUSH_PERIOD_S = 1.0
FSYNC_PERIOD_S = 2.0
STATS_PERIOD_S = 1.0
WRITER_WAKE_S = 0.01
DEFER_LIMIT = 40_000
"""Queue items a deferring recorder holds: a lockstep tick queues about four (its rows, the
loop timing, the log blocks) of about fifteen messages, held as queued (tuples and dicts of
floats, the controller's internals), so this is about 100 s of flight at 100 Hz. An
evaluation run (a perch flight is about 50 s) fits; a longer flight is written in bursts of
this many."""


RowsMessages = Callable[[tuple], list[tuple[str, Any]]]
"""Makes a tick's ``(topic, payload)`` pairs from its values (:meth:`Recorder.record_rows`)."""

_STOP = object()
_MESSAGE_KINDS = ("msg", "rows", "block", "encoded")
"""Queue items that carry messages (rows, a block and an encoded item several)."""


class Recorder:
    """Records one flight into ``<log_dir>/<UTC>_<mission>.mcap``.

    Size: a few over the house's 25 methods: the producers' face (records, batches, log
    blocks, log lines, console text, e-stops, metadata, attachments, the critical flush, the
    close) is one object any thread holds, and the writer thread's side is its private half."""

    def __init__(
        self,
        log_dir: str | Path,
        mission_name: str,
        *,
        flight_info: dict[str, str] | None = None,
        mission_text: str | None = None,
        queue_size: int = 100_000,
        timebase: TimeBase | None = None,
        flush_period_s: float = FLUSH_PERIOD_S,
        fsync_period_s: float = FSYNC_PERIOD_S,
        defer: bool = False,
        defer_limit: int = DEFER_LIMIT,
    ) -> None:
        """``defer``: hold the messages, JSON-encoded but not written (up to ``defer_limit``
        queue items, then write them all and hold again), until ``close(keep=…)`` says
        whether the recording is wanted; for runs that can be flown again (lockstep
        evaluations): a crash loses what is held, a critical event writes it and ends the
        deferral."""
        self.log_dir = Path(log_dir)
        self.mission_name = mission_name
        self.timebase = timebase or TimeBase()
        self.flight_id = uuid.uuid4().hex[:12]
        self._flight_info = dict(flight_info or {})
        self._mission_text = mission_text
        # a deque: append and popleft are atomic, and cost a twentieth of queue.Queue's
        self._queue: deque[Any] = deque()
        self._queue_size = queue_size
        self._flush_period_s = flush_period_s
        self._fsync_period_s = fsync_period_s
        self.stats = RecorderStats()
        self._topics: dict[str, str] = dict(TOPICS)  # topic -> schema name
        self._schemas: dict[str, Schema | BinarySchema] = dict(SCHEMAS)
        self._blocks: dict[str, tuple[str, ...]] = {}  # log block -> its content topics
        # log block -> how its samples split, and how many variables they carry
        self._routes: dict[str, tuple[content.Route, int]] = {}
        self._lock = threading.Lock()
        self._count_lock = threading.Lock()
        self._thread: threading.Thread | None = None
        self.part_path: Path | None = None
        self.final_path: Path | None = None
        self._closed = False
        self._end_reason = ""
        self._console_buffer = ""
        self._defer = defer
        self._defer_limit = defer_limit
        self._held: list[Any] = []
        self._keep = True

    @property
    def flight_info(self) -> dict[str, str]:
        """What the flight added to the ``flight`` metadata (URI, controller, seed …)."""
        return {str(k): str(v) for k, v in self._flight_info.items()}

    # -- producer side (any thread) -------------------------------------------------------
    def start(self) -> Path:
        """Open the .part file, write the setup records, start the writer thread."""
        self.log_dir.mkdir(parents=True, exist_ok=True)
        stem = naming.flight_stem(self.mission_name, self.timebase.wall0_ns)
        self.part_path = naming.unique_part_path(self.log_dir, stem)
        self._file = open(self.part_path, "wb")  # noqa: SIM115 - owned by the writer thread
        self._writer = FastWriter(
            self._file,
            chunk_size=CHUNK_SIZE,
            compression=CompressionType.ZSTD,
            index_types=IndexType.ALL,
            use_statistics=True,
            repeat_schemas=True,
            repeat_channels=True,
            enable_crcs=True,
        )
        self._writer.start(profile="", library=f"groundstation/{__version__} mcap-python")
        self._encoder = ChannelEncoder(self._writer, self._topics, self._schemas, self.stats,
                                       self._count_drop, self._routes)
        self._writer.add_metadata("flight", flight_metadata(
            self.flight_id, self.mission_name, self.timebase, self._mission_text,
            self._flight_info))
        if self._mission_text is not None:
            now = self.timebase.now_ns()
            self._writer.add_attachment(
                now, now, "mission.yaml", "application/yaml", self._mission_text.encode()
            )
        # a channel is registered with its first message (a file declares only channels that
        # carry messages); write a first self-report so that the metadata is on disk at once
        self._write_stats()
        self._writer.flush()
        self._thread = threading.Thread(target=self._run, name="recorder", daemon=True)
        self._thread.start()
        return self.part_path

    def add_log_block(self, block: str, variables: list[tuple[str, str]]) -> list[str]:
        """Declare a telemetry log block (``variables``: (``group.name``, cflib C type) of its
        decoded sample); returns the content topics its samples are written on
        (:mod:`~groundstation.recording.topics`: named by content, never by the block). A
        topic already declared keeps its schema, which lets a group carry more variables."""
        topics = self._declare(variables)
        with self._lock:
            self._routes[block] = (content.route(name for name, _ in variables),
                                   len({name for name, _ in variables}))
            self._blocks[block] = tuple(topics)
        return topics

    def add_log_plan(self, blocks: list[tuple[str, int, list[tuple[str, str]]]]) -> list[str]:
        """Declare a flight's log plan: each (block, period ms, variables) as
        :meth:`add_log_block`, the content topics' schemas listing every variable of the plan,
        and the plan itself as the metadata ``log_plan`` (block → its period and variables:
        how the telemetry travelled, which the topic names do not say)."""
        topics = self._declare([v for _, _, variables in blocks for v in variables])
        for block, _, variables in blocks:
            self.add_log_block(block, variables)
        self.add_metadata("log_plan", {
            block: f"{period} ms: " + ", ".join(name for name, _ in variables)
            for block, period, variables in blocks})
        return topics

    def _declare(self, variables: list[tuple[str, str]]) -> list[str]:
        by_topic: dict[str, list[tuple[str, str]]] = {}
        for name, ctype in variables:
            by_topic.setdefault(content.topic_of(name), []).append((name, ctype))
        with self._lock:
            for topic, group_vars in by_topic.items():
                if topic not in self._topics:
                    schema = content.content_schema(topic, group_vars)
                    self._schemas[schema["title"]] = schema
                    self._topics[topic] = schema["title"]
        return list(by_topic)

    def record_encoded(self, topic: str, data: bytes, log_time_ns: int | None = None) -> bool:
        """Queue one message already encoded in its channel's encoding (``/scene``: protobuf);
        never blocks."""
        if topic not in self._topics:
            raise ValueError(f"recorder: unknown topic {topic!r}; declare it first")
        t = self.timebase.now_ns() if log_time_ns is None else log_time_ns
        return self._put(("encoded", [(topic, t, bytes(data))]))

    def record(self, topic: str, payload: dict[str, Any], log_time_ns: int | None = None) -> bool:
        """Queue one message; never blocks. False when it had to be dropped."""
        if topic not in self._topics:
            raise ValueError(f"recorder: unknown topic {topic!r}; declare it first")
        t = self.timebase.now_ns() if log_time_ns is None else log_time_ns
        return self._put(("msg", topic, t, payload))

    def record_rows(self, log_time_ns: int, messages: RowsMessages, values: tuple) -> bool:
        """Queue a control tick's records as the tuple of their ``values`` (immutable ones:
        floats, ints, text) and the function that makes their ``(topic, payload)`` pairs from
        it; both stamped ``log_time_ns``. ``messages`` runs on the writer thread when the
        records are written (a deferring recorder's: only once the recording is kept), so the
        flight pays for a tuple, not for its payloads. Never blocks; False when the queue is
        full (counted as one drop)."""
        return self._put(("rows", log_time_ns, messages, values))

    def record_log_block(
        self, block: str, t_cf_ms: int, values: Mapping[str, float],
        log_time_ns: int | None = None,
    ) -> bool:
        """A log-block sample as the plan decodes it (``{"stateEstimate.x": …}``); queued as it
        is, split into its content topics and nested (``{"stateEstimate": {"x": …}}``) by the
        writer, so ``values`` must not change afterwards (a decoded sample is a fresh dict)."""
        if block not in self._blocks:
            raise ValueError(f"recorder: unknown log block {block!r}; declare it first")
        t = self.timebase.now_ns() if log_time_ns is None else log_time_ns
        return self._put(("block", block, t, int(t_cf_ms), values))

    def log(self, topic: str, level: str, message: str, name: str = "groundstation",
            log_time_ns: int | None = None) -> bool:
        """A ``foxglove.Log`` line on ``/log`` or ``/cf/console``."""
        t = self.timebase.now_ns() if log_time_ns is None else log_time_ns
        return self.record(
            topic,
            {"timestamp": stamp(t), "level": LOG_LEVELS.get(level, 0), "message": message,
             "name": name, "file": "", "line": 0},
            t,
        )

    def emergency_stop(self, reason: str, source: str, latency_ms: float | None = None) -> None:
        """An e-stop: its own record, a FATAL log line, and an immediate flush and fsync."""
        t = self.timebase.now_ns()
        payload: dict[str, Any] = {"reason": reason, "source": source}
        if latency_ms is not None:
            payload["latency_ms"] = float(latency_ms)
        self.record("/safety/estop", payload, t)
        self.log("/log", "fatal", f"EMERGENCY STOP ({source}): {reason}", log_time_ns=t)
        self.critical()

    def param_snapshot(self, values: dict[str, Any]) -> None:
        """The Crazyflie's parameter values at connection (metadata ``cf_params``)."""
        self.add_metadata("cf_params", values)

    def console_text(self, text: str, log_time_ns: int | None = None) -> None:
        """Crazyflie console output as it arrives in pieces; one ``/cf/console`` line per
        newline (cflib delivers the firmware's 30-byte packets, not lines)."""
        self._console_buffer += text
        while "\n" in self._console_buffer:
            line, self._console_buffer = self._console_buffer.split("\n", 1)
            self.log("/cf/console", "info", line, name="crazyflie", log_time_ns=log_time_ns)

    def add_metadata(self, name: str, data: dict[str, Any]) -> None:
        self._put(("meta", name, {str(k): str(v) for k, v in data.items()}))

    def add_attachment(self, name: str, media_type: str, data: bytes) -> None:
        self._put(("attach", name, media_type, bytes(data), self.timebase.now_ns()))

    def critical(self) -> None:
        """After an e-stop, failsafe or abort: flush and fsync now, not within a second."""
        self._put(("critical",))

    def close(self, reason: str = "completed", timeout_s: float = 10.0,
              keep: bool = True) -> Path | None:
        """Drain, write ``flight_end``, finish, rename to .mcap. Returns the final path, or
        None if the file could not be finished (the .part stays for ``recover``).
        ``keep=False``: the recording is not wanted: nothing more is encoded, the file is
        deleted, None is returned."""
        if self._closed or self._thread is None:
            return self.final_path
        self._closed = True
        self._end_reason = reason
        self._keep = keep
        self._queue.append(_STOP)  # after everything already queued
        self._thread.join(timeout=timeout_s)
        return self.final_path

    def __enter__(self) -> Recorder:
        self.start()
        return self

    def __exit__(self, exc_type: object, exc: object, tb: object) -> None:
        self.close("completed" if exc_type is None else f"exception: {exc!r}")

    def _put(self, item: Any) -> bool:
        q = self._queue
        if self._closed or len(q) >= self._queue_size:
            self._count_drop()
            return False
        q.append(item)
        return True

    # -- writer thread ----------------------------------------------------------------------
    def _run(self) -> None:
        next_flush = time.monotonic() + self._flush_period_s
        next_fsync = time.monotonic() + self._fsync_period_s
        next_stats = time.monotonic() + STATS_PERIOD_S
        q = self._queue
        while True:
            # wake every 10 ms and take everything queued: waking once per message would cost
            # more CPU than writing it
            time.sleep(WRITER_WAKE_S)
            while q:
                item = q.popleft()
                if item is _STOP:
                    self._finish()
                    return
                if self._defer:
                    self._hold(item)
                else:
                    self._handle(item)
                if item[0] == "critical":
                    break  # an e-stop reaches the disk before anything queued after it
            now = time.monotonic()
            if now >= next_stats:
                next_stats = now + STATS_PERIOD_S
                self._write_stats()
            if now >= next_flush:
                next_flush = now + self._flush_period_s
                self._flush()
            if now >= next_fsync:
                next_fsync = now + self._fsync_period_s
                self._fsync()

    def _hold(self, item: tuple) -> None:
        """Deferred: keep ``item`` for later as it was queued (encoding, chunking, compression
        and the disk wait for the keep, and then run in one pass: a run not kept costs its
        queue appends only); a critical event writes everything held (a recording that will
        be kept) and ends the deferral; reaching the limit writes it too (memory stays
        bounded). What is held is mostly tuples and dicts of floats and text, which the
        garbage collector stops tracking at its first pass over them."""
        held = self._held
        held.append(item)
        if item[0] == "critical":
            self._defer = False
        if not self._defer or len(held) >= self._defer_limit:
            self._write_held()

    def _write_held(self) -> None:
        """Write what was held in one pass, its messages handed to the writer in large
        batches (any other item first writes the batch: the file's order is the queue's)."""
        held, self._held = self._held, []
        for item in held:
            self._handle(item, hold=True)
        if not self.stats.error:
            try:
                self._encoder.flush_batch()
            except Exception as exc:  # as _handle: a disk error or a bug
                self._fail(exc)

    def _handle(self, item: tuple, hold: bool = False) -> None:
        """Write one queued item (``hold``: its messages may wait in the encoder's batch for
        the next item's, :meth:`_write_held`)."""
        kind = item[0]
        if self.stats.error:
            if kind in _MESSAGE_KINDS:
                self._count_drop(len(item[1]) if kind == "encoded" else 1)  # a block, rows: one
            return
        try:
            encoder = self._encoder
            if kind == "rows":
                _, t, messages, values = item
                encoder.write_all([(topic, t, payload) for topic, payload in messages(values)],
                                  hold)
            elif kind == "msg":
                encoder.write(item[1], item[2], item[3])
            elif kind == "block":
                encoder.write_all(encoder.block_messages(item[1], item[2], item[3], item[4]),
                                  hold)
            elif kind == "encoded":
                for topic, t, data in item[1]:
                    encoder.add(topic, t, data)
            elif kind == "meta":
                encoder.flush_batch()
                self._writer.add_metadata(item[1], item[2])
            elif kind == "attach":
                _, name, media_type, data, t = item
                encoder.flush_batch()
                self._writer.add_attachment(t, t, name, media_type, data)
            elif kind == "critical":
                encoder.flush_batch()
                self._flush()
                self._fsync()
        except Exception as exc:  # disk full, removed, or a bug: stop writing, keep draining
            self._fail(exc)

    def _count_drop(self, n: int = 1) -> None:
        with self._count_lock:  # producers on several threads: no lost counts
            self.stats.dropped += n

    def _fail(self, exc: BaseException) -> None:
        if not self.stats.error:
            self.stats.error = f"{type(exc).__name__}: {exc}"
        self._count_drop()

    def _write_stats(self) -> None:
        if self.stats.error:
            return
        s = self.stats
        (self._hold if self._defer else self._handle)((
            "msg", "/gs/recorder", self.timebase.now_ns(),
            {"queue_depth": len(self._queue), "written": s.written, "dropped": s.dropped,
             "bytes": s.bytes_written, "last_flush_ms": s.last_flush_ms,
             "last_fsync_ms": s.last_fsync_ms, "error": s.error},
        ))

    def _flush(self) -> None:
        if self.stats.error:
            return
        t0 = time.perf_counter()
        try:
            self._writer.flush()
        except (OSError, ValueError) as exc:
            self._fail(exc)
            return
        ms = (time.perf_counter() - t0) * 1000.0
        self.stats.last_flush_ms = ms
        self.stats.flushes += 1
        if len(self.stats.flush_ms) < 100_000:
            self.stats.flush_ms.append(ms)

    def _fsync(self) -> None:
        if self.stats.error:
            return
        t0 = time.perf_counter()
        try:
            self._file.flush()
            os.fsync(self._file.fileno())
        except (OSError, ValueError) as exc:
            self._fail(exc)
            return
        ms = (time.perf_counter() - t0) * 1000.0
        self.stats.last_fsync_ms = ms
        self.stats.fsyncs += 1
        if len(self.stats.fsync_ms) < 100_000:
            self.stats.fsync_ms.append(ms)

    def _finish(self) -> None:
        # everything still queued behind the stop marker was put before close(): drain it
        q = self._queue
        if not self._keep:
            self._discard()
            return
        while q:
            item = q.popleft()
            if item is not _STOP:
                self._held.append(item)
        self._write_held()
        if not self.stats.error:
            try:
                for topic, t, payload in self._encoder.take_pending():
                    self._encoder.write(topic, t, payload)
            except Exception as exc:  # as _handle: a disk error or a bug
                self._fail(exc)
        if self.stats.error:
            with contextlib.suppress(OSError, ValueError):
                self._file.close()
            return  # leave the .part: recover() salvages it up to the last good flush
        s = self.stats
        try:
            self._writer.add_metadata(
                "flight_end",
                {"reason": self._end_reason,
                 "duration_s": f"{(self.timebase.now_ns() - self.timebase.wall0_ns) / 1e9:.3f}",
                 "messages_written": str(s.written), "messages_dropped": str(s.dropped)},
            )
            self._writer.finish()
            self._file.flush()
            os.fsync(self._file.fileno())
            self._file.close()
            assert self.part_path is not None
            final = naming.final_path_for(self.part_path)
            os.replace(self.part_path, final)
            fsync_dir(final.parent)
            self.final_path = final
        except (OSError, ValueError) as exc:
            self._fail(exc)
            with contextlib.suppress(OSError, ValueError):
                self._file.close()


    def _discard(self) -> None:
        """Not kept: drop what is queued and held, delete the file."""
        self._queue.clear()
        self._held = []
        with contextlib.suppress(OSError, ValueError):
            self._file.close()
        if self.part_path is not None:
            with contextlib.suppress(OSError):
                self.part_path.unlink()
