"""The recorder's FastWriter writes exactly the stock mcap Writer's bytes."""

from __future__ import annotations

import io
import random

from mcap.writer import CompressionType, IndexType, Writer

from groundstation.recording import fast_writer
from groundstation.recording.fast_writer import FastWriter


def _write(cls: type[Writer]) -> bytes:
    rng = random.Random(7)
    out = io.BytesIO()
    w = cls(out, chunk_size=4096, compression=CompressionType.ZSTD, index_types=IndexType.ALL,
            use_statistics=True, repeat_schemas=True, repeat_channels=True, enable_crcs=True)
    w.start(profile="", library="test")
    sid = w.register_schema("s", "jsonschema", b"{}")
    channels = [w.register_channel(f"/t{i}", "json", sid) for i in range(4)]
    t = 1_000_000_000
    for k in range(3000):
        t += rng.choice((0, 1000, 2_000_000))  # equal, close and far apart times
        cid = rng.choice(channels)
        w.add_message(cid, t - rng.choice((0, 0, 5000)), b'{"k": %d}' % k * rng.randint(1, 9),
                      t, k)
        if k == 1500:
            w.add_metadata("m", {"a": "b"})
            w.flush()
    w.finish()
    return out.getvalue()


def test_the_fast_path_is_byte_identical_to_the_stock_writer():
    assert fast_writer._FAST  # the pinned mcap: the fast path is the one tested
    assert _write(FastWriter) == _write(Writer)


def test_finished_chunks_keep_their_index_as_bytes_not_records():
    out = io.BytesIO()
    w = FastWriter(out, chunk_size=1024, compression=CompressionType.NONE)
    w.start(profile="", library="test")
    sid = w.register_schema("s", "jsonschema", b"{}")
    channels = [w.register_channel(f"/t{i}", "json", sid) for i in range(12)]
    for k in range(600):
        w.add_message(channels[k % 12], 1000 + k, b'{"v": 1.0}', 1000 + k)
        if k % 50 == 49:
            w.flush()  # the recorder's once-a-second chunk
    held = w._Writer__chunk_indices  # type: ignore[attr-defined]
    assert len(held) > 12
    assert all(type(i) is fast_writer.PackedChunkIndex for i in held)
    assert sum(len(i.data) for i in held) / len(held) < 200  # 12 channels' offsets in bytes
    w.finish()


def _write_batches(batched: bool) -> bytes:
    """3000 messages (log time = publish time, some earlier than the one before) in batches
    of 1 to 40, chunks of 4 kB ending inside batches, a flush between two batches."""
    rng = random.Random(11)
    out = io.BytesIO()
    cls = FastWriter if batched else Writer
    w = cls(out, chunk_size=4096, compression=CompressionType.ZSTD, index_types=IndexType.ALL,
            use_statistics=True, repeat_schemas=True, repeat_channels=True, enable_crcs=True)
    w.start(profile="", library="test")
    sid = w.register_schema("s", "jsonschema", b"{}")
    channels = [w.register_channel(f"/t{i}", "json", sid) for i in range(4)]
    t, k = 1_000_000_000, 0
    while k < 3000:
        batch = []
        for _ in range(rng.randint(1, 40)):
            t += rng.choice((0, 1000, 2_000_000))
            batch.append((rng.choice(channels), t - rng.choice((0, 0, 5000)),
                          b'{"k": %d}' % k * rng.randint(1, 9), k))
            k += 1
        if batched:
            w.add_messages(batch)  # type: ignore[attr-defined]
        else:
            for cid, log_time, data, seq in batch:
                w.add_message(cid, log_time, data, log_time, seq)
        if 1500 <= k < 1540:
            w.flush()
    w.finish()
    return out.getvalue()


def test_a_batch_of_messages_is_byte_identical_to_the_stock_writer_one_by_one():
    assert _write_batches(True) == _write_batches(False)
