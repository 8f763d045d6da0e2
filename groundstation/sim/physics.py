"""Rigid-body flight physics of the quadrotor: motors, drag, wind, floor and wall contact.

The structure is the paper's eq. (1) (Newton–Euler in the world frame, gyroscopic term in the
body frame), with quaternions inside so that a 1 rad perch or a tumble has no singularity.
Frames and signs, fixed here for the whole simulator:

* world: x toward the wall, y left, z up; the floor is z = 0; the wall is the solid x ≥ wall_x;
* body: x forward, y left, z up; motors M1 front-right (+x,−y), M2 back-right, M3 back-left,
  M4 front-left; M1/M3 spin CCW and M2/M4 CW seen from above, so a +z body torque comes from
  M2 and M4 (docs/frames.md);
* quaternion (w, x, y, z) rotates body vectors into the world;
* right-handed Euler angles: roll > 0 is right side down, pitch > 0 is nose down (thrust
  toward +x, the paper's θ > 0), yaw > 0 is counter-clockwise seen from above.

The integration itself is ``physics_kernel.step``, compiled with numba: it runs at 1–2 kHz
and the simulator must be hundreds of times faster than real time.
"""

from __future__ import annotations

import math
import random
from dataclasses import dataclass

import numpy as np

from groundstation.geometry import euler_from_quaternion, quaternion_from_euler
from groundstation.sim import physics_kernel as pk
from groundstation.sim.array_fields import array_field
from groundstation.sim.profiles import VehicleProfile
from groundstation.sim.scene import Scene

G_MPS2 = pk.G_MPS2


@dataclass(slots=True)
class TruthState:
    """Ground truth, for tests and the recorder; never reaches the onboard estimator."""

    t_s: float
    x_m: float
    y_m: float
    z_m: float
    vx_mps: float
    vy_mps: float
    vz_mps: float
    roll_rad: float
    pitch_rad: float
    yaw_rad: float
    qw: float
    qx: float
    qy: float
    qz: float
    wx_radps: float
    wy_radps: float
    wz_radps: float
    motor_thrust_n: tuple[float, float, float, float]
    wall_normal_n: float
    wall_friction_n: float
    wall_contact: bool
    wall_sliding: bool
    on_floor: bool


class RigidBodyPhysics:
    """State and integrator of one airframe in one scene."""

    px = array_field("s", 0, "x (m, world)")
    py = array_field("s", 1, "y (m, world)")
    pz = array_field("s", 2, "z (m, world)")
    vx = array_field("s", 3, "vx (m/s, world)")
    vy = array_field("s", 4, "vy (m/s, world)")
    vz = array_field("s", 5, "vz (m/s, world)")
    qw = array_field("s", 6, "quaternion w")
    qx = array_field("s", 7, "quaternion x")
    qy = array_field("s", 8, "quaternion y")
    qz = array_field("s", 9, "quaternion z")
    wx = array_field("s", 10, "roll rate (rad/s, body)")
    wy = array_field("s", 11, "pitch rate (rad/s, body)")
    wz = array_field("s", 12, "yaw rate (rad/s, body)")
    wall_normal = array_field("s", 20, "total wall normal force (N)")
    wall_friction = array_field("s", 21, "total wall friction force (N)")
    t_s = array_field("s", 24, "simulated time (s)")

    def __init__(
        self, profile: VehicleProfile, scene: Scene, rng: random.Random,
        s: np.ndarray | None = None, p: np.ndarray | None = None,
    ) -> None:
        """``s`` and ``p``: arrays of ``pk.N_STATE`` and ``pk.N_PARAM`` floats to hold the
        state and the parameters (the vehicle passes slices of its own), else new ones."""
        self.profile = profile
        self.rng = rng
        self.contacts = np.array(
            [(c.x_m, c.y_m, c.z_m) for c in profile.contact_points] or [(0.06, 0.0, 0.0)],
            dtype=np.float64,
        )
        self.s = np.zeros(pk.N_STATE) if s is None else s
        self.p = np.zeros(pk.N_PARAM) if p is None else p
        self.gust = [0.0, 0.0, 0.0]
        self.scene = scene
        self.reset(0.0, 0.0, 0.0)

    @property
    def scene(self) -> Scene:
        return self._scene

    @scene.setter
    def scene(self, scene: Scene) -> None:
        """Parameters of the kernel follow the profile and the scene (changeable in flight)."""
        self._scene = scene
        prof, p = self.profile, self.p
        p[pk.PARAM_MASS] = prof.mass_kg
        p[pk.PARAM_JX], p[pk.PARAM_JY], p[pk.PARAM_JZ] = prof.inertia_kgm2
        p[pk.PARAM_ARM] = prof.arm_axis_m
        p[pk.PARAM_KYAW] = prof.thrust_to_torque_m
        p[pk.PARAM_GEAR_H] = prof.landing_gear_height_m
        p[pk.PARAM_TAU_UP] = prof.motor_tau_up_s
        p[pk.PARAM_TAU_DOWN] = prof.motor_tau_down_s
        p[pk.PARAM_KXY] = prof.drag_xy_nspm * prof.drag_scale
        p[pk.PARAM_KZ] = prof.drag_z_nspm * prof.drag_scale
        p[pk.PARAM_KROT] = prof.rot_drag_nmsprad
        p[pk.PARAM_KN] = scene.contact_stiffness_npm
        p[pk.PARAM_CN] = scene.contact_damping_nspm
        p[pk.PARAM_KT] = scene.tangential_stiffness_npm
        p[pk.PARAM_CT] = scene.tangential_damping_nspm
        p[pk.PARAM_MU_S] = scene.friction.mu_static
        p[pk.PARAM_MU_K] = scene.friction.mu_kinetic
        p[pk.PARAM_REACH] = float(np.max(np.linalg.norm(self.contacts, axis=1)))
        p[pk.PARAM_HAS_WALL] = 0.0 if scene.wall_x_m is None else 1.0
        p[pk.PARAM_WALL_X] = scene.wall_x_m if scene.wall_x_m is not None else 0.0
        p[pk.PARAM_WIND_X], p[pk.PARAM_WIND_Y], p[pk.PARAM_WIND_Z] = scene.wind.mean_mps

    def reset(self, x: float, y: float, yaw: float) -> None:
        """Put the vehicle at rest on the floor (as after a power cycle)."""
        t = float(self.s[24])
        self.s[:] = pk.new_state()  # in place: the array may be a slice of the vehicle's
        self.s[24] = t
        self.place(x, y, self.profile.landing_gear_height_m, 0.0, 0.0, yaw)
        self.s[19] = G_MPS2
        self.s[23] = 1.0

    def place(
        self, x: float, y: float, z: float, roll: float, pitch: float, yaw: float,
        motor_thrust_n: float = 0.0,
    ) -> None:
        """At rest at a pose (tests and reboots); forgets any wall contact."""
        s = self.s
        s[0:3] = (x, y, max(z, self.profile.landing_gear_height_m))
        s[3:6] = 0.0
        s[6:10] = quaternion_from_euler(roll, pitch, yaw)
        s[10:13] = 0.0
        s[13:17] = motor_thrust_n
        s[20:23] = 0.0
        self.anchors = np.zeros((len(self.contacts), 4))

    # -- readings ------------------------------------------------------------------------
    @property
    def f(self) -> list[float]:
        """Motor thrusts after the lag (N), M1..M4."""
        return self.s[13:17].tolist()

    @property
    def on_floor(self) -> bool:
        return bool(self.s[23])

    @property
    def wall_sliding(self) -> bool:
        return bool(self.s[22])

    def rotation(self) -> tuple[float, ...]:
        w, x, y, z = self.s[6:10].tolist()
        return (
            1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y),
            2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x),
            2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y),
        )

    def update_gusts(self, dt: float) -> None:
        """Advance the Gauss–Markov gust process; called at a slow rate (100 Hz)."""
        wind = self._scene.wind
        if wind.gust_std_mps <= 0:
            return
        a = math.exp(-dt / wind.gust_tau_s)
        b = wind.gust_std_mps * math.sqrt(1 - a * a)
        g = self.gust
        for i in range(3):
            g[i] = a * g[i] + b * self.rng.gauss(0.0, 1.0)

    def truth(self) -> TruthState:
        v = self.s.tolist()
        qw, qx, qy, qz = v[6], v[7], v[8], v[9]
        roll, pitch, yaw = euler_from_quaternion(qw, qx, qy, qz)
        return TruthState(  # positional, in the field order (built once a control tick)
            v[24], v[0], v[1], v[2], v[3], v[4], v[5], roll, pitch, yaw, qw, qx, qy, qz,
            v[10], v[11], v[12], (v[13], v[14], v[15], v[16]), v[20], v[21],
            v[20] > 0.0, v[22] != 0.0, v[23] != 0.0,
        )

    def step(self, dt: float, fr1: float, fr2: float, fr3: float, fr4: float) -> None:
        """Advance by ``dt`` seconds with the requested per-motor thrusts (N)."""
        g = self.gust
        pk.step(self.s, self.p, self.contacts, self.anchors, dt, fr1, fr2, fr3, fr4,
                g[0], g[1], g[2])
