"""numba's start-up, without its probe for scipy's BLAS.

The first kernel numba loads pulls in ``numba.np.arraymath``, which checks at import whether
a BLAS is there for ``np.dot`` and friends by importing ``scipy.linalg.cython_blas``; scipy
is installed (cflib needs it), so that check imports ``scipy.linalg``: about 0.3 s of every
simulator start, a tenth of the time to a ``sim://`` flight's first setpoint. The fake's
kernels use no BLAS (their vectors are 3- and 4-element, written out), so
:func:`without_blas_probe` makes the probe fail fast while the kernels load: numba then
records "no BLAS" for this process, which only matters to numba code calling ``np.dot``,
``np.linalg`` and the like (it raises at compile time); scipy itself imports normally
afterwards.
"""

from __future__ import annotations

import sys
from collections.abc import Iterator
from contextlib import contextmanager

BLAS_MODULE = "scipy.linalg.cython_blas"


@contextmanager
def without_blas_probe() -> Iterator[None]:
    """Inside: importing :data:`BLAS_MODULE` raises ImportError, unless it (or numba's array
    maths, which probes it once) is already imported; afterwards it imports as usual."""
    if BLAS_MODULE in sys.modules or "numba.np.arraymath" in sys.modules:
        yield
        return
    sys.modules[BLAS_MODULE] = None  # type: ignore[assignment]  # the import system's "absent"
    try:
        yield
    finally:
        if sys.modules.get(BLAS_MODULE, 0) is None:
            del sys.modules[BLAS_MODULE]
