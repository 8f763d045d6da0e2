"""Emulation of the Crazyflie firmware's onboard control: commander, PID cascade, planner,
supervisor and motor power distribution, in the firmware's own units (deg, deg/s, 16-bit
motor commands) and its legacy pitch sign (> 0 nose up)."""
