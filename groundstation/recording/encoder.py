"""The recorder's message path: each payload JSON-encoded (orjson) by the thread that records it,
a log-block sample split into its content topics first (:mod:`~groundstation.recording.topics`),
and the writer thread's side, which adds the encoded messages to the MCAP writer on their
topics' channels, registered on first use, numbered from 1; and the counters the writer keeps
(docs/recording.md, the writer).

Why the producers encode: a payload is a few dozen small Python objects that its producer has
just built and still has in its cache; the writer thread reaches them up to 10 ms later,
after the flight has run a score of ticks through the cache, and encoding them there cost two
to three times as much CPU (15.7 against 6.5 µs for a control tick's batch, measured in a
lockstep flight). Bytes also make the queue and a deferring recorder's hold one object per
message, with nothing in it for the garbage collector to walk.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

import orjson
from mcap.writer import Writer

from groundstation.recording.schemas import BinarySchema, Schema
from groundstation.recording.topics import Route, Splitter, split_routed

Encoded = tuple[str, int, bytes]
"""One message ready for its channel: (topic, log time ns, data)."""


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
    """Payloads orjson could not encode (each also counted in :attr:`dropped`)."""
    per_topic: dict[str, int] = field(default_factory=dict)


class JsonEncoder:
    """Payloads → JSON bytes on the recording thread's side; a payload orjson cannot encode is
    that message lost (counted by ``count_unencodable``, any thread)."""

    def __init__(self, count_unencodable: Callable[[], None]) -> None:
        self._count_unencodable = count_unencodable

    def encode(self, payload: Any) -> bytes | None:
        """``payload`` as JSON; None (the message counted lost) if orjson cannot encode it."""
        try:
            return orjson.dumps(payload)
        except TypeError:
            self._count_unencodable()
            return None

    def encode_all(self, t: int, messages: list[tuple[str, Any]]) -> list[Encoded]:
        """(topic, payload) pairs stamped ``t`` as encoded messages (the unencodable left out)."""
        dumps = orjson.dumps
        try:
            return [(topic, t, dumps(payload)) for topic, payload in messages]
        except TypeError:  # rare: encode one by one, counting the ones lost
            out = []
            for topic, payload in messages:
                data = self.encode(payload)
                if data is not None:
                    out.append((topic, t, data))
            return out


class BlockMessages:
    """The messages log-block samples complete, on the producers' side (one thread at a time:
    the recorder calls it under its lock), encoded by ``json``. ``routes`` (block → its route
    and variable count) is the recorder's and may grow while it runs."""

    def __init__(self, routes: dict[str, tuple[Route, int]], json: JsonEncoder) -> None:
        self._routes = routes
        self._json = json
        self._splitter = Splitter()
        self._feeders: dict[str, frozenset[str]] = {}  # topic -> the blocks that carry it
        self._feeders_of = -1  # len(routes) when _feeders was computed
        self._pending: dict[str, tuple[int, dict[str, Any], set[str]]] = {}

    def messages(self, block: str, t: int, cf_ms: int, values: Mapping[str, float]
                 ) -> list[tuple[str, int, dict[str, Any]]]:
        """The messages a log-block sample completes: ``(topic, log time, {"t_cf_ms": …,
        "<group>": {"<name>": …}})``, one per content topic. A topic that several blocks
        carry is merged: its message goes out when each of its blocks has brought its part
        (stamped with the last part's times), or, should a block come again first (the others
        lost or slower), with the parts it has."""
        r = self._routes.get(block)
        if r is not None and len(values) == r[1]:
            parts = split_routed(r[0], cf_ms, values)
        else:
            parts = self._splitter.split(cf_ms, values)
        if self._feeders_of != len(self._routes):
            self._feeders_of = len(self._routes)
            feeders: dict[str, set[str]] = {}
            for name, (route, _) in list(self._routes.items()):
                for topic, _groups in route:
                    feeders.setdefault(topic, set()).add(name)
            self._feeders = {k: frozenset(v) for k, v in feeders.items()}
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

    def encoded(self, block: str, t: int, cf_ms: int, values: Mapping[str, float]
                ) -> list[Encoded]:
        """:meth:`messages`, encoded (the unencodable left out)."""
        return self._encode(self.messages(block, t, cf_ms, values))

    def take_pending(self) -> list[Encoded]:
        """The merged messages still waiting for a part (at the end of the recording),
        encoded."""
        out = [(topic, t, payload) for topic, (t, payload, _) in self._pending.items()]
        self._pending.clear()
        return self._encode(out)

    def _encode(self, messages: list[tuple[str, int, dict[str, Any]]]) -> list[Encoded]:
        encode = self._json.encode
        out = []
        for topic, t, payload in messages:
            data = encode(payload)
            if data is not None:
                out.append((topic, t, data))
        return out


class ChannelEncoder:
    """Adds encoded messages to ``writer`` (the writer thread's only), registering each topic's
    schema and channel with its first message; ``topics`` (topic → schema name) and ``schemas``
    are the recorder's, which may grow while it runs; ``count_drop`` counts a lost message."""

    def __init__(self, writer: Writer, topics: dict[str, str],
                 schemas: dict[str, Schema | BinarySchema],
                 stats: RecorderStats, count_drop: Callable[[], None]) -> None:
        self._writer = writer
        self._topics = topics
        self._schemas = schemas
        self._stats = stats
        self._count_drop = count_drop
        self._schema_ids: dict[str, int] = {}
        self._channels: dict[str, list[int]] = {}  # topic -> [channel id, last sequence]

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

    def add_all(self, messages: list[Encoded]) -> None:
        """Add encoded messages, in order, each on its topic's channel (registered now if it
        is not; a topic nobody declared is that message lost)."""
        channels = self._channels
        add_message = self._writer.add_message
        s = self._stats
        per_topic = s.per_topic
        written = size = 0
        try:
            for topic, t, data in messages:
                channel = channels.get(topic)
                if channel is None:  # the topic's first message
                    schema_name = self._topics.get(topic)
                    if schema_name is None:  # a log variable no block declared
                        self._count_drop()
                        continue
                    self.register(topic, schema_name)
                    channel = channels[topic]
                seq = channel[1] = channel[1] + 1
                add_message(channel[0], t, data, t, seq)
                written += 1
                size += len(data)
                per_topic[topic] = seq  # the sequence counts the topic's messages written
        finally:
            s.written += written
            s.bytes_written += size

    def add(self, topic: str, t: int, data: bytes) -> None:
        """Add one encoded message on ``topic``'s channel (registered now if it is not)."""
        self.add_all([(topic, t, data)])
