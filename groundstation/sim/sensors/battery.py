"""The LiPo cell and the firmware's power-management states (pm_stm32f4.c;
docs/fake-crazyflie.md, the sensors)."""

from __future__ import annotations

import random

PM_BATTERY = 0
PM_LOW_POWER = 3
PM_SHUTDOWN = 4
PM_LOW_VOLTAGE_V = 3.2
PM_CRITICAL_V = 3.0
_PM_TIMEOUT_S = 5.0

_LIPO_TABLE_V = (3.00, 3.78, 3.83, 3.87, 3.89, 3.92, 3.96, 4.00, 4.04, 4.10)
"""Firmware bat671723HS25C table: voltage at 0 %, 10 %, ..., 90 %."""
_OCV_TABLE_V = (*_LIPO_TABLE_V, 4.20)
"""OCV at SoC 0.0, 0.1, ..., 1.0: the firmware table extended with 4.2 V when full."""


class Battery:
    """Single LiPo cell under load: V = OCV(SoC) - R*I + noise.

    I = 0.24 A + 7.4 A/N * total thrust while the motors spin (fit to Bitcraze's bench
    data), 0.05 A idle. This gives ~0.45 V of sag at hover, which matters because the
    firmware's thrust compensation and ``pm.vbat``-based tests see the loaded voltage.
    ``pm_state`` mirrors pm_stm32f4.c: low power after 5 s below the low threshold
    (recovers if the voltage comes back), shutdown after 5 s below critical (latched).
    Called at 1 kHz.
    """

    __slots__ = (
        "_capacity_as",
        "_crit_since_s",
        "_low_since_s",
        "_noise_v",
        "_resistance_ohm",
        "_rng",
        "_shutdown",
        "_soc",
        "_vbat_v",
    )

    IDLE_CURRENT_A = 0.05
    BASE_CURRENT_A = 0.24
    CURRENT_PER_THRUST_A_PER_N = 7.4

    def __init__(
        self,
        rng: random.Random,
        capacity_ah: float = 0.25,
        resistance_ohm: float = 0.18,
        soc: float = 1.0,
        noise_v: float = 0.01,
        noise_scale: float = 1.0,
    ) -> None:
        """``noise_scale`` multiplies the voltage noise ``noise_v``; 1 = nominal."""
        self._rng = rng
        self._capacity_as = capacity_ah * 3600.0
        self._resistance_ohm = resistance_ohm
        self._soc = min(max(soc, 0.0), 1.0)
        self._noise_v = noise_v * noise_scale
        self._vbat_v = self.ocv_v - resistance_ohm * self.IDLE_CURRENT_A
        self._low_since_s: float | None = None
        self._crit_since_s: float | None = None
        self._shutdown = False

    @property
    def soc(self) -> float:
        """State of charge, 0..1."""
        return self._soc

    @property
    def ocv_v(self) -> float:
        """Open-circuit voltage: piecewise linear over the firmware table, 4.2 V full."""
        s10 = self._soc * 10.0
        i = int(s10)
        if i >= 10:
            return _OCV_TABLE_V[10]
        v0 = _OCV_TABLE_V[i]
        return v0 + (_OCV_TABLE_V[i + 1] - v0) * (s10 - i)

    @property
    def vbat_v(self) -> float:
        """Loaded terminal voltage (``pm.vbat``), noise included, as of the last step."""
        return self._vbat_v

    def step(self, total_thrust_n: float, dt_s: float, extra_sag_v: float = 0.0) -> None:
        """Drain the cell for dt at the current this thrust draws and resample vbat.

        ``extra_sag_v`` lets scenarios model a tired or cold cell without a new class.
        """
        if total_thrust_n > 0.0:
            current_a = self.BASE_CURRENT_A + self.CURRENT_PER_THRUST_A_PER_N * total_thrust_n
        else:
            current_a = self.IDLE_CURRENT_A
        soc = self._soc - current_a * dt_s / self._capacity_as
        self._soc = soc if soc > 0.0 else 0.0
        self._vbat_v = (
            self.ocv_v
            - self._resistance_ohm * current_a
            - extra_sag_v
            + self._rng.gauss(0.0, self._noise_v)
        )

    def level_percent(self) -> int:
        """``pm.batteryLevel``: pmBatteryChargeFromVoltage(vbat) * 10, on loaded voltage."""
        v = self._vbat_v
        if v < _LIPO_TABLE_V[0]:
            return 0
        if v > _LIPO_TABLE_V[9]:
            return 90
        charge = 0
        while v > _LIPO_TABLE_V[charge]:
            charge += 1
        return charge * 10

    def pm_state(self, low_voltage_v: float, critical_v: float, now_s: float) -> int:
        """``pm.state``: 0 battery, 3 low power, 4 shutdown (5 s persistence each).

        Like the firmware, the "since" timestamps are refreshed whenever the voltage is
        above the threshold at a call, so the caller's call rate is the polling rate
        (the firmware polls every 100 ms).
        """
        if self._shutdown:
            return PM_SHUTDOWN
        v = self._vbat_v
        if self._low_since_s is None or v > low_voltage_v:
            self._low_since_s = now_s
        if self._crit_since_s is None or v > critical_v:
            self._crit_since_s = now_s
        if now_s - self._crit_since_s > _PM_TIMEOUT_S:
            self._shutdown = True
            return PM_SHUTDOWN
        if now_s - self._low_since_s > _PM_TIMEOUT_S:
            return PM_LOW_POWER
        return PM_BATTERY
