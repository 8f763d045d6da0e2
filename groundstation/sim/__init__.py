"""The fake Crazyflie. Importing this package registers the ``sim://`` driver with cflib.

Sim-only API for tests and the recorder: ``get_vehicle(uri)`` returns the ``SimVehicle``
(ground truth via ``truth()``, lockstep stepping via ``advance()``, faults via ``.faults``).
"""

from __future__ import annotations

import cflib.crtp

from groundstation.sim import inner_loop, kernel_cache
from groundstation.sim.config import SimConfig, from_mapping, parse_sim_uri
from groundstation.sim.driver import SimDriver
from groundstation.sim.numba_start import without_blas_probe
from groundstation.sim.registry import get_vehicle, vehicle_for_uri
from groundstation.sim.vehicle import SimVehicle


def register() -> None:
    """Put the sim:// driver first in cflib's driver list (idempotent)."""
    if SimDriver not in cflib.crtp.CLASSES:
        cflib.crtp.CLASSES.insert(0, SimDriver)


register()
kernel_cache.invalidate_stale()  # before any kernel loads its cached code
with without_blas_probe():  # the kernels need no BLAS; numba's probe costs 0.3 s
    inner_loop.warm_up()

__all__ = [
    "SimConfig",
    "SimDriver",
    "SimVehicle",
    "from_mapping",
    "get_vehicle",
    "parse_sim_uri",
    "register",
    "vehicle_for_uri",
]
