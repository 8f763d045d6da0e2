"""What the simulated firmware does when the host writes one of these params.

Bound to the param table in ``toc_definitions`` (``on_set``), each called with the new value.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from groundstation.sim import inner_loop as il
from groundstation.sim.firmware.paper_attitude import CONTROLLER_PAPER, PaperAttitude

if TYPE_CHECKING:
    from groundstation.sim.vehicle import SimVehicle


def reset_estimation(v: SimVehicle, value: float) -> None:
    """``kalman.resetEstimation``: restart the estimator at ``kalman.initial*``."""
    if value:
        gp = v.get_param
        v.estimator.reset(
            gp("kalman.initialX"),
            gp("kalman.initialY"),
            gp("kalman.initialZ"),
            gp("kalman.initialYaw"),
        )
        v.est = v.estimator.output()


def stabilizer_stop(v: SimVehicle, value: float) -> None:
    """``stabilizer.stop``: an emergency stop."""
    if value:
        v._emergency_stop("stabilizer.stop param")


def controller_select(v: SimVehicle, value: float) -> None:
    """``stabilizer.controller``: 1 (and any firmware value) selects the firmware PID, 7 the
    paper's attitude laws."""
    if int(value) == CONTROLLER_PAPER:
        if v.onboard is None:
            v.onboard = PaperAttitude(v.profile)
            v.onboard.reset(v.estimator.attitude_rad()[2])
        v._mot[il.MOT_DIRECT] = 1.0
    else:
        v.onboard = None
        v._mot[il.MOT_DIRECT] = 0.0


def reboot(v: SimVehicle, value: float) -> None:
    """``sim.reboot``: a simulated power cycle; the params stored in the simulated EEPROM
    (``persistent_store``) come back with their stored values, as the firmware loads them at
    boot."""
    if value:
        v.params.toc.params[v._param_index["sim.reboot"]].value = 0
        v.reboot()
        for p in v.params.toc.params:
            if p.stored is not None and p.stored != p.value:
                v.set_param(p.full_name, p.stored)


def task_dump(v: SimVehicle, value: float) -> None:
    """``system.taskDump``: the firmware prints its FreeRTOS task list; the fake has none."""
    if value:
        v._console("SYS: task dump: the simulated firmware runs no FreeRTOS tasks\n")


def assert_info(v: SimVehicle, value: float) -> None:
    """``system.assertInfo``: the firmware prints the last assert kept across a reset."""
    if value:
        v._console("SYS: No assert information found\n")


def storage_stats(v: SimVehicle, value: float) -> None:
    """``system.storageStats``: the firmware prints its EEPROM storage's use; the fake, how
    many params its simulated EEPROM holds (lost when the simulator exits)."""
    if value:
        n = sum(p.stored is not None for p in v.params.toc.params)
        v._console(f"STORAGE: {n} persistent params stored (simulated, in memory)\n")


def health_test(v: SimVehicle, test: str, value: float) -> None:
    """``health.startPropTest`` / ``health.startBatTest``: the firmware spins the motors and
    measures; the fake does not simulate the tests (``health.motorPass``, ``batteryPass``
    stay 0, as before a test on hardware)."""
    if value:
        v._console(f"HEALTH: the {test} test is not simulated\n")


def not_simulated(v: SimVehicle, name: str, why: str, value: float) -> None:
    """A param the fake keeps and reads back but cannot honour: a non-zero write is said on
    the console, so that a tuning session does not believe it changed the flight."""
    if value:
        v._console(f"SIM: {name} = {value:g} is kept but has no effect: {why}\n")
