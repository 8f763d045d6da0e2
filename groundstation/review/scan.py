"""One streaming pass over a recording, chunk by chunk, decoding only the topics asked for.

The mcap reader builds a record object per message (≈10 µs each): an
hour at ~1000 messages/s would take a minute. Here each chunk that holds a wanted channel
(from the summary's chunk index) is decompressed once, its message index gives every wanted
message's offset, and each topic's messages in the chunk are decoded by a single
``orjson.loads`` of a JSON array. Chunks without a wanted channel are never read, so sparse
topics (mission events, e-stops) cost almost nothing. Memory stays at one chunk (1 MiB).

Batches come in file order, which is the recorder's arrival order: per topic that is time
order. Files without chunk or message indexes fall back to the mcap reader. Channels not in
JSON (``/scene`` is protobuf) are never decoded: a batch is always JSON's dicts.
"""

from __future__ import annotations

import struct
from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from typing import Any

import numpy as np
import orjson

from groundstation.recording.reader import FlightLog
from groundstation.review.loading import ReviewInputError

_MSG_HEADER = 1 + 8 + 2 + 4 + 8 + 8
"""opcode, record length, channel id, sequence, log time, publish time; then the data."""
_INDEX_DTYPE = np.dtype([("t", "<u8"), ("off", "<u8")])


@dataclass
class Batch:
    """The messages of one topic in one chunk: ``times`` (log time, ns) and decoded ``data``."""

    topic: str
    times: np.ndarray
    data: list[dict[str, Any]]


def _decompress(compression: str, payload: bytes, size: int) -> bytes:
    if compression == "":
        return payload
    if compression == "zstd":
        import zstandard

        return zstandard.ZstdDecompressor().decompress(payload, max_output_size=size)
    if compression == "lz4":
        import lz4.frame  # type: ignore[import-not-found]

        return lz4.frame.decompress(payload)
    raise ValueError(f"unknown chunk compression {compression!r}")


def _chunk_records(raw: bytes) -> tuple[str, bytes, int]:
    """(compression, compressed records, uncompressed size) of a Chunk record."""
    # opcode u8, length u64, start u64, end u64, uncompressed size u64, crc u32, compression str
    size = struct.unpack_from("<Q", raw, 25)[0]
    (clen,) = struct.unpack_from("<I", raw, 37)
    compression = raw[41 : 41 + clen].decode()
    pos = 41 + clen
    (rlen,) = struct.unpack_from("<Q", raw, pos)
    return compression, raw[pos + 8 : pos + 8 + rlen], size


def _decode(parts: list[bytes]) -> list[dict[str, Any]]:
    return orjson.loads(b"[" + b",".join(parts) + b"]")


def iter_batches(log: FlightLog, topics: Iterable[str]) -> Iterator[Batch]:
    """Decoded batches of ``topics`` over the whole file; corrupt data → ReviewInputError."""
    wanted = set(topics)
    try:
        yield from _iter(log, wanted)
    except ReviewInputError:
        raise
    except Exception as exc:  # zstd, JSON, bad offsets: a file damaged after its summary
        raise ReviewInputError(
            f"{log.path}: corrupt data ({type(exc).__name__}: {str(exc)[:80]})"
        ) from None


def _iter(log: FlightLog, wanted: set[str]) -> Iterator[Batch]:
    summary = log.summary
    # JSON channels only: the others (``/scene``, protobuf) have nothing to tabulate
    ids = {cid: ch.topic for cid, ch in summary.channels.items()
           if ch.topic in wanted and ch.message_encoding == "json"}
    if not ids:
        return
    chunks = sorted(summary.chunk_indexes, key=lambda c: c.chunk_start_offset)
    if not chunks or any(not c.message_index_offsets for c in chunks if c.uncompressed_size):
        yield from _fallback(log, wanted)
        return
    f = log._file
    for ci in chunks:
        present = [cid for cid in ci.message_index_offsets if cid in ids]
        if not present:
            continue
        f.seek(ci.chunk_start_offset)
        raw = f.read(ci.chunk_length)
        index_start = min(ci.message_index_offsets.values())
        f.seek(index_start)
        index_raw = f.read(ci.message_index_length)
        compression, payload, size = _chunk_records(raw)
        records = _decompress(compression, payload, size)
        buf = np.frombuffer(records, dtype=np.uint8)
        for cid in sorted(present):
            pos = ci.message_index_offsets[cid] - index_start
            # MessageIndex: opcode u8, length u64, channel id u16, entries length u32, entries
            (elen,) = struct.unpack_from("<I", index_raw, pos + 11)
            entries = np.frombuffer(index_raw, dtype=_INDEX_DTYPE, count=elen // 16,
                                    offset=pos + 15)
            if not len(entries):
                continue
            offs = entries["off"].astype(np.int64)
            lengths = buf[offs[:, None] + np.arange(1, 9)].copy().view("<u8").ravel()
            starts = (offs + _MSG_HEADER).tolist()
            ends = (offs + 9 + lengths.astype(np.int64)).tolist()
            parts = [records[s:e] for s, e in zip(starts, ends, strict=True)]
            yield Batch(ids[cid], entries["t"].astype(np.int64), _decode(parts))


def _fallback(log: FlightLog, wanted: set[str], batch: int = 4096) -> Iterator[Batch]:
    """Files without indexes: the mcap reader, in file order, in batches per topic."""
    pending: dict[str, tuple[list[int], list[bytes]]] = {}
    reader = log._reader
    for _schema, channel, message in reader.iter_messages(topics=list(wanted),
                                                          log_time_order=False):
        if channel.message_encoding != "json":
            continue
        times, parts = pending.setdefault(channel.topic, ([], []))
        times.append(message.log_time)
        parts.append(message.data)
        if len(parts) >= batch:
            yield Batch(channel.topic, np.array(times, dtype=np.int64), _decode(parts))
            pending[channel.topic] = ([], [])
    for topic, (times, parts) in pending.items():
        if parts:
            yield Batch(topic, np.array(times, dtype=np.int64), _decode(parts))


def start_time_ns(log: FlightLog) -> int:
    """The recording's first message time: the zero of every relative time in the review."""
    stats = log.summary.statistics
    if stats is not None and stats.message_count:
        return int(stats.message_start_time)
    flight = log.metadata().get("flight", {})
    return int(flight.get("clock_wall0_ns", 0) or 0)
