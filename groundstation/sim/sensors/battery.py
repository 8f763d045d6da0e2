"""The LiPo cell and the firmware's power-management states (pm_stm32f4.c;
docs/fake-crazyflie.md, the sensors)."""

from __future__ import annotations

import random

import numpy as np

from groundstation.sim import sensors_kernel as sk

PM_BATTERY = 0
PM_LOW_POWER = 3
PM_SHUTDOWN = 4
PM_LOW_VOLTAGE_V = 3.2
PM_CRITICAL_V = 3.0
_PM_TIMEOUT_S = 5.0

_LIPO_TABLE_V = sk.LIPO_TABLE_V
"""Firmware bat671723HS25C table: voltage at 0 %, 10 %, ..., 90 %."""


class Battery:
    """Single LiPo cell under load: V = OCV(SoC) - R*I + noise.

    I = 0.24 A + 7.4 A/N * total thrust while the motors spin (fit to Bitcraze's bench
    data), 0.05 A idle. This gives ~0.45 V of sag at hover, which matters because the
    firmware's thrust compensation and ``pm.vbat``-based tests see the loaded voltage.
    ``pm_state`` mirrors pm_stm32f4.c: low power after 5 s below the low threshold
    (recovers if the voltage comes back), shutdown after 5 s below critical (latched).
    Stepped at 100 Hz; the arithmetic is compiled (``sensors_kernel``), the fake's 100 Hz
    loop steps it there together with the flow deck.
    """

    __slots__ = ("_crit_since_s", "_low_since_s", "_rng", "_shutdown", "b")

    IDLE_CURRENT_A = sk.IDLE_CURRENT_A
    BASE_CURRENT_A = sk.BASE_CURRENT_A
    CURRENT_PER_THRUST_A_PER_N = sk.CURRENT_PER_THRUST_A_PER_N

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
        self.b = np.zeros(sk.N_B)
        """The cell's state, updated in place by the compiled step (``sensors_kernel.B_*``):
        state of charge, loaded voltage, capacity (A·s), resistance (Ω), noise (V)."""
        b = self.b
        b[sk.B_CAPACITY_AS] = capacity_ah * 3600.0
        b[sk.B_RESISTANCE] = resistance_ohm
        b[sk.B_SOC] = min(max(soc, 0.0), 1.0)
        b[sk.B_NOISE_V] = noise_v * noise_scale
        b[sk.B_VBAT] = self.ocv_v - resistance_ohm * self.IDLE_CURRENT_A
        self._low_since_s: float | None = None
        self._crit_since_s: float | None = None
        self._shutdown = False

    @property
    def soc(self) -> float:
        """State of charge, 0..1."""
        return self.b.item(sk.B_SOC)

    @property
    def ocv_v(self) -> float:
        """Open-circuit voltage: piecewise linear over the firmware table, 4.2 V full."""
        return sk.ocv_v(self.b.item(sk.B_SOC))

    @property
    def _noise_v(self) -> float:
        """The voltage noise's standard deviation (V), nominal times ``noise_scale``."""
        return self.b.item(sk.B_NOISE_V)

    @property
    def vbat_v(self) -> float:
        """Loaded terminal voltage (``pm.vbat``), noise included, as of the last step."""
        return self.b.item(sk.B_VBAT)

    def step(self, total_thrust_n: float, dt_s: float, extra_sag_v: float = 0.0) -> None:
        """Drain the cell for dt at the current this thrust draws and resample vbat.

        ``extra_sag_v`` lets scenarios model a tired or cold cell without a new class.
        """
        sk.battery_step(self.b, float(total_thrust_n), float(dt_s), float(extra_sag_v),
                        self._rng.gauss(0.0, 1.0))

    def level_percent(self) -> int:
        """``pm.batteryLevel``: pmBatteryChargeFromVoltage(vbat) * 10, on loaded voltage."""
        v = self.b.item(sk.B_VBAT)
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
        v = self.b.item(sk.B_VBAT)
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
