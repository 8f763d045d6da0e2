"""Salvage of unfinished or damaged recordings (``groundstation recover``): only ever a new file.

- A **complete** recording (MCAP magic at both ends and a readable summary) is left as it is,
  byte for byte: nothing is written, the result says ``already complete``. ``recover logs/*``
  on a folder of good flights therefore changes nothing.
- An unfinished ``.mcap.part`` (a crash, a full disk) or a damaged ``.mcap`` is read record by
  record and every schema, channel, message, metadata record and attachment that can be read
  is copied into a **new** indexed file beside it (``X.mcap`` for ``X.mcap.part``, else
  ``X.recovered.mcap``; ``-2``, ``-3`` … if that exists), written as a temporary file, fsynced
  and renamed. A damaged chunk (a CRC or decompression error) costs that chunk only: the scan
  goes on at the next record, or at the next readable chunk when a record's length itself is
  garbage. A ``recovery`` metadata record says what was kept and lost.
- The source is never changed. A salvaged ``.part`` is then moved into ``corrupt/`` beside it
  (so that it is not offered again) by a copy, fsynced and compared, before the original is
  removed; ``move_source=False`` leaves it; a damaged ``.mcap`` always stays where it is.
"""

from __future__ import annotations

import contextlib
import io
import mmap
import os
import shutil
import struct
import zlib
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

from mcap.data_stream import ReadDataStream
from mcap.opcode import Opcode
from mcap.reader import make_reader
from mcap.records import Attachment, Channel, Chunk, Message, Metadata, Schema
from mcap.writer import CompressionType, IndexType, Writer

from groundstation import __version__
from groundstation.recording import naming
from groundstation.recording.durability import fsync_dir

MAGIC = b"\x89MCAP0\r\n"
_HEADER = struct.Struct("<BQ")
"""A record's opcode and length."""
ALREADY_COMPLETE = "already complete"
END_OF_FILE = "end of file"


@dataclass
class RecoveryResult:
    source: Path
    output: Path | None
    """The new file; None when nothing was written (``complete``)."""
    messages: int
    channels: int
    stopped_because: str
    """``end of file`` when the scan reached the end cleanly, ``already complete`` for a
    finished file, else the error that ended the scan (a truncated tail)."""
    chunks_lost: int = 0
    """Chunks that could not be read (CRC, decompression, garbage) and were skipped."""
    moved_to: Path | None = None
    """Where the salvaged ``.part`` went (``corrupt/``); None: it stayed."""

    @property
    def complete(self) -> bool:
        """The source was a complete recording: nothing was done."""
        return self.stopped_because == ALREADY_COMPLETE

    def line(self) -> str:
        """One line for the operator: what was written, what was kept, lost and moved."""
        if self.complete:
            return f"{self.source}: already complete; left untouched"
        scan = ("complete scan" if self.stopped_because == END_OF_FILE
                else f"scan stopped at {self.stopped_because}")
        lost = f", {self.chunks_lost} damaged chunk(s) skipped" if self.chunks_lost else ""
        where = (f"source moved to {self.moved_to}" if self.moved_to is not None
                 else "source left in place")
        return (f"{self.source} -> {self.output}: {self.messages} messages on "
                f"{self.channels} channels ({scan}{lost}); {where}")


def find_leftovers(log_dir: str | Path) -> list[Path]:
    """Unfinished recordings in a log folder, oldest first."""
    d = Path(log_dir)
    if not d.is_dir():
        return []
    return sorted(p for p in d.glob(f"*{naming.PART_SUFFIX}") if p.is_file())


def is_complete(path: Path) -> bool:
    """MCAP magic at both ends and a summary the mcap reader reads."""
    try:
        size = path.stat().st_size
        if size < 2 * len(MAGIC):
            return False
        with open(path, "rb") as f:
            if f.read(len(MAGIC)) != MAGIC:
                return False
            f.seek(size - len(MAGIC))
            if f.read(len(MAGIC)) != MAGIC:
                return False
            f.seek(0)
            return make_reader(f).get_summary() is not None
    except Exception:  # the mcap reader's errors on a garbage footer or summary
        return False


def _free(path: Path) -> Path:
    """``path``, or ``<stem>-2.mcap``, ``-3`` … : a name nothing has."""
    if not path.exists():
        return path
    stem = path.name[: -len(naming.FINAL_SUFFIX)]
    n = 2
    while (candidate := path.with_name(f"{stem}-{n}{naming.FINAL_SUFFIX}")).exists():
        n += 1
    return candidate


def _output_path(src: Path) -> Path:
    if src.name.endswith(naming.PART_SUFFIX):
        final = naming.final_path_for(src)
        if not final.exists():
            return final
        stem = final.name[: -len(naming.FINAL_SUFFIX)]
    elif src.name.endswith(naming.FINAL_SUFFIX):
        stem = src.name[: -len(naming.FINAL_SUFFIX)]
    else:
        stem = src.name
    return _free(src.with_name(f"{stem}.recovered{naming.FINAL_SUFFIX}"))


def recover(part: str | Path, move_source: bool = True) -> RecoveryResult:
    """Salvage ``part`` into a new finished ``.mcap`` (see the module doc); a complete file is
    left untouched (``result.complete``). Raises ValueError (one line, naming the file) for
    a missing file, a folder, a file that is not MCAP or one with nothing readable."""
    src = Path(part)
    try:
        return _recover(src, move_source)
    except OSError as exc:  # unreadable source, unwritable folder
        raise ValueError(f"{src}: {exc.strerror or exc}") from None


def _recover(src: Path, move_source: bool) -> RecoveryResult:
    if src.is_dir():
        raise ValueError(f"{src}: is a directory, not a recording")
    if not src.is_file():
        raise ValueError(f"{src}: no such file")
    with open(src, "rb") as f:
        head = f.read(len(MAGIC))
    if head != MAGIC:
        raise ValueError(f"{src}: not an MCAP recording (wrong magic bytes)")
    if is_complete(src):
        return RecoveryResult(src, None, 0, 0, ALREADY_COMPLETE)
    out = _output_path(src)
    tmp = out.with_name(out.name + ".tmp")
    try:
        result = _salvage(src, tmp)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    os.replace(tmp, out)
    fsync_dir(out.parent)
    result.output = out
    if move_source and src.name.endswith(naming.PART_SUFFIX):
        result.moved_to = _move_by_copy(src, src.parent / "corrupt")
    return result


def _salvage(src: Path, tmp: Path) -> RecoveryResult:
    schemas: dict[int, int] = {}
    channels: dict[int, int] = {}
    messages = 0
    scan = _Scan()
    with open(src, "rb") as f_in, open(tmp, "wb") as f_out:
        writer = Writer(f_out, compression=CompressionType.ZSTD, index_types=IndexType.ALL)
        writer.start(profile="", library=f"groundstation/{__version__} recover")
        size = os.fstat(f_in.fileno()).st_size
        with mmap.mmap(f_in.fileno(), size, access=mmap.ACCESS_READ) as data:
            for record in scan.records(data):
                if isinstance(record, Schema):
                    if record.id not in schemas:
                        schemas[record.id] = writer.register_schema(
                            record.name, record.encoding, record.data)
                elif isinstance(record, Channel):
                    if record.id not in channels:
                        channels[record.id] = writer.register_channel(
                            record.topic, record.message_encoding,
                            schemas.get(record.schema_id, 0), dict(record.metadata))
                elif isinstance(record, Message):
                    cid = channels.get(record.channel_id)
                    if cid is not None:
                        writer.add_message(cid, record.log_time, record.data,
                                           record.publish_time, record.sequence)
                        messages += 1
                elif isinstance(record, Metadata):
                    writer.add_metadata(record.name, dict(record.metadata))
                elif isinstance(record, Attachment):
                    writer.add_attachment(record.create_time, record.log_time, record.name,
                                          record.media_type, record.data)
        if not channels:
            raise ValueError(f"{src}: nothing recoverable ({scan.stopped})")
        writer.add_metadata("recovery", {
            "source": src.name, "messages_kept": str(messages),
            "channels_kept": str(len(channels)), "chunks_lost": str(scan.chunks_lost),
            "stopped_because": scan.stopped, "tool": f"groundstation {__version__}"})
        writer.finish()
        f_out.flush()
        os.fsync(f_out.fileno())
    return RecoveryResult(src, None, messages, len(channels), scan.stopped, scan.chunks_lost)


_RECORDS = {Opcode.SCHEMA: Schema, Opcode.CHANNEL: Channel, Opcode.METADATA: Metadata,
            Opcode.ATTACHMENT: Attachment}


class _Scan:
    """The records of an MCAP byte string, chunks opened, damage skipped."""

    def __init__(self) -> None:
        self.chunks_lost = 0
        self.stopped = END_OF_FILE

    def records(self, data: mmap.mmap | bytes) -> Iterator[object]:
        size = len(data)
        pos = len(MAGIC)
        while pos < size:
            if pos + _HEADER.size > size:
                self.stopped = f"truncated record header at byte {pos}"
                return
            opcode, length = _HEADER.unpack_from(data, pos)
            body_start, end = pos + _HEADER.size, pos + _HEADER.size + length
            if opcode == Opcode.FOOTER or (opcode == Opcode.DATA_END and end <= size):
                return
            if end > size or opcode not in _KNOWN:
                nxt = _next_chunk(data, pos + 1)
                if nxt is None:
                    self.stopped = (f"truncated record at byte {pos}" if opcode in _KNOWN
                                    else f"unreadable data from byte {pos}")
                    return
                self.chunks_lost += 1
                pos = nxt
                continue
            body = data[body_start:end]
            if opcode == Opcode.CHUNK:
                inner = _chunk_records(body)
                if inner is None:
                    self.chunks_lost += 1
                else:
                    yield from _inner(inner)
            elif opcode == Opcode.MESSAGE:
                with contextlib.suppress(Exception):
                    yield Message.read(ReadDataStream(io.BytesIO(body)), length)
            elif opcode in _RECORDS:
                with contextlib.suppress(Exception):
                    yield _RECORDS[opcode].read(ReadDataStream(io.BytesIO(body)))
            pos = end


_KNOWN = {int(op) for op in Opcode}


def _chunk_records(body: bytes) -> bytes | None:
    """A chunk's decompressed records, or None if it is damaged (CRC, compression)."""
    try:
        chunk = Chunk.read(ReadDataStream(io.BytesIO(body)))
        if chunk.compression == "zstd":
            import zstandard

            records = zstandard.ZstdDecompressor().decompress(
                chunk.data, max_output_size=chunk.uncompressed_size)
        elif chunk.compression == "":
            records = chunk.data
        elif chunk.compression == "lz4":
            import lz4.frame  # type: ignore[import-not-found]

            records = lz4.frame.decompress(chunk.data)
        else:
            return None
        if chunk.uncompressed_crc and zlib.crc32(records) != chunk.uncompressed_crc:
            return None
        return bytes(records)
    except Exception:  # garbage lengths, zstd errors
        return None


def _inner(records: bytes) -> Iterator[object]:
    pos, size = 0, len(records)
    while pos + _HEADER.size <= size:
        opcode, length = _HEADER.unpack_from(records, pos)
        end = pos + _HEADER.size + length
        if end > size:
            return
        body = records[pos + _HEADER.size:end]
        try:
            if opcode == Opcode.MESSAGE:
                yield Message.read(ReadDataStream(io.BytesIO(body)), length)
            elif opcode in (Opcode.SCHEMA, Opcode.CHANNEL):
                yield _RECORDS[opcode].read(ReadDataStream(io.BytesIO(body)))
        except Exception:  # a record the CRC did not cover (no CRC written): skip it
            pass
        pos = end


def _next_chunk(data: mmap.mmap | bytes, start: int) -> int | None:
    """The offset of the next chunk record from ``start`` that opens cleanly, or None."""
    size = len(data)
    pos = start
    while True:
        pos = data.find(bytes([Opcode.CHUNK]), pos)
        if pos < 0 or pos + _HEADER.size > size:
            return None
        _, length = _HEADER.unpack_from(data, pos)
        end = pos + _HEADER.size + length
        if end <= size and _chunk_records(data[pos + _HEADER.size:end]) is not None:
            return pos
        pos += 1


def _move_by_copy(src: Path, folder: Path) -> Path:
    """Copy ``src`` into ``folder`` (a free name), fsync it, compare it, then remove ``src``:
    a failure at any point leaves ``src`` where it was."""
    folder.mkdir(exist_ok=True)
    dest = folder / src.name
    n = 2
    while dest.exists():
        dest = folder / f"{src.name}.{n}"
        n += 1
    shutil.copyfile(src, dest)
    with open(dest, "rb+") as f:
        os.fsync(f.fileno())
    if not _same_bytes(src, dest):
        dest.unlink(missing_ok=True)
        raise ValueError(f"{src}: the copy into {folder}/ differs; the .part is left in place")
    fsync_dir(folder)
    src.unlink()
    return dest


def _same_bytes(a: Path, b: Path, block: int = 1 << 20) -> bool:
    if a.stat().st_size != b.stat().st_size:
        return False
    with open(a, "rb") as fa, open(b, "rb") as fb:
        while True:
            x, y = fa.read(block), fb.read(block)
            if x != y:
                return False
            if not x:
                return True
