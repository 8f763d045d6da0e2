"""``mcap``'s ``Writer`` with a leaner ``add_message`` (the recorder's hot path) and compact
chunk indexes (the recorder's memory over a long flight).

The stock ``add_message`` builds a ``Message`` record object and writes it field by field
(six ``struct.pack`` calls, a seek back for the length): about two thirds of the recorder's
cost per message. :class:`FastWriter` writes the same bytes with one ``struct.pack`` and keeps
the same statistics, chunk message indexes and chunk boundaries, so the file is byte for byte
the stock writer's (``tests/recording/test_fast_writer.py`` checks it). It reaches into the
writer's private state, so it is tied to the pinned ``mcap`` release; any other version (or
an unchunked writer) takes the stock path.

The writer keeps every chunk's index until the file's summary is written: the recorder ends
a chunk every second, so a 30-minute flight holds 1800, each a record object with a dict of
the chunk's channels' message-index offsets (about 2.5 kB with a dozen channels: 4.5 MB,
growing all flight long). After each chunk :class:`FastWriter` keeps its index as the bytes
the summary will hold (about 300 B, :class:`PackedChunkIndex`); the summary is the same.
"""

from __future__ import annotations

import struct
from collections.abc import Sequence
from importlib import metadata
from itertools import chain

from mcap.data_stream import RecordBuilder
from mcap.opcode import Opcode
from mcap.records import ChunkIndex, MessageIndex
from mcap.writer import Writer

MCAP_VERSION = "1.6.0"
"""The ``mcap`` release whose private state :meth:`FastWriter.add_message` knows."""
_FAST = metadata.version("mcap") == MCAP_VERSION
_MESSAGE = struct.Struct("<BQHIQQ")
"""Opcode, record length; channel id, sequence, log time, publish time (then the data)."""
_MESSAGE_FIELDS = 2 + 4 + 8 + 8


class PackedMessageIndex(MessageIndex):
    """A chunk's message index of one channel, written as one ``struct.pack`` (the stock
    ``MessageIndex.write`` packs each entry's time and offset apart, and seeks back for the
    record's length: most of a chunk's finalize); the same bytes."""

    def write(self, stream: RecordBuilder) -> None:
        n = len(self.records)
        stream.write(struct.pack(f"<BQHI{2 * n}Q", Opcode.MESSAGE_INDEX, 6 + 16 * n,
                                 self.channel_id, 16 * n, *chain.from_iterable(self.records)))


class PackedChunkIndex:
    """A finished chunk's index as its record's bytes; ``write`` puts them in the summary as
    ``ChunkIndex.write`` would have."""

    __slots__ = ("data",)

    def __init__(self, index: ChunkIndex) -> None:
        builder = RecordBuilder()
        index.write(builder)
        self.data = builder.end()

    def write(self, stream: RecordBuilder) -> None:
        stream.write(self.data)


class FastWriter(Writer):
    _packed = 0
    """How many of the writer's chunk indexes are packed already."""

    def _pack_indexes(self) -> None:
        if not _FAST:
            return
        indexes = self._Writer__chunk_indices  # type: ignore[attr-defined]
        for i in range(self._packed, len(indexes)):
            if type(indexes[i]) is ChunkIndex:
                indexes[i] = PackedChunkIndex(indexes[i])
        self._packed = len(indexes)

    def flush(self) -> None:
        super().flush()
        self._pack_indexes()

    def add_message(self, channel_id: int, log_time: int, data: bytes, publish_time: int,
                    sequence: int = 0) -> None:
        chunk = self._Writer__chunk_builder if _FAST else None  # type: ignore[attr-defined]
        if chunk is None:
            super().add_message(channel_id, log_time, data, publish_time, sequence)
            return
        stats = self._Writer__statistics  # type: ignore[attr-defined]
        if stats.message_count == 0 or log_time < stats.message_start_time:
            stats.message_start_time = log_time
        if log_time > stats.message_end_time:
            stats.message_end_time = log_time
        stats.channel_message_counts[channel_id] += 1
        stats.message_count += 1
        if chunk.num_messages == 0 or log_time < chunk.message_start_time:
            chunk.message_start_time = log_time
        if log_time > chunk.message_end_time:
            chunk.message_end_time = log_time
        index = chunk.message_indices.get(channel_id)
        if index is None:
            index = chunk.message_indices[channel_id] = PackedMessageIndex(
                channel_id=channel_id, records=[])
        buf = chunk.record_writer._buffer
        index.records.append((log_time, buf.tell()))
        chunk.num_messages += 1
        buf.write(_MESSAGE.pack(Opcode.MESSAGE, _MESSAGE_FIELDS + len(data), channel_id,
                                sequence, log_time, publish_time))
        buf.write(data)
        if buf.tell() > self._Writer__chunk_size:  # type: ignore[attr-defined]
            self._Writer__finalize_chunk()  # type: ignore[attr-defined]
            self._pack_indexes()

    def add_messages(self, messages: Sequence[tuple[int, int, bytes, int]]) -> None:
        """:meth:`add_message` each ``(channel id, log time, data, sequence)`` in order (the
        publish time is the log time), with the writer's state kept in locals over the batch
        (and stored back before a chunk is finished, and at the end): the same bytes,
        statistics, indexes and chunk boundaries as one :meth:`add_message` each."""
        chunk = self._Writer__chunk_builder if _FAST else None  # type: ignore[attr-defined]
        if chunk is None:
            for channel_id, t, data, seq in messages:
                super().add_message(channel_id, t, data, t, seq)
            return
        if not messages:
            return
        stats = self._Writer__statistics  # type: ignore[attr-defined]
        counts = stats.channel_message_counts
        indices = chunk.message_indices
        chunk_size = self._Writer__chunk_size  # type: ignore[attr-defined]
        pack = _MESSAGE.pack
        opcode = Opcode.MESSAGE
        buf = chunk.record_writer._buffer
        first = messages[0][1]
        total = stats.message_count
        lo = first if total == 0 else min(stats.message_start_time, first)
        hi = stats.message_end_time
        n = chunk.num_messages
        c_lo = first if n == 0 else min(chunk.message_start_time, first)
        c_hi = chunk.message_end_time
        for channel_id, t, data, seq in messages:
            if t < lo:
                lo = t
            if t > hi:
                hi = t
            if n == 0 or t < c_lo:
                c_lo = t
            if t > c_hi:
                c_hi = t
            counts[channel_id] += 1
            total += 1
            n += 1
            index = indices.get(channel_id)
            if index is None:
                index = indices[channel_id] = PackedMessageIndex(channel_id=channel_id,
                                                                 records=[])
            index.records.append((t, buf.tell()))
            buf.write(pack(opcode, _MESSAGE_FIELDS + len(data), channel_id, seq, t, t))
            buf.write(data)
            if buf.tell() > chunk_size:
                chunk.message_start_time, chunk.message_end_time = c_lo, c_hi
                chunk.num_messages = n
                self._Writer__finalize_chunk()  # type: ignore[attr-defined]
                self._pack_indexes()
                buf = chunk.record_writer._buffer  # a new buffer for the next chunk
                n, c_lo, c_hi = 0, 0, 0  # as the chunk builder's reset
        stats.message_start_time, stats.message_end_time, stats.message_count = lo, hi, total
        chunk.message_start_time, chunk.message_end_time = c_lo, c_hi
        chunk.num_messages = n
