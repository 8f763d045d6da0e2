"""Rigid-body flight physics of the quadrotor: motors, drag, wind, floor and wall contact.

The structure is the paper's eq. (1) (Newton–Euler in the world frame, gyroscopic term in the
body frame), with quaternions inside so that a 1 rad perch or a tumble has no singularity.
Frames and signs, fixed here for the whole simulator:

* world: x toward the wall, y left, z up; the floor is z = 0; the wall is the solid x ≥ wall_x;
* body: x forward, y left, z up; motors M1 front-right (+x,−y), M2 back-right, M3 back-left,
  M4 front-left; M1/M3 spin CCW and M2/M4 CW seen from above, so a +z body torque comes from
  M2 and M4 (crazyflie-physics-and-control.md §1.2);
* quaternion (w, x, y, z) rotates body vectors into the world;
* right-handed Euler angles: roll > 0 is right side down, pitch > 0 is nose down (thrust
  toward +x, the paper's θ > 0), yaw > 0 is counter-clockwise seen from above.

Everything in ``step`` is plain float arithmetic on locals: this runs at 1–2 kHz and must be
hundreds of times faster than real time in CPython.
"""

from __future__ import annotations

import math
import random
from dataclasses import dataclass

from groundstation.sim.profiles import VehicleProfile
from groundstation.sim.scene import Scene

G_MPS2 = 9.81
FLOOR_FRICTION = 0.8
REST_THRUST_FRACTION = 0.3


@dataclass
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


def euler_from_quaternion(qw: float, qx: float, qy: float, qz: float) -> tuple[float, float, float]:
    """Right-handed ZYX Euler angles (roll, pitch, yaw) in radians."""
    sinp = 2.0 * (qw * qy - qz * qx)
    sinp = 1.0 if sinp > 1.0 else (-1.0 if sinp < -1.0 else sinp)
    roll = math.atan2(2.0 * (qw * qx + qy * qz), 1.0 - 2.0 * (qx * qx + qy * qy))
    pitch = math.asin(sinp)
    yaw = math.atan2(2.0 * (qw * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))
    return roll, pitch, yaw


def quaternion_from_euler(
    roll: float, pitch: float, yaw: float
) -> tuple[float, float, float, float]:
    cr, sr = math.cos(roll / 2), math.sin(roll / 2)
    cp, sp = math.cos(pitch / 2), math.sin(pitch / 2)
    cy, sy = math.cos(yaw / 2), math.sin(yaw / 2)
    return (
        cr * cp * cy + sr * sp * sy,
        sr * cp * cy - cr * sp * sy,
        cr * sp * cy + sr * cp * sy,
        cr * cp * sy - sr * sp * cy,
    )


class RigidBodyPhysics:
    """State and integrator of one airframe in one scene."""

    def __init__(self, profile: VehicleProfile, scene: Scene, rng: random.Random) -> None:
        self.profile = profile
        self.scene = scene
        self.rng = rng
        self.mass = profile.mass_kg
        self.jx, self.jy, self.jz = profile.inertia_kgm2
        self.arm = profile.arm_axis_m
        self.k_yaw = profile.thrust_to_torque_m
        self.gear_h = profile.landing_gear_height_m
        self.contacts = [(p.x_m, p.y_m, p.z_m) for p in profile.contact_points]
        self.reach = max(
            (math.sqrt(x * x + y * y + z * z) for x, y, z in self.contacts), default=0.1
        )
        self.t_s = 0.0
        self.reset(0.0, 0.0, 0.0)
        self.wind_mean = scene.wind.mean_mps
        self.gust = [0.0, 0.0, 0.0]

    def reset(self, x: float, y: float, yaw: float) -> None:
        """Put the vehicle at rest on the floor (as after a power cycle)."""
        self.px, self.py, self.pz = x, y, self.gear_h
        self.vx = self.vy = self.vz = 0.0
        self.qw, self.qx, self.qy, self.qz = quaternion_from_euler(0.0, 0.0, yaw)
        self.wx = self.wy = self.wz = 0.0
        self.f = [0.0, 0.0, 0.0, 0.0]
        self.sf_body = (0.0, 0.0, G_MPS2)
        self.on_floor = True
        self.wall_normal = 0.0
        self.wall_friction = 0.0
        self.wall_sliding = False
        n = len(self.contacts)
        self.anchor = [None] * n  # per contact: (y, z) anchor while stuck, None when free
        self.sliding = [False] * n
        self.in_contact = False

    # -- helpers -------------------------------------------------------------------------
    def rotation(self) -> tuple[float, ...]:
        w, x, y, z = self.qw, self.qx, self.qy, self.qz
        return (
            1 - 2 * (y * y + z * z),
            2 * (x * y - w * z),
            2 * (x * z + w * y),
            2 * (x * y + w * z),
            1 - 2 * (x * x + z * z),
            2 * (y * z - w * x),
            2 * (x * z - w * y),
            2 * (y * z + w * x),
            1 - 2 * (x * x + y * y),
        )

    def euler(self) -> tuple[float, float, float]:
        return euler_from_quaternion(self.qw, self.qx, self.qy, self.qz)

    def update_gusts(self, dt: float) -> None:
        """Advance the Gauss–Markov gust process; called at a slow rate (100 Hz)."""
        wind = self.scene.wind
        if wind.gust_std_mps <= 0:
            return
        a = math.exp(-dt / wind.gust_tau_s)
        b = wind.gust_std_mps * math.sqrt(1 - a * a)
        g = self.gust
        for i in range(3):
            g[i] = a * g[i] + b * self.rng.gauss(0.0, 1.0)

    def truth(self) -> TruthState:
        roll, pitch, yaw = self.euler()
        return TruthState(
            t_s=self.t_s,
            x_m=self.px,
            y_m=self.py,
            z_m=self.pz,
            vx_mps=self.vx,
            vy_mps=self.vy,
            vz_mps=self.vz,
            roll_rad=roll,
            pitch_rad=pitch,
            yaw_rad=yaw,
            qw=self.qw,
            qx=self.qx,
            qy=self.qy,
            qz=self.qz,
            wx_radps=self.wx,
            wy_radps=self.wy,
            wz_radps=self.wz,
            motor_thrust_n=(self.f[0], self.f[1], self.f[2], self.f[3]),
            wall_normal_n=self.wall_normal,
            wall_friction_n=self.wall_friction,
            wall_contact=self.wall_normal > 0.0,
            wall_sliding=self.wall_sliding,
            on_floor=self.on_floor,
        )

    # -- integration ---------------------------------------------------------------------
    def step(self, dt: float, fr1: float, fr2: float, fr3: float, fr4: float) -> None:
        """Advance by ``dt`` seconds with the requested per-motor thrusts (N)."""
        prof = self.profile
        f = self.f
        a_up = dt / (prof.motor_tau_up_s + dt)
        a_dn = dt / (prof.motor_tau_down_s + dt)
        f0, f1, f2, f3 = f
        f0 += (fr1 - f0) * (a_up if fr1 > f0 else a_dn)
        f1 += (fr2 - f1) * (a_up if fr2 > f1 else a_dn)
        f2 += (fr3 - f2) * (a_up if fr3 > f2 else a_dn)
        f3 += (fr4 - f3) * (a_up if fr4 > f3 else a_dn)
        f[0], f[1], f[2], f[3] = f0, f1, f2, f3
        thrust = f0 + f1 + f2 + f3
        arm = self.arm
        tx = arm * (-f0 - f1 + f2 + f3)
        ty = arm * (-f0 + f1 + f2 - f3)
        tz = self.k_yaw * (-f0 + f1 - f2 + f3)

        qw, qx, qy, qz = self.qw, self.qx, self.qy, self.qz
        r00 = 1 - 2 * (qy * qy + qz * qz)
        r01 = 2 * (qx * qy - qw * qz)
        r02 = 2 * (qx * qz + qw * qy)
        r10 = 2 * (qx * qy + qw * qz)
        r11 = 1 - 2 * (qx * qx + qz * qz)
        r12 = 2 * (qy * qz - qw * qx)
        r20 = 2 * (qx * qz - qw * qy)
        r21 = 2 * (qy * qz + qw * qx)
        r22 = 1 - 2 * (qx * qx + qy * qy)

        vx, vy, vz = self.vx, self.vy, self.vz
        wm = self.wind_mean
        g = self.gust
        ux, uy, uz = vx - wm[0] - g[0], vy - wm[1] - g[1], vz - wm[2] - g[2]
        # air-relative velocity in the body frame, linear drag per body axis
        bx = r00 * ux + r10 * uy + r20 * uz
        by = r01 * ux + r11 * uy + r21 * uz
        bz = r02 * ux + r12 * uy + r22 * uz
        kxy, kz = prof.drag_xy_nspm, prof.drag_z_nspm
        fbx, fby, fbz = -kxy * bx, -kxy * by, thrust - kz * bz
        # body forces to world (non-gravitational)
        fx = r00 * fbx + r01 * fby + r02 * fbz
        fy = r10 * fbx + r11 * fby + r12 * fbz
        fz = r20 * fbx + r21 * fby + r22 * fbz

        wx, wy, wz = self.wx, self.wy, self.wz
        kr = prof.rot_drag_nmsprad
        tx -= kr * wx
        ty -= kr * wy
        tz -= kr * wz

        wall_x = self.scene.wall_x_m
        self.wall_normal = 0.0
        self.wall_friction = 0.0
        if wall_x is not None and self.px + self.reach > wall_x:
            cfx, cfy, cfz, ctx, cty, ctz = self._wall_contact(
                dt, wall_x, r00, r01, r02, r10, r11, r12, r20, r21, r22
            )
            fx += cfx
            fy += cfy
            fz += cfz
            # world torque to body
            tx += r00 * ctx + r10 * cty + r20 * ctz
            ty += r01 * ctx + r11 * cty + r21 * ctz
            tz += r02 * ctx + r12 * cty + r22 * ctz
        elif self.in_contact:
            self.anchor = [None] * len(self.contacts)
            self.sliding = [False] * len(self.contacts)
            self.in_contact = False

        m = self.mass
        ax = fx / m
        ay = fy / m
        az = fz / m - G_MPS2

        # floor: the drone stands on its landing gear and never sinks through the floor
        pz_next = self.pz + (vz + az * dt) * dt
        floor_n = 0.0
        on_floor = pz_next <= self.gear_h
        if on_floor:
            if az < 0.0:
                floor_n = -az * m
                az = 0.0
            # Coulomb friction of the gear on the floor
            sp = math.hypot(vx, vy)
            if sp > 0.0:
                dv = min(sp, FLOOR_FRICTION * floor_n / m * dt)
                ax -= dv / dt * vx / sp
                ay -= dv / dt * vy / sp
        # specific force (what the accelerometer measures), body frame
        sfx, sfy, sfz = fx, fy, fz + floor_n
        self.sf_body = (
            (r00 * sfx + r10 * sfy + r20 * sfz) / m,
            (r01 * sfx + r11 * sfy + r21 * sfz) / m,
            (r02 * sfx + r12 * sfy + r22 * sfz) / m,
        )

        vx += ax * dt
        vy += ay * dt
        vz += az * dt
        self.px += vx * dt
        self.py += vy * dt
        pz = self.pz + vz * dt
        if pz <= self.gear_h:
            pz = self.gear_h
            if vz < 0.0:
                vz = 0.0
        self.pz = pz
        self.vx, self.vy, self.vz = vx, vy, vz

        # Euler's equations in the body frame
        jx, jy, jz = self.jx, self.jy, self.jz
        dwx = (tx - (jz - jy) * wy * wz) / jx
        dwy = (ty - (jx - jz) * wz * wx) / jy
        dwz = (tz - (jy - jx) * wx * wy) / jz
        wx += dwx * dt
        wy += dwy * dt
        wz += dwz * dt

        resting = on_floor and thrust < m * G_MPS2 * REST_THRUST_FRACTION
        if resting:
            # standing on the gear with the motors near idle: the attitude settles level.
            # With more thrust the body may pivot on its legs (and take off tilted), as a
            # real Crazyflie does when its controller asks for a tilt on the ground.
            yaw = math.atan2(r10, r00)
            qw, qx, qy, qz = math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)
            wx = wy = 0.0
            wz *= 0.5
        # quaternion kinematics q̇ = ½ q ⊗ (0, ω)
        h = 0.5 * dt
        nqw = qw + h * (-qx * wx - qy * wy - qz * wz)
        nqx = qx + h * (qw * wx + qy * wz - qz * wy)
        nqy = qy + h * (qw * wy - qx * wz + qz * wx)
        nqz = qz + h * (qw * wz + qx * wy - qy * wx)
        n = 1.0 / math.sqrt(nqw * nqw + nqx * nqx + nqy * nqy + nqz * nqz)
        self.qw, self.qx, self.qy, self.qz = nqw * n, nqx * n, nqy * n, nqz * n
        self.wx, self.wy, self.wz = wx, wy, wz
        self.on_floor = on_floor
        self.t_s += dt

    def _wall_contact(
        self,
        dt: float,
        wall_x: float,
        r00: float,
        r01: float,
        r02: float,
        r10: float,
        r11: float,
        r12: float,
        r20: float,
        r21: float,
        r22: float,
    ) -> tuple[float, float, float, float, float, float]:
        """Penalty normal force and stick–slip friction at each body contact point.

        Returns the world force and the world torque about the centre of mass. A stuck point
        hangs on an anchor spring (so that a perched drone does not creep as a regularised
        Coulomb law would); when the spring would need more than μ_s·N the point slips with
        kinetic friction μ_k·N against its sliding velocity (physics doc §4.3).
        """
        scene = self.scene
        kn, cn = scene.contact_stiffness_npm, scene.contact_damping_nspm
        kt, ct = scene.tangential_stiffness_npm, scene.tangential_damping_nspm
        mu_s, mu_k = scene.friction.mu_static, scene.friction.mu_kinetic
        wx, wy, wz = self.wx, self.wy, self.wz
        # ω in the world frame, for point velocities v + ω × r
        owx = r00 * wx + r01 * wy + r02 * wz
        owy = r10 * wx + r11 * wy + r12 * wz
        owz = r20 * wx + r21 * wy + r22 * wz
        fx = fy = fz = tx = ty = tz = 0.0
        normal_total = friction_total = 0.0
        any_slide = False
        for k, (bx, by, bz) in enumerate(self.contacts):
            rx = r00 * bx + r01 * by + r02 * bz
            ry = r10 * bx + r11 * by + r12 * bz
            rz = r20 * bx + r21 * by + r22 * bz
            depth = self.px + rx - wall_x
            if depth <= 0.0:
                self.anchor[k] = None
                self.sliding[k] = False
                continue
            pvx = self.vx + owy * rz - owz * ry
            pvy = self.vy + owz * rx - owx * rz
            pvz = self.vz + owx * ry - owy * rx
            n = kn * depth + cn * pvx
            if n <= 0.0:
                continue
            py, pz = self.py + ry, self.pz + rz
            anchor = self.anchor[k]
            if anchor is None:
                anchor = (py, pz)
            # stick: anchor spring + damper
            ty_req = -kt * (py - anchor[0]) - ct * pvy
            tz_req = -kt * (pz - anchor[1]) - ct * pvz
            mag = math.hypot(ty_req, tz_req)
            sliding = self.sliding[k]
            speed = math.hypot(pvy, pvz)
            if sliding and speed < 1e-3 and mag <= mu_s * n:
                sliding = False
                anchor = (py, pz)
                ty_req = -ct * pvy
                tz_req = -ct * pvz
                mag = math.hypot(ty_req, tz_req)
            if not sliding and mag > mu_s * n:
                sliding = True
            if sliding:
                if speed > 1e-6:
                    ffy, ffz = -mu_k * n * pvy / speed, -mu_k * n * pvz / speed
                else:
                    ffy, ffz = mu_k * n * ty_req / mag, mu_k * n * tz_req / mag
                anchor = (py, pz)
                any_slide = True
            else:
                ffy, ffz = ty_req, tz_req
            self.anchor[k] = anchor
            self.sliding[k] = sliding
            cfx = -n
            fx += cfx
            fy += ffy
            fz += ffz
            tx += ry * ffz - rz * ffy
            ty += rz * cfx - rx * ffz
            tz += rx * ffy - ry * cfx
            normal_total += n
            friction_total += math.hypot(ffy, ffz)
        self.wall_normal = normal_total
        self.wall_friction = friction_total
        self.in_contact = normal_total > 0.0 or any(a is not None for a in self.anchor)
        self.wall_sliding = any_slide
        return fx, fy, fz, tx, ty, tz
