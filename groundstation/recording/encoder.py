"""The recorder's writer-thread message path: each payload JSON-encoded (orjson) and added to
the MCAP writer on its topic's channel, registered on first use, numbered from 1; a log-block
sample split into its content topics first (:mod:`~groundstation.recording.topics`); and the
counters the writer keeps (docs/recording.md, the writer)."""

from __future__ import annotations

from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field
from typing import Any

import orjson

from groundstation.recording.fast_writer import FastWriter
from groundstation.recording.schemas import BinarySchema, Schema
from groundstation.recording.topics import Route, Splitter, split_routed

BATCH_MESSAGES = 4096
"""Messages a held run's pass hands to the writer at a time (about 1 MB, a chunk)."""


@dataclass
class RecorderStats:
    """Counters the writer thread keeps; read them from any thread."""

    written: int = 0
    """Handed to the MCAP writer (a failed flush can still lose the last chunk of them)."""
    dropped: int = 0
    """Queue full, or not writable after a disk error."""
    bytes_written: int = 0
    flushes: int = 0
    fsyncs: int = 0
    last_flush_ms: float = 0.0
    last_fsync_ms: float = 0.0
    flush_ms: list[float] = field(default_factory=list)
    fsync_ms: list[float] = field(default_factory=list)
    error: str = ""
    unencodable: int = 0
    per_topic: dict[str, int] = field(default_factory=dict)


class ChannelEncoder:
    """Writes messages into ``writer`` (the writer thread's only), registering each topic's
    schema and channel with its first message; ``topics`` (topic → schema name) and ``schemas``
    are the recorder's, which may grow while it runs; ``count_drop`` counts a lost message."""

    def __init__(self, writer: FastWriter, topics: dict[str, str],
                 schemas: dict[str, Schema | BinarySchema],
                 stats: RecorderStats, count_drop: Callable[[], None],
                 routes: dict[str, tuple[Route, int]] | None = None) -> None:
        self._writer = writer
        self._topics = topics
        self._schemas = schemas
        self._stats = stats
        self._count_drop = count_drop
        self._schema_ids: dict[str, int] = {}
        self._channels: dict[str, list[int]] = {}  # topic -> [channel id, last sequence]
        self._splitter = Splitter()
        self._routes = {} if routes is None else routes
        self._feeders: dict[str, frozenset[str]] = {}  # topic -> the blocks that carry it
        self._feeders_of = -1  # len(routes) when _feeders was computed
        self._solo: frozenset[str] = frozenset()  # the blocks whose topics no other carries
        self._pending: dict[str, tuple[int, dict[str, Any], set[str]]] = {}
        self._batch: list[tuple[int, int, bytes, int]] = []
        """Encoded, not yet handed to the writer: (channel id, log time, data, sequence)."""

    def register(self, topic: str, schema_name: str) -> None:
        if topic in self._channels:
            return
        schema = self._schemas[schema_name]
        message_encoding = "json"
        sid = self._schema_ids.get(schema_name)
        if isinstance(schema, BinarySchema):
            name, message_encoding, data = schema.load()
            if sid is None:
                sid = self._writer.register_schema(name, message_encoding, data)
        elif sid is None:
            sid = self._writer.register_schema(schema_name, "jsonschema", orjson.dumps(schema))
        self._schema_ids[schema_name] = sid
        self._channels[topic] = [self._writer.register_channel(topic, message_encoding, sid), 0]

    def encode(self, payload: Any) -> bytes | None:
        """``payload`` as JSON; None (the message counted lost) if orjson cannot encode it."""
        try:
            return orjson.dumps(payload)
        except TypeError:
            self._count_drop()
            self._stats.unencodable += 1
            return None

    def write(self, topic: str, t: int, payload: Any) -> None:
        """Encode and add one message; a payload orjson cannot encode is that message lost."""
        data = self.encode(payload)
        if data is not None:
            self.add(topic, t, data)

    def write_all(self, messages: Iterable[tuple[str, int, Any]], hold: bool = False) -> None:
        """:meth:`write` each ``(topic, log time, payload)`` in order, with the lookups made
        once; the encoded messages are handed to the writer as one batch, at the end, or
        (``hold``) by the next :meth:`flush_batch`, :meth:`add` or :meth:`write` (a held
        run's messages, written in one pass: a few large batches instead of one a tick)."""
        channels = self._channels
        dumps = orjson.dumps
        per_topic = self._stats.per_topic
        batch = self._batch
        for topic, t, payload in messages:
            channel = channels.get(topic)
            if channel is None:  # the topic's first message (or an undeclared one)
                self.write(topic, t, payload)
                continue
            try:
                data = dumps(payload)
            except TypeError:
                self.encode(payload)  # counts it lost
                continue
            seq = channel[1] = channel[1] + 1
            batch.append((channel[0], t, data, seq))
            per_topic[topic] = seq  # the sequence counts the topic's messages written
        if not hold or len(batch) >= BATCH_MESSAGES:
            self.flush_batch()

    def flush_batch(self) -> None:
        """Hand the messages :meth:`write_all` encoded to the writer, and count them."""
        batch = self._batch
        if batch:
            self._batch = []
            self._writer.add_messages(batch)
            s = self._stats
            s.written += len(batch)
            s.bytes_written += sum(len(m[2]) for m in batch)

    def add(self, topic: str, t: int, data: bytes) -> None:
        """Add one encoded message on ``topic``'s channel (registered now if it is not),
        after the messages encoded before it."""
        if self._batch:
            self.flush_batch()
        channel = self._channels.get(topic)
        if channel is None:  # the topic's first message
            schema_name = self._topics.get(topic)
            if schema_name is None:  # a log variable no block declared
                self._count_drop()
                return
            self.register(topic, schema_name)
            channel = self._channels[topic]
        seq = channel[1] = channel[1] + 1
        self._writer.add_message(channel[0], t, data, t, seq)
        s = self._stats
        s.written += 1
        s.bytes_written += len(data)
        s.per_topic[topic] = seq  # the sequence counts the topic's messages written

    def block_messages(self, block: str, t: int, cf_ms: int, values: Mapping[str, float]
                       ) -> list[tuple[str, int, dict[str, Any]]]:
        """The messages a log-block sample completes: ``(topic, log time, {"t_cf_ms": …,
        "<group>": {"<name>": …}})``, one per content topic. A topic that several blocks
        carry is merged: its message goes out when each of its blocks has brought its part
        (stamped with the last part's times), or, should a block come again first (the others
        lost or slower), with the parts it has."""
        if self._feeders_of != len(self._routes):
            self._feeders_of = len(self._routes)
            feeders: dict[str, set[str]] = {}
            routes = list(self._routes.items())
            for name, (route, _) in routes:
                for topic, _groups in route:
                    feeders.setdefault(topic, set()).add(name)
            self._feeders = {k: frozenset(v) for k, v in feeders.items()}
            self._solo = frozenset(name for name, (route, _) in routes
                                   if all(len(feeders[topic]) == 1 for topic, _ in route))
        r = self._routes.get(block)
        if r is not None and len(values) == r[1]:
            parts = split_routed(r[0], cf_ms, values)
            if block in self._solo:  # no topic of the block waits for another's part
                return [(topic, t, payload) for topic, payload in parts]
        else:
            parts = self._splitter.split(cf_ms, values)
        out = []
        pending = self._pending
        for topic, payload in parts:
            feeders_of_topic = self._feeders.get(topic)
            if feeders_of_topic is None or len(feeders_of_topic) == 1:
                out.append((topic, t, payload))
                continue
            held = pending.pop(topic, None)
            if held is not None and block in held[2]:
                out.append((topic, held[0], held[1]))  # a part came again: what it had
                held = None
            if held is None:
                held = (t, payload, {block})
            else:
                merged = held[1]
                for key, value in payload.items():
                    if key == "t_cf_ms":
                        merged[key] = value
                    else:
                        merged.setdefault(key, {}).update(value)
                held[2].add(block)
                held = (t, merged, held[2])
            if held[2] >= feeders_of_topic:
                out.append((topic, held[0], held[1]))
            else:
                pending[topic] = held
        return out

    def take_pending(self) -> list[tuple[str, int, dict[str, Any]]]:
        """The merged messages still waiting for a part (at the end of the recording)."""
        out = [(topic, t, payload) for topic, (t, payload, _) in self._pending.items()]
        self._pending.clear()
        return out
