"""Recording file names: one file per flight, sortable by UTC start time, naming the mission.

``logs/2026-12-12T10-31-07_perch_fixed.mcap`` (docs/recording.md, the file). An unfinished
recording keeps the suffix ``.mcap.part``; a ``.part`` on disk therefore always means "not
finalised".
"""

from __future__ import annotations

import re
import time
from pathlib import Path

PART_SUFFIX = ".mcap.part"
FINAL_SUFFIX = ".mcap"


def mission_slug(name: str) -> str:
    slug = re.sub(r"[^A-Za-z0-9_-]+", "_", name.strip()).strip("_").lower()
    return slug[:60] or "flight"


def flight_stem(mission_name: str, start_ns: int) -> str:
    utc = time.strftime("%Y-%m-%dT%H-%M-%S", time.gmtime(start_ns // 1_000_000_000))
    return f"{utc}_{mission_slug(mission_name)}"


def unique_part_path(log_dir: Path, stem: str) -> Path:
    """A .part path that collides neither with another .part nor with a finished file."""
    candidate = stem
    n = 1
    while (log_dir / f"{candidate}{PART_SUFFIX}").exists() or (
        log_dir / f"{candidate}{FINAL_SUFFIX}"
    ).exists():
        n += 1
        candidate = f"{stem}-{n}"
    return log_dir / f"{candidate}{PART_SUFFIX}"


def final_path_for(part: Path) -> Path:
    name = part.name
    if name.endswith(PART_SUFFIX):
        name = name[: -len(PART_SUFFIX)] + FINAL_SUFFIX
    else:
        name = name + FINAL_SUFFIX
    return part.with_name(name)
