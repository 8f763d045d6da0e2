"""Keep numba's on-disk cache of the fake's kernels consistent with their sources.

numba (``@njit(cache=True)``) keys a cached kernel on its own source file's modification time
and size only. The fake's kernels call each other across files and compile in constants from
other modules (``inner_loop`` → ``physics_kernel``, ``sensors_kernel``, ``estimator_kernel``;
``estimator_kernel`` → ``estimator_state_kernel``, ``sensors_kernel``,
``sensors.conventions``): an edit to one of those
leaves the callers' cached machine code stale, and the fake would silently run the old
formula. :func:`invalidate_stale` fingerprints every file in :data:`KERNEL_SOURCES` and, when
the fingerprint differs from the one the cache was built with, removes the cached kernels of
all of them before the first call compiles or loads anything; numba then rebuilds them once
(about 5 s of CPU) and the new fingerprint is stored beside them.

It handles numba's default cache location (the package's ``__pycache__``) and a
``NUMBA_CACHE_DIR``; a cache it cannot write is left to numba (which then does not cache).
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

SIM_DIR = Path(__file__).resolve().parent
KERNEL_SOURCES: tuple[str, ...] = (
    "inner_loop.py",
    "physics_kernel.py",
    "sensors_kernel.py",
    "estimator_state_kernel.py",
    "estimator_kernel.py",
    "sensors/conventions.py",
)
"""The kernels' files and the files whose constants they compile in, relative to the
package."""
FINGERPRINT_NAME = "kernels.fingerprint"


def fingerprint(sim_dir: Path = SIM_DIR) -> str:
    """SHA-256 over the kernel sources' names and bytes."""
    h = hashlib.sha256()
    for name in KERNEL_SOURCES:
        h.update(name.encode())
        h.update((sim_dir / name).read_bytes())
    return h.hexdigest()


def cache_dirs(sim_dir: Path = SIM_DIR) -> list[Path]:
    """Where numba keeps the kernels' cache files: ``__pycache__`` next to each source, or
    under ``$NUMBA_CACHE_DIR``."""
    custom = os.environ.get("NUMBA_CACHE_DIR")
    if custom:
        root = Path(custom)
        return sorted({p.parent for p in root.rglob("*_kernel.*.nbi")}
                      | {p.parent for p in root.rglob("inner_loop.*.nbi")})
    return sorted({(sim_dir / name).parent / "__pycache__" for name in KERNEL_SOURCES})


def invalidate_stale(sim_dir: Path = SIM_DIR) -> bool:
    """Remove the kernels' cached code if any kernel source changed since it was built;
    True when something was removed."""
    current = fingerprint(sim_dir)
    stamp = sim_dir / "__pycache__" / FINGERPRINT_NAME
    try:
        if stamp.read_text(encoding="ascii").strip() == current:
            return False
    except OSError:
        pass
    stems = [Path(name).stem for name in KERNEL_SOURCES]
    removed = False
    for folder in cache_dirs(sim_dir):
        for stem in stems:
            for path in [*folder.glob(f"{stem}.*.nbi"), *folder.glob(f"{stem}.*.nbc")]:
                try:
                    path.unlink()
                    removed = True
                except OSError:
                    pass
    try:
        stamp.parent.mkdir(exist_ok=True)
        stamp.write_text(current + "\n", encoding="ascii")
    except OSError:
        pass
    return removed
