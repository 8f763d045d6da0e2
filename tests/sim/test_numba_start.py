"""The simulator's start skips numba's BLAS probe, and leaves scipy importable."""

from __future__ import annotations

import subprocess
import sys

CHECK = """
import sys
import groundstation.sim
from groundstation.sim.numba_start import BLAS_MODULE
assert "numba.np.arraymath" in sys.modules, "the kernels loaded numba's array maths"
assert BLAS_MODULE not in sys.modules, "the probe imported scipy's BLAS"
import scipy.linalg.cython_blas  # noqa: F401  (afterwards it imports as usual)
print("ok")
"""


def test_the_simulator_loads_without_scipys_blas_and_scipy_still_imports() -> None:
    out = subprocess.run([sys.executable, "-c", CHECK], capture_output=True, text=True,
                         timeout=120)
    assert out.returncode == 0 and out.stdout.strip() == "ok", out.stderr[-2000:]
