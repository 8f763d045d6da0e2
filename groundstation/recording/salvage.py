"""Salvage of unfinished recordings (``groundstation recover``).

An MCAP file is append-only, so a ``.part`` left by a crash is readable record by record up
to the last complete one (docs/recording.md, salvage). ``recover`` copies every schema, channel,
message, metadata and attachment it can read into a new, indexed file, adds a ``recovery``
metadata record that says what was kept and why the scan stopped, and moves the ``.part``
into ``corrupt/`` so that it is not offered again.
"""

from __future__ import annotations

import os
import shutil
from dataclasses import dataclass
from pathlib import Path

from mcap.records import Attachment, Channel, Message, Metadata, Schema
from mcap.stream_reader import StreamReader
from mcap.writer import CompressionType, IndexType, Writer

from groundstation import __version__
from groundstation.recording import naming


@dataclass
class RecoveryResult:
    source: Path
    output: Path
    messages: int
    channels: int
    stopped_because: str
    """``end of file`` when the scan reached the end cleanly, else the error that stopped it."""


def find_leftovers(log_dir: str | Path) -> list[Path]:
    """Unfinished recordings in a log folder, oldest first."""
    d = Path(log_dir)
    if not d.is_dir():
        return []
    return sorted(p for p in d.glob(f"*{naming.PART_SUFFIX}") if p.is_file())


def _output_path(part: Path) -> Path:
    final = naming.final_path_for(part)
    if not final.exists():
        return final
    return final.with_name(final.name[: -len(naming.FINAL_SUFFIX)] + ".recovered.mcap")


def recover(part: str | Path, move_source: bool = True) -> RecoveryResult:
    """Rewrite ``part`` into a finished ``.mcap``; raises ValueError if nothing is readable."""
    src = Path(part)
    if not src.is_file():
        raise ValueError(f"{src}: no such file")
    out = _output_path(src)
    tmp = out.with_name(out.name + ".tmp")
    schemas: dict[int, int] = {}
    channels: dict[int, int] = {}
    messages = 0
    stopped = "end of file"
    with open(src, "rb") as f_in, open(tmp, "wb") as f_out:
        writer = Writer(f_out, compression=CompressionType.ZSTD, index_types=IndexType.ALL)
        writer.start(profile="", library=f"groundstation/{__version__} recover")
        try:
            for record in StreamReader(f_in, skip_magic=False).records:
                if isinstance(record, Schema):
                    if record.id not in schemas:
                        schemas[record.id] = writer.register_schema(
                            record.name, record.encoding, record.data
                        )
                elif isinstance(record, Channel):
                    if record.id not in channels:
                        channels[record.id] = writer.register_channel(
                            record.topic, record.message_encoding,
                            schemas.get(record.schema_id, 0), dict(record.metadata),
                        )
                elif isinstance(record, Message):
                    cid = channels.get(record.channel_id)
                    if cid is not None:
                        writer.add_message(
                            cid, record.log_time, record.data, record.publish_time,
                            record.sequence,
                        )
                        messages += 1
                elif isinstance(record, Metadata):
                    writer.add_metadata(record.name, dict(record.metadata))
                elif isinstance(record, Attachment):
                    writer.add_attachment(
                        record.create_time, record.log_time, record.name, record.media_type,
                        record.data,
                    )
        except Exception as exc:  # the truncated tail: EndOfFile, struct.error, bad lengths …
            stopped = f"{type(exc).__name__}: {exc}" if str(exc) else type(exc).__name__
        if not channels:
            f_out.close()
            tmp.unlink(missing_ok=True)
            raise ValueError(f"{src}: nothing recoverable ({stopped})")
        writer.add_metadata(
            "recovery",
            {"source": src.name, "messages_kept": str(messages),
             "channels_kept": str(len(channels)), "stopped_because": stopped,
             "tool": f"groundstation {__version__}"},
        )
        writer.finish()
        f_out.flush()
        os.fsync(f_out.fileno())
    os.replace(tmp, out)
    if move_source:
        corrupt = src.parent / "corrupt"
        corrupt.mkdir(exist_ok=True)
        shutil.move(str(src), corrupt / src.name)
    return RecoveryResult(src, out, messages, len(channels), stopped)
