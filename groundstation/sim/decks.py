"""The deck drivers of the modelled firmware and which decks the simulated Crazyflie carries.

The firmware's ``deck`` param group is not a list of the attached decks: every deck driver
compiled into the build declares one read-only ``deck.bc<Name>`` param (``PARAM_UINT8 |
PARAM_RONLY``) that reads 1 once the driver has initialised, 0 otherwise. Clients index the
group by name without checking (cfclient's Lighthouse tab reads ``deck.bcLighthouse4``, its
flight tab ``bcFlow``, ``bcLoco``, ``bcDWM1000`` …, its LED-ring tab ``bcLedRing``), so a
group with only the mounted decks raises ``KeyError`` in them.

``DECK_DRIVERS`` is the default Crazyflie 2.x build of crazyflie-firmware 2025.02 (the release
the fake reports, ``crtp.ports.FIRMWARE_TAG``): the drivers whose Kconfig option defaults to
``y`` (``src/deck/drivers/src/Kconfig``), plus the Z-ranger v1 that the Flow deck option
selects, in the link order of ``src/deck/drivers/src/Kbuild``. Options that default to ``n``
(BigQuad, CPPM, GPS, servo, flapper, RPM, load cell, ACS37800, CPX on UART2, the test decks)
are not in that build, so their params are absent on a stock Crazyflie too.
"""

from __future__ import annotations

from dataclasses import dataclass

from groundstation.sim.crtp.toc import P_UINT8, ParamVar


@dataclass(frozen=True)
class DeckDriver:
    """One deck driver's ``deck`` param: its name, and whether the firmware marks it core."""

    param: str
    """``bc<Name>``: the name the driver registers (``DeckDriver.name`` in the firmware)."""
    deck: str
    """The product, for people."""
    core: bool = True


DECK_DRIVERS: tuple[DeckDriver, ...] = (
    DeckDriver("bcActiveMarker", "Active Marker deck"),
    DeckDriver("bcAI", "AI deck 1.1"),
    DeckDriver("bcBuzzer", "Buzzer deck"),
    DeckDriver("bcFlow", "Flow deck v1"),
    DeckDriver("bcFlow2", "Flow deck v2"),
    DeckDriver("bcLedRing", "LED-ring deck"),
    DeckDriver("bcLighthouse4", "Lighthouse positioning deck"),
    DeckDriver("bcDWM1000", "Loco positioning deck (deprecated name)"),
    DeckDriver("bcLoco", "Loco positioning deck"),
    DeckDriver("bcMultiranger", "Multi-ranger deck"),
    DeckDriver("bcOA", "Obstacle avoidance deck (obsolete)", core=False),
    DeckDriver("bcUSD", "Micro SD card deck"),
    DeckDriver("bcZRanger", "Z-ranger deck v1"),
    DeckDriver("bcZRanger2", "Z-ranger deck v2"),
)

MOUNTED: frozenset[str] = frozenset({"bcFlow2", "bcZRanger2", "bcMultiranger"})
"""The drivers that initialise on the simulated Crazyflie 2.1: the Flow deck v2 (whose driver
starts the Z-ranger v2 driver for its VL53L1x, so ``bcZRanger2`` reads 1 too) and the
Multi-ranger deck."""


def deck_params(mounted: frozenset[str] = MOUNTED) -> list[ParamVar]:
    """The ``deck`` group: one read-only ``uint8`` per compiled-in driver, 1 if mounted."""
    unknown = mounted - {d.param for d in DECK_DRIVERS}
    if unknown:
        raise ValueError(f"no deck driver named {', '.join(sorted(unknown))} in the firmware")
    return [
        ParamVar("deck", d.param, P_UINT8, int(d.param in mounted), readonly=True, core=d.core,
                 doc=f"1 if the {d.deck} was detected at boot")
        for d in DECK_DRIVERS
    ]
