"""A chunked, indexed MCAP writer whose per-message cost is two appends.

The file it writes is the one ``mcap.writer.Writer`` writes with ``chunk_size``, ZSTD,
``IndexType.ALL``, statistics, repeated schemas and channels, summary offsets and chunk CRCs
(docs/recording.md, the file): schemas and channels inside the chunk they were registered in,
each chunk followed by its message indexes, the summary at the end. Only the message path is
its own: ``mcap``'s builds a ``Message`` object, a ``MessageIndex`` entry and five separate
``struct`` writes per message (3.7 µs, chunking and zstd included, on the project's 2-core
box); here one ``struct.pack`` of the record header into a ``bytearray`` and one index
append (0.9 µs).
The rare records (header, schemas, channels, chunks, indexes, metadata, attachments, summary,
footer) are ``mcap.records``' own, written by its ``RecordBuilder``.
"""

from __future__ import annotations

import struct
import zlib
from collections.abc import Iterator
from typing import IO, Any

import zstandard
from mcap.data_stream import RecordBuilder
from mcap.opcode import Opcode
from mcap.records import (
    Attachment,
    AttachmentIndex,
    Channel,
    Chunk,
    ChunkIndex,
    DataEnd,
    Footer,
    Header,
    Metadata,
    MetadataIndex,
    Schema,
    Statistics,
    SummaryOffset,
)

MAGIC = b"\x89MCAP0\r\n"
_MESSAGE = struct.Struct("<BQHIQQ")
"""A message record's opcode, length and fixed fields (channel, sequence, log and publish
time); its data follows."""
_MESSAGE_FIXED = 2 + 4 + 8 + 8
_INDEX_HEAD = struct.Struct("<BQHI")
"""A message index record's opcode, length, channel and the byte length of its entries."""
_FOOTER_HEAD = struct.Struct("<BQQQ")


class FastWriter:
    """Writes one MCAP stream; the same calls as ``mcap.writer.Writer`` for what the recorder
    uses. ``add_message``'s ``data`` is the encoded message (bytes)."""

    def __init__(self, stream: IO[bytes], chunk_size: int = 1024 * 1024) -> None:
        self._stream = stream
        self._chunk_size = chunk_size
        self._builder = RecordBuilder()
        self._chunk = bytearray()
        self._index: dict[int, list[int]] = {}
        """channel id -> log time, offset in the chunk, log time, offset, …"""
        self._chunk_start = 0
        self._chunk_end = 0
        self._chunk_messages = 0
        self._schemas: dict[int, Schema] = {}
        self._channels: dict[int, Channel] = {}
        self._chunk_indexes: list[ChunkIndex] = []
        self._attachment_indexes: list[AttachmentIndex] = []
        self._metadata_indexes: list[MetadataIndex] = []
        self._counts: dict[int, int] = {}
        self._start_time = 0
        self._end_time = 0
        self._messages = 0
        self._chunks = 0
        self._compressor = zstandard.ZstdCompressor()

    # -- the data section ------------------------------------------------------------------
    def start(self, profile: str = "", library: str = "") -> None:
        self._stream.write(MAGIC)
        Header(profile=profile, library=library).write(self._builder)
        self._write_builder()

    def register_schema(self, name: str, encoding: str, data: bytes) -> int:
        sid = len(self._schemas) + 1
        schema = Schema(id=sid, name=name, encoding=encoding, data=data)
        self._schemas[sid] = schema
        self._chunk += self._record_bytes(schema)
        return sid

    def register_channel(self, topic: str, message_encoding: str, schema_id: int,
                         metadata: dict[str, str] | None = None) -> int:
        cid = len(self._channels) + 1
        channel = Channel(id=cid, topic=topic, message_encoding=message_encoding,
                          schema_id=schema_id, metadata=dict(metadata or {}))
        self._channels[cid] = channel
        self._counts[cid] = 0
        self._chunk += self._record_bytes(channel)
        return cid

    def add_message(self, channel_id: int, log_time: int, data: bytes, publish_time: int,
                    sequence: int = 0) -> None:
        chunk = self._chunk
        if self._chunk_messages == 0:
            self._chunk_start = self._chunk_end = log_time
        elif log_time < self._chunk_start:
            self._chunk_start = log_time
        elif log_time > self._chunk_end:
            self._chunk_end = log_time
        index = self._index.get(channel_id)
        if index is None:
            index = self._index[channel_id] = []
        index += (log_time, len(chunk))
        chunk += _MESSAGE.pack(Opcode.MESSAGE, _MESSAGE_FIXED + len(data), channel_id,
                               sequence, log_time, publish_time)
        chunk += data
        self._chunk_messages += 1
        self._counts[channel_id] += 1
        if len(chunk) > self._chunk_size:
            self._finalize_chunk()

    def add_metadata(self, name: str, data: dict[str, str]) -> None:
        offset = self._stream.tell()
        Metadata(name=name, metadata=data).write(self._builder)
        length = self._write_builder()
        self._metadata_indexes.append(MetadataIndex(offset=offset, length=length, name=name))

    def add_attachment(self, create_time: int, log_time: int, name: str, media_type: str,
                       data: bytes) -> None:
        offset = self._stream.tell()
        Attachment(create_time=create_time, log_time=log_time, name=name,
                   media_type=media_type, data=data).write(self._builder)
        length = self._write_builder()
        self._attachment_indexes.append(AttachmentIndex(
            offset=offset, length=length, create_time=create_time, log_time=log_time,
            data_size=len(data), name=name, media_type=media_type))

    def flush(self) -> None:
        """Finish the chunk in progress (if it holds a message) and flush the stream."""
        self._finalize_chunk()
        self._stream.flush()

    # -- the summary ------------------------------------------------------------------------
    def finish(self) -> None:
        """The last chunk, the data end, the summary and the footer (the stream stays open)."""
        self._finalize_chunk()
        DataEnd(data_section_crc=0).write(self._builder)
        self._write_builder()
        summary_start = self._stream.tell()
        summary = RecordBuilder()
        offsets: list[SummaryOffset] = []
        groups: list[tuple[int, Iterator[Any]]] = [
            (Opcode.SCHEMA, iter(self._schemas.values())),
            (Opcode.CHANNEL, iter(self._channels.values())),
            (Opcode.STATISTICS, iter([self._statistics()])),
            (Opcode.CHUNK_INDEX, iter(self._chunk_indexes)),
            (Opcode.ATTACHMENT_INDEX, iter(self._attachment_indexes)),
            (Opcode.METADATA_INDEX, iter(self._metadata_indexes)),
        ]
        for opcode, records in groups:
            group_start = summary.count
            for record in records:
                record.write(summary)
            offsets.append(SummaryOffset(group_opcode=opcode,
                                         group_start=summary_start + group_start,
                                         group_length=summary.count - group_start))
        summary_offset_start = summary_start + summary.count
        for offset in offsets:
            offset.write(summary)
        data = summary.end()
        crc = zlib.crc32(data)
        crc = zlib.crc32(_FOOTER_HEAD.pack(Opcode.FOOTER, 8 + 8 + 4, summary_start,
                                           summary_offset_start), crc)
        self._stream.write(data)
        Footer(summary_start=summary_start, summary_offset_start=summary_offset_start,
               summary_crc=crc).write(self._builder)
        self._write_builder()
        self._stream.write(MAGIC)

    # -- inside -----------------------------------------------------------------------------
    def _statistics(self) -> Statistics:
        return Statistics(
            message_count=self._messages, schema_count=len(self._schemas),
            channel_count=len(self._channels), attachment_count=len(self._attachment_indexes),
            metadata_count=len(self._metadata_indexes), chunk_count=self._chunks,
            message_start_time=self._start_time, message_end_time=self._end_time,
            channel_message_counts={c: n for c, n in self._counts.items() if n})

    def _record_bytes(self, record: Any) -> bytes:
        builder = RecordBuilder()
        record.write(builder)
        return builder.end()

    def _write_builder(self) -> int:
        data = self._builder.end()
        self._stream.write(data)
        return len(data)

    def _finalize_chunk(self) -> None:
        if self._chunk_messages == 0:
            return
        raw = bytes(self._chunk)
        compressed = self._compressor.compress(raw)
        start, end = self._chunk_start, self._chunk_end
        if self._messages == 0:
            self._start_time, self._end_time = start, end
        else:
            self._start_time = min(self._start_time, start)
            self._end_time = max(self._end_time, end)
        self._messages += self._chunk_messages
        self._chunks += 1
        chunk_offset = self._stream.tell()
        Chunk(message_start_time=start, message_end_time=end, uncompressed_size=len(raw),
              uncompressed_crc=zlib.crc32(raw), compression="zstd",
              data=compressed).write(self._builder)
        chunk_length = self._write_builder()
        index_start = self._stream.tell()
        index_offsets: dict[int, int] = {}
        parts: list[bytes] = []
        position = index_start
        for cid, flat in self._index.items():
            entries = struct.pack(f"<{len(flat)}Q", *flat)
            head = _INDEX_HEAD.pack(Opcode.MESSAGE_INDEX, 2 + 4 + len(entries), cid,
                                    len(entries))
            index_offsets[cid] = position
            position += len(head) + len(entries)
            parts += (head, entries)
        self._stream.write(b"".join(parts))
        self._chunk_indexes.append(ChunkIndex(
            message_start_time=start, message_end_time=end, chunk_start_offset=chunk_offset,
            chunk_length=chunk_length, message_index_offsets=index_offsets,
            message_index_length=position - index_start, compression="zstd",
            compressed_size=len(compressed), uncompressed_size=len(raw)))
        self._chunk = bytearray()
        self._index = {}
        self._chunk_messages = 0
