"""Where ``review --png`` and ``--csv`` write, checked before any work is done.

The rule (as ``ffmpeg`` or ``cp -n`` keep it): an existing file is never overwritten
without ``--force``. ``--png FILE`` refuses an existing FILE; ``--csv DIR`` takes a
directory (created, parents too) and refuses one that already holds any CSV it would write.
Every problem is an :class:`OutputPathError`, one line naming the option and the path.
"""

from __future__ import annotations

import os
from collections.abc import Iterable
from pathlib import Path


class OutputPathError(ValueError):
    """An output path that cannot or must not be written (one line, for exit 2)."""


def _creatable_dir(path: Path, option: str, given: Path | None = None) -> None:
    """``path`` is a directory, or can be made one: its nearest existing ancestor is a
    writable directory (``given``: the path the option named, for the message)."""
    given = path if given is None else given
    here = path
    while not here.exists():
        if here.parent == here:
            break
        here = here.parent
    if not here.is_dir():
        raise OutputPathError(f"{option} {given}: {here} is not a directory")
    if not os.access(here, os.W_OK | os.X_OK):
        raise OutputPathError(f"{option} {given}: {here} is not writable")


def check_png(path: Path, force: bool = False) -> None:
    """``--png FILE``: a file that does not exist (or ``force``) in a directory that exists
    or can be made."""
    if path.is_dir():
        raise OutputPathError(f"--png {path}: is a directory (give a file name, e.g. "
                              f"{path / 'flight.png'})")
    if path.exists() and not force:
        raise OutputPathError(f"--png {path}: exists (--force overwrites it)")
    _creatable_dir(path.parent, "--png", path)


def check_csv_dir(path: Path, names: Iterable[str], force: bool = False) -> None:
    """``--csv DIR``: a directory (or one that can be made) holding none of ``names`` (the
    CSV file names it would write), unless ``force``."""
    if path.exists() and not path.is_dir():
        raise OutputPathError(f"--csv {path}: is a file; --csv takes a directory (one CSV "
                              "per topic goes in it)")
    _creatable_dir(path, "--csv")
    if force or not path.is_dir():
        return
    there = sorted(n for n in names if (path / n).exists())
    if there:
        shown = ", ".join(there[:3]) + (f" and {len(there) - 3} more" if len(there) > 3 else "")
        raise OutputPathError(f"--csv {path}: already holds {shown} (--force overwrites)")


def write_error(option: str, path: Path, exc: OSError) -> OutputPathError:
    """A write that failed anyway (a full disk, a race): as one line."""
    return OutputPathError(f"{option} {path}: cannot write: {exc.strerror or exc}")
