"""The quadrotor plant: Euler–Newton translational dynamics with linear drag, two rotational models,
a ground, fixed-step RK4.

Core frame: world NWU (z up, gravity −g along z), body FLU (thrust along +z_B).  Inputs are the
paper's U = (U_T, U_φ, U_θ, U_ψ): collective thrust (N) and body torques (N·m), held constant over a
step (zero-order hold), as are the disturbances d_p (m/s², world) and d_Θ (rad/s²).

* :class:`RigidBodyPlant` — attitude quaternion (w, x, y, z) body -> world, body rates ω,
  J ω̇ = τ − ω × Jω − K_Θ ω (+ J d_Θ).  The realistic model for a flight controller.
* :class:`EulerPlant` — the paper's eq. (4): ZYX Euler angles whose rates are treated as body
  rates, Θ̈ = f(Θ̇) + J⁻¹U_Θ + d_Θ.

The ground is the plane z = 0: the vehicle never goes below it and does not bounce; while its
thrust cannot lift it, it rests there level (on its legs) with zero velocity, and ``landed`` is true.

Everything is plain floats: on 3-vectors they are ~30x faster than numpy arrays.
"""

from __future__ import annotations

import math

from fcu.config import VehicleConfig
from fcu.frames import body_rates_to_euler_rates, euler_to_quaternion, quaternion_to_euler


class _PlantBase:
    """Translational state, the vehicle constants, disturbances and ground contact."""

    def __init__(self, vehicle: VehicleConfig, position: tuple[float, float, float]) -> None:
        self.vehicle = vehicle
        m = vehicle.mass_kg
        self._inv_m = 1.0 / m
        self._kx, self._ky, self._kz = (k / m for k in vehicle.drag_N_s_per_m)
        jx, jy, jz = vehicle.inertia_kg_m2
        fx, fy, fz = vehicle.rotational_friction_N_m_s_per_rad
        # f(Θ̇) of eq. (4) / the gyroscopic term of ω × Jω, divided by the inertia
        self._gx, self._gy, self._gz = (jy - jz) / jx, (jz - jx) / jy, (jx - jy) / jz
        self._fx, self._fy, self._fz = fx / jx, fy / jy, fz / jz
        self._ix, self._iy, self._iz = 1.0 / jx, 1.0 / jy, 1.0 / jz
        self._g = vehicle.gravity_m_s2
        self.x, self.y, self.z = position
        self.vx = self.vy = self.vz = 0.0
        self.landed = self.z <= 0.0
        # disturbances d_p (world, m/s²) and d_Θ (rad/s²), held over the next step
        self.dpx = self.dpy = self.dpz = 0.0
        self.dtx = self.dty = self.dtz = 0.0

    def set_disturbance(self, dpx: float, dpy: float, dpz: float, dtx: float, dty: float, dtz: float) -> None:
        self.dpx, self.dpy, self.dpz, self.dtx, self.dty, self.dtz = dpx, dpy, dpz, dtx, dty, dtz

    def _ground(self, vertical_accel: float) -> bool:
        """Clamp to z >= 0 without bounce; True when the vehicle rests on the ground."""
        if self.z > 0.0:
            return False
        self.z = 0.0
        if self.vz < 0.0:
            self.vz = 0.0
        if vertical_accel > 0.0:
            return False
        self.vx = self.vy = self.vz = 0.0
        return True

    def is_finite(self) -> bool:
        return math.isfinite(self.x + self.y + self.z + self.vx + self.vy + self.vz + self._attitude_sum())

    def _attitude_sum(self) -> float:
        raise NotImplementedError


class RigidBodyPlant(_PlantBase):
    """6-DOF rigid body: quaternion attitude (body FLU -> world NWU) and body rates (rad/s, FLU)."""

    def __init__(self, vehicle: VehicleConfig, position: tuple[float, float, float] = (0.0, 0.0, 0.0), yaw: float = 0.0) -> None:
        super().__init__(vehicle, position)
        self.qw, self.qx, self.qy, self.qz = euler_to_quaternion(0.0, 0.0, yaw)
        self.wx = self.wy = self.wz = 0.0

    def _attitude_sum(self) -> float:
        return self.qw + self.qx + self.qy + self.qz + self.wx + self.wy + self.wz

    def euler(self) -> tuple[float, float, float]:
        """ZYX Euler angles (roll, pitch, yaw) in rad, NWU/FLU."""
        return quaternion_to_euler(self.qw, self.qx, self.qy, self.qz)

    def euler_and_rates(self) -> tuple[float, float, float, float, float, float]:
        """(φ, θ, ψ, φ̇, θ̇, ψ̇): the attitude the paper's controller feeds back."""
        roll, pitch, yaw = quaternion_to_euler(self.qw, self.qx, self.qy, self.qz)
        droll, dpitch, dyaw = body_rates_to_euler_rates(roll, pitch, self.wx, self.wy, self.wz)
        return roll, pitch, yaw, droll, dpitch, dyaw

    def quaternion(self) -> tuple[float, float, float, float]:
        return self.qw, self.qx, self.qy, self.qz

    def body_rates(self) -> tuple[float, float, float]:
        return self.wx, self.wy, self.wz

    def step(self, h: float, thrust: float, tx: float, ty: float, tz: float) -> None:
        """Advance by h seconds with U = (thrust, tx, ty, tz) held constant (classical RK4)."""
        im, kx, ky, kz, g = self._inv_m, self._kx, self._ky, self._kz, self._g
        gx, gy, gz, fx, fy, fz = self._gx, self._gy, self._gz, self._fx, self._fy, self._fz
        ax0, ay0, az0 = tx * self._ix + self.dtx, ty * self._iy + self.dty, tz * self._iz + self.dtz
        dpx, dpy, dpz = self.dpx, self.dpy, self.dpz - g
        a = thrust * im

        def deriv(vx, vy, vz, qw, qx, qy, qz, wx, wy, wz):  # noqa: ANN001, ANN202 - hot path
            ta = 2.0 * a
            return (
                ta * (qx * qz + qw * qy) - kx * vx + dpx,
                ta * (qy * qz - qw * qx) - ky * vy + dpy,
                a * (1.0 - 2.0 * (qx * qx + qy * qy)) - kz * vz + dpz,
                -0.5 * (qx * wx + qy * wy + qz * wz),
                0.5 * (qw * wx + qy * wz - qz * wy),
                0.5 * (qw * wy - qx * wz + qz * wx),
                0.5 * (qw * wz + qx * wy - qy * wx),
                gx * wy * wz - fx * wx + ax0,
                gy * wx * wz - fy * wy + ay0,
                gz * wx * wy - fz * wz + az0,
            )

        vx, vy, vz = self.vx, self.vy, self.vz
        qw, qx, qy, qz = self.qw, self.qx, self.qy, self.qz
        wx, wy, wz = self.wx, self.wy, self.wz
        hh = 0.5 * h
        k1 = deriv(vx, vy, vz, qw, qx, qy, qz, wx, wy, wz)
        k2 = deriv(vx + hh * k1[0], vy + hh * k1[1], vz + hh * k1[2], qw + hh * k1[3], qx + hh * k1[4],
                   qy + hh * k1[5], qz + hh * k1[6], wx + hh * k1[7], wy + hh * k1[8], wz + hh * k1[9])
        k3 = deriv(vx + hh * k2[0], vy + hh * k2[1], vz + hh * k2[2], qw + hh * k2[3], qx + hh * k2[4],
                   qy + hh * k2[5], qz + hh * k2[6], wx + hh * k2[7], wy + hh * k2[8], wz + hh * k2[9])
        k4 = deriv(vx + h * k3[0], vy + h * k3[1], vz + h * k3[2], qw + h * k3[3], qx + h * k3[4],
                   qy + h * k3[5], qz + h * k3[6], wx + h * k3[7], wy + h * k3[8], wz + h * k3[9])
        h6 = h / 6.0
        # ṗ = v, so the position increment of RK4 is h·(v + h/6·(k1 + k2 + k3)) on the velocity slopes
        self.x += h * (vx + h6 * (k1[0] + k2[0] + k3[0]))
        self.y += h * (vy + h6 * (k1[1] + k2[1] + k3[1]))
        self.z += h * (vz + h6 * (k1[2] + k2[2] + k3[2]))
        self.vx = vx + h6 * (k1[0] + 2.0 * (k2[0] + k3[0]) + k4[0])
        self.vy = vy + h6 * (k1[1] + 2.0 * (k2[1] + k3[1]) + k4[1])
        self.vz = vz + h6 * (k1[2] + 2.0 * (k2[2] + k3[2]) + k4[2])
        qw += h6 * (k1[3] + 2.0 * (k2[3] + k3[3]) + k4[3])
        qx += h6 * (k1[4] + 2.0 * (k2[4] + k3[4]) + k4[4])
        qy += h6 * (k1[5] + 2.0 * (k2[5] + k3[5]) + k4[5])
        qz += h6 * (k1[6] + 2.0 * (k2[6] + k3[6]) + k4[6])
        n = 1.0 / math.sqrt(qw * qw + qx * qx + qy * qy + qz * qz)
        self.qw, self.qx, self.qy, self.qz = qw * n, qx * n, qy * n, qz * n
        self.wx = wx + h6 * (k1[7] + 2.0 * (k2[7] + k3[7]) + k4[7])
        self.wy = wy + h6 * (k1[8] + 2.0 * (k2[8] + k3[8]) + k4[8])
        self.wz = wz + h6 * (k1[9] + 2.0 * (k2[9] + k3[9]) + k4[9])
        qw, qx, qy = self.qw, self.qx, self.qy
        self.landed = self._ground(a * (1.0 - 2.0 * (qx * qx + qy * qy)) + dpz)
        if self.landed:
            # resting on its legs: level, not rotating, heading kept
            yaw = math.atan2(2.0 * (qw * self.qz + qx * qy), 1.0 - 2.0 * (qy * qy + self.qz * self.qz))
            self.qw, self.qx, self.qy, self.qz = math.cos(0.5 * yaw), 0.0, 0.0, math.sin(0.5 * yaw)
            self.wx = self.wy = self.wz = 0.0


class EulerPlant(_PlantBase):
    """The paper's eq. (4): ZYX Euler angles (rad) and their rates, which the model uses as body rates."""

    def __init__(self, vehicle: VehicleConfig, position: tuple[float, float, float] = (0.0, 0.0, 0.0), yaw: float = 0.0) -> None:
        super().__init__(vehicle, position)
        self.roll, self.pitch, self.yaw = 0.0, 0.0, yaw
        self.droll = self.dpitch = self.dyaw = 0.0

    def _attitude_sum(self) -> float:
        return self.roll + self.pitch + self.yaw + self.droll + self.dpitch + self.dyaw

    def euler(self) -> tuple[float, float, float]:
        return self.roll, self.pitch, self.yaw

    def euler_and_rates(self) -> tuple[float, float, float, float, float, float]:
        return self.roll, self.pitch, self.yaw, self.droll, self.dpitch, self.dyaw

    def quaternion(self) -> tuple[float, float, float, float]:
        return euler_to_quaternion(self.roll, self.pitch, self.yaw)

    def body_rates(self) -> tuple[float, float, float]:
        return self.droll, self.dpitch, self.dyaw  # the model's own reading (EQUATIONS A6)

    def step(self, h: float, thrust: float, tx: float, ty: float, tz: float) -> None:
        """Advance by h seconds with U held constant (classical RK4)."""
        im, kx, ky, kz, g = self._inv_m, self._kx, self._ky, self._kz, self._g
        gx, gy, gz, fx, fy, fz = self._gx, self._gy, self._gz, self._fx, self._fy, self._fz
        ax0, ay0, az0 = tx * self._ix + self.dtx, ty * self._iy + self.dty, tz * self._iz + self.dtz
        dpx, dpy, dpz = self.dpx, self.dpy, self.dpz - g
        a = thrust * im
        cos, sin = math.cos, math.sin

        def deriv(vx, vy, vz, ph, th, ps, dph, dth, dps):  # noqa: ANN001, ANN202 - hot path
            cph, sph, cth, sth, cps, sps = cos(ph), sin(ph), cos(th), sin(th), cos(ps), sin(ps)
            return (
                a * (cph * sth * cps + sph * sps) - kx * vx + dpx,
                a * (cph * sth * sps - sph * cps) - ky * vy + dpy,
                a * cph * cth - kz * vz + dpz,
                dph, dth, dps,
                gx * dth * dps - fx * dph + ax0,
                gy * dph * dps - fy * dth + ay0,
                gz * dph * dth - fz * dps + az0,
            )

        s0 = (self.vx, self.vy, self.vz, self.roll, self.pitch, self.yaw, self.droll, self.dpitch, self.dyaw)
        hh = 0.5 * h
        k1 = deriv(*s0)
        k2 = deriv(*[s + hh * k for s, k in zip(s0, k1)])
        k3 = deriv(*[s + hh * k for s, k in zip(s0, k2)])
        k4 = deriv(*[s + h * k for s, k in zip(s0, k3)])
        h6 = h / 6.0
        self.x += h * (s0[0] + h6 * (k1[0] + k2[0] + k3[0]))
        self.y += h * (s0[1] + h6 * (k1[1] + k2[1] + k3[1]))
        self.z += h * (s0[2] + h6 * (k1[2] + k2[2] + k3[2]))
        (self.vx, self.vy, self.vz, self.roll, self.pitch, self.yaw, self.droll, self.dpitch, self.dyaw) = (
            s + h6 * (a1 + 2.0 * (a2 + a3) + a4) for s, a1, a2, a3, a4 in zip(s0, k1, k2, k3, k4)
        )
        self.landed = self._ground(a * cos(self.roll) * cos(self.pitch) + dpz)
        if self.landed:
            self.roll = self.pitch = 0.0
            self.droll = self.dpitch = self.dyaw = 0.0


Plant = RigidBodyPlant | EulerPlant


def make_plant(vehicle: VehicleConfig, position: tuple[float, float, float] = (0.0, 0.0, 0.0), yaw: float = 0.0) -> Plant:
    """The plant model ``vehicle.model`` names, at rest at ``position`` (NWU) with heading ``yaw``."""
    cls = RigidBodyPlant if vehicle.model == "rigid_body" else EulerPlant
    return cls(vehicle, position, yaw)
