"""Reading recordings back, for review, plots and tests: decoded messages by topic and time
window, and per-topic columns as numpy arrays."""

from __future__ import annotations

from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import orjson
from mcap.reader import make_reader

from groundstation.recording import naming


class PartialRecordingError(ValueError):
    """The file was never finished (a crash): run ``groundstation recover`` on it."""


@dataclass(frozen=True)
class Sample:
    """One message: ``data`` decoded from JSON; a channel in another encoding (``/scene`` is
    protobuf) gives ``data`` {} and its bytes in ``raw``."""

    topic: str
    log_time_ns: int
    data: dict[str, Any]
    raw: bytes = b""


def _flatten(prefix: str, value: Any, out: dict[str, Any]) -> None:
    if isinstance(value, dict):
        for key, item in value.items():
            _flatten(f"{prefix}.{key}" if prefix else key, item, out)
    elif isinstance(value, bool | int | float):
        out[prefix] = value


class FlightLog:
    """One finished recording (``.mcap``)."""

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        if self.path.name.endswith(naming.PART_SUFFIX):
            raise PartialRecordingError(
                f"{self.path}: unfinished recording; run `groundstation recover {self.path}`"
            )
        self._file = open(self.path, "rb")  # noqa: SIM115 - closed in close()
        self._reader = make_reader(self._file)
        try:
            self._summary = self._reader.get_summary()
        except Exception as exc:
            self._file.close()
            raise PartialRecordingError(
                f"{self.path}: no readable summary ({type(exc).__name__}); "
                f"run `groundstation recover {self.path}`"
            ) from None
        if self._summary is None:
            self._file.close()
            raise PartialRecordingError(f"{self.path}: no summary; run `groundstation recover`")

    def close(self) -> None:
        self._file.close()

    def __enter__(self) -> FlightLog:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    @property
    def summary(self) -> Any:
        return self._summary

    def topics(self) -> dict[str, str]:
        """Topic → schema name."""
        s = self._summary
        return {
            ch.topic: (s.schemas[ch.schema_id].name if ch.schema_id in s.schemas else "")
            for ch in s.channels.values()
        }

    def message_counts(self) -> dict[str, int]:
        s = self._summary
        counts = s.statistics.channel_message_counts if s.statistics else {}
        return {ch.topic: counts.get(cid, 0) for cid, ch in s.channels.items()}

    def metadata(self) -> dict[str, dict[str, str]]:
        return {m.name: dict(m.metadata) for m in self._reader.iter_metadata()}

    def attachments(self) -> dict[str, bytes]:
        return {a.name: a.data for a in self._reader.iter_attachments()}

    def messages(
        self,
        topics: str | Iterable[str] | None = None,
        start_ns: int | None = None,
        end_ns: int | None = None,
    ) -> Iterator[Sample]:
        """Decoded messages in log-time order, ``start_ns`` ≤ t < ``end_ns``."""
        for _schema, channel, message in self._reader.iter_messages(
            topics=topics, starting_at=start_ns, ending_before=end_ns, log_time_order=True
        ):
            if channel.message_encoding == "json":
                yield Sample(channel.topic, message.log_time, orjson.loads(message.data))
            else:
                yield Sample(channel.topic, message.log_time, {}, bytes(message.data))

    def columns(self, topic: str) -> dict[str, np.ndarray]:
        """Every numeric field of a topic as an array (nested keys joined with '.'), plus
        ``log_time_ns``. Fields missing in some messages are NaN there."""
        rows: list[dict[str, Any]] = []
        times: list[int] = []
        for sample in self.messages(topic):
            flat: dict[str, Any] = {}
            _flatten("", sample.data, flat)
            rows.append(flat)
            times.append(sample.log_time_ns)
        keys: dict[str, None] = {}
        for row in rows:
            keys.update(dict.fromkeys(row))
        out = {"log_time_ns": np.array(times, dtype=np.int64)}
        for key in keys:
            out[key] = np.array([row.get(key, np.nan) for row in rows], dtype=np.float64)
        return out
