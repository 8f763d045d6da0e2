"""The perch's pitch reference: a minimum-jerk ramp to θ_d that follows a smooth target."""

from __future__ import annotations

RAMP_S = 0.4
"""Duration of the pitch ramp to a new θ_d, s: the onboard attitude loop settles a step in
0.3–0.5 s, so a faster ramp is not tracked and a slower one only adds lag."""

MAX_TILT_DEG = 58.0
"""Pitch limit in the perch, deg: below the firmware's 60° tumble rule (docs/perch-physics.md,
the tumble rule)."""

SMOOTH_STEP_RAD = 0.08
"""Largest change of the θ target per update that counts as a smooth reference, not a jump:
a 1 rad minimum-jerk ramp over 0.4 s moves at most 0.047 rad per 10 ms tick."""


class PitchRamp:
    """θ_d(t) from θ0 to θ1 in T seconds, with its first two derivatives (feed-forward).

    Minimum-jerk 10τ³ − 15τ⁴ + 6τ⁵ has zero velocity and acceleration at both ends, so the
    attitude loop is not kicked.
    """

    __slots__ = ("active", "duration_s", "t0_s", "theta0", "theta1")

    def __init__(self, duration_s: float = RAMP_S) -> None:
        if not duration_s > 0.0:
            raise ValueError("duration_s must be > 0")
        self.duration_s = duration_s
        self.active = False
        self.t0_s = 0.0
        self.theta0 = 0.0
        self.theta1 = 0.0

    def start(self, t_s: float, theta0_rad: float, theta1_rad: float) -> None:
        self.active = True
        self.t0_s = t_s
        self.theta0 = theta0_rad
        self.theta1 = theta1_rad

    def track(
        self, t_s: float, target_rad: float, start_rad: float, limit_rad: float
    ) -> tuple[float, float, float]:
        """Sample the ramp toward ``target_rad`` (clipped to ±limit), starting a new ramp from
        ``start_rad`` if idle, or from where it is if the target jumped (a pose change).

        A target that moves smoothly (a mission reference that ramps θ_d itself, less than
        :data:`SMOOTH_STEP_RAD` per update) is followed: the ramp's end moves with it, so once
        the ramp has run its course the output is the target itself, never a restart that
        stalls.
        """
        if target_rad > limit_rad:
            target = limit_rad
        else:  # max(−limit, target)
            target = target_rad if target_rad > -limit_rad else -limit_rad
        if not self.active:
            if abs(target - start_rad) <= SMOOTH_STEP_RAD:
                # the target starts where the pitch is: a reference that ramps θ_d itself is
                # followed from the first tick (a ramp of our own on top of it would add
                # ``duration_s`` of lag, too slow for a free-air pitch-up next to the wall)
                self.start(t_s - self.duration_s, target, target)
            else:
                self.start(t_s, start_rad, target)
        elif abs(target - self.theta1) > SMOOTH_STEP_RAD:
            self.start(t_s, self.sample(t_s)[0], target)
        else:
            self.theta1 = target
        th, th_dot, th_ddot = self.sample(t_s)
        if th > limit_rad or th < -limit_rad:  # a ramp started beyond the limit (tilted entry)
            return (limit_rad if th > 0.0 else -limit_rad), 0.0, 0.0
        return th, th_dot, th_ddot

    def sample(self, t_s: float) -> tuple[float, float, float]:
        """(θ_d, θ̇_d, θ̈_d) at t (rad, rad/s, rad/s²)."""
        T = self.duration_s
        tau = (t_s - self.t0_s) / T
        d = self.theta1 - self.theta0
        if tau >= 1.0:
            return self.theta1, 0.0, 0.0
        if tau <= 0.0:
            return self.theta0, 0.0, 0.0
        t2 = tau * tau
        t3 = t2 * tau
        pos = 10.0 * t3 - 15.0 * t3 * tau + 6.0 * t3 * t2
        vel = (30.0 * t2 - 60.0 * t3 + 30.0 * t3 * tau) / T
        acc = (60.0 * tau - 180.0 * t2 + 120.0 * t3) / (T * T)
        return self.theta0 + d * pos, d * vel, d * acc
