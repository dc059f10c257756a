"""The quadrotor plant: Euler–Newton translational dynamics with linear drag, two rotational models,
a ground, fixed-step RK4.

Core frame: world NWU (z up, gravity −g along z), body FLU (thrust along +z_B).  Inputs are the
paper's U = (U_T, U_φ, U_θ, U_ψ): collective thrust (N) and body torques (N·m), held constant over a
step (zero-order hold), as are the disturbances d_p (m/s², world) and d_Θ (rad/s²) and the wind w
(m/s, world).  The drag acts on the airspeed v − w: −(K/m)(v − w), plus −(½ρC_dA/m)‖v − w‖(v − w)
when the vehicle has a body drag area.

* :class:`RigidBodyPlant` — attitude quaternion (w, x, y, z) body -> world, body rates ω,
  J ω̇ = τ − ω × Jω − K_Θ ω (+ J d_Θ).  The realistic model for a flight controller.
* :class:`EulerPlant` — the paper's eq. (4): ZYX Euler angles whose rates are treated as body
  rates, Θ̈ = f(Θ̇) + J⁻¹U_Θ + d_Θ.

The ground is the plane z = 0: the vehicle never goes below it and does not bounce; while its
thrust cannot lift it, it rests there level (on its legs) with zero velocity, and ``landed`` is true.

The state is one float array (slots below) and the constants another; :func:`plant_step`
advances either model on them, and the classes read the slots out as attributes (``x``, ``vz``,
``qw``, ``roll``, ...).  The functions marked ``register_jitable`` are plain Python; numba compiles
them into the flight core's step kernel (:mod:`fcu.core.flight_core`).
"""

from __future__ import annotations

import math

import numpy as np
from numba.extending import register_jitable

from fcu.config import VehicleConfig
from fcu.core import frames
from fcu.core.layout import Layout

# The state of one vehicle: position and velocity (NWU), the attitude of each model in its own slots
# (velocity, Euler angles and their rates consecutive, as the Euler model integrates them together),
# ground contact, and the disturbances and the wind held over the next step.
STATE = Layout("plant state", position=3, velocity=3, euler=3, euler_rates=3, quaternion=4, body_rates=3,
               landed=1, disturbance=6, wind=3)
X, Y, Z = STATE.slots("position")
VX, VY, VZ = STATE.slots("velocity")
ROLL, PITCH, YAW = STATE.slots("euler")                # EulerPlant: ZYX angles
DROLL, DPITCH, DYAW = STATE.slots("euler_rates")       # and their rates
QW, QX, QY, QZ = STATE.slots("quaternion")             # RigidBodyPlant: attitude body -> world
WX, WY, WZ = STATE.slots("body_rates")                 # and body rates (FLU)
LANDED = STATE.landed                                  # 1.0 while resting on the ground
DPX, DPY, DPZ, DTX, DTY, DTZ = STATE.slots("disturbance")  # d_p (m/s²), d_Θ (rad/s²)
WNX, WNY, WNZ = STATE.slots("wind")                    # the air's velocity (m/s, NWU)
# The vehicle's constants: 1/m, K/m, the gyroscopic and friction terms of ω̇ (divided by J), 1/J, g, the model,
# and the body drag ½ρ·C_d·A/m (0: none).
CONSTANTS = Layout("plant constants", inv_mass=1, drag=3, gyro=3, friction=3, inv_inertia=3, gravity=1, model=1,
                   body_drag=1)
INV_M = CONSTANTS.inv_mass
KX, KY, KZ = CONSTANTS.slots("drag")
GX, GY, GZ = CONSTANTS.slots("gyro")           # (J_y − J_z)/J_x, (J_z − J_x)/J_y, (J_x − J_y)/J_z
FX, FY, FZ = CONSTANTS.slots("friction")       # K_φ/J_x, K_θ/J_y, K_ψ/J_z
IX, IY, IZ = CONSTANTS.slots("inv_inertia")
GRAVITY, MODEL, BODY_DRAG = CONSTANTS.gravity, CONSTANTS.model, CONSTANTS.body_drag
RIGID_BODY, EULER = 0.0, 1.0  # values of constants[MODEL]

_quaternion_to_euler = register_jitable(frames.quaternion_to_euler)
_body_rates_to_euler_rates = register_jitable(frames.body_rates_to_euler_rates)


@register_jitable
def _ground(s, vertical_accel):  # noqa: ANN001, ANN202
    """Clamp to z >= 0 without bounce; True when the vehicle rests on the ground."""
    if s[Z] > 0.0:
        return False
    s[Z] = 0.0
    if s[VZ] < 0.0:
        s[VZ] = 0.0
    if vertical_accel > 0.0:
        return False
    s[VX] = s[VY] = s[VZ] = 0.0
    return True


@register_jitable
def _forcing(s, c, thrust, tx, ty, tz):  # noqa: ANN001, ANN202
    """What is constant over a step: (U_T/m, d_p − g ẑ, J⁻¹U_Θ + d_Θ, w) as a 10-tuple."""
    return (thrust * c[INV_M], s[DPX], s[DPY], s[DPZ] - c[GRAVITY],
            tx * c[IX] + s[DTX], ty * c[IY] + s[DTY], tz * c[IZ] + s[DTZ], s[WNX], s[WNY], s[WNZ])


@register_jitable
def _drag(c, f, vx, vy, vz):  # noqa: ANN001, ANN202
    """The drag's acceleration on the airspeed v − w: linear (K/m) and, with a body drag area,
    quadratic (½ρC_dA/m·‖v − w‖)."""
    rx, ry, rz = vx - f[7], vy - f[8], vz - f[9]
    kx, ky, kz = c[KX], c[KY], c[KZ]
    if c[BODY_DRAG] != 0.0:
        q = c[BODY_DRAG] * math.sqrt(rx * rx + ry * ry + rz * rz)
        kx, ky, kz = kx + q, ky + q, kz + q
    return kx * rx, ky * ry, kz * rz


@register_jitable
def _rigid_body_slopes(c, f, vx, vy, vz, qw, qx, qy, qz, wx, wy, wz):  # noqa: ANN001, ANN202
    """(v̇, q̇, ω̇) of the rigid body for the step's forcing ``f`` (see :func:`_forcing`)."""
    a, dpx, dpy, dpz, ax0, ay0, az0 = f[0], f[1], f[2], f[3], f[4], f[5], f[6]
    ta = 2.0 * a
    drag_x, drag_y, drag_z = _drag(c, f, vx, vy, vz)
    return (
        ta * (qx * qz + qw * qy) - drag_x + dpx,
        ta * (qy * qz - qw * qx) - drag_y + dpy,
        a * (1.0 - 2.0 * (qx * qx + qy * qy)) - drag_z + dpz,
        -0.5 * (qx * wx + qy * wy + qz * wz),
        0.5 * (qw * wx + qy * wz - qz * wy),
        0.5 * (qw * wy - qx * wz + qz * wx),
        0.5 * (qw * wz + qx * wy - qy * wx),
        c[GX] * wy * wz - c[FX] * wx + ax0,
        c[GY] * wx * wz - c[FY] * wy + ay0,
        c[GZ] * wx * wy - c[FZ] * wz + az0,
    )


@register_jitable
def _euler_slopes(c, f, vx, vy, vz, ph, th, ps, dph, dth, dps):  # noqa: ANN001, ANN202
    """(v̇, Θ̇, Θ̈) of the paper's eq. (4) for the step's forcing ``f``."""
    a, dpx, dpy, dpz, ax0, ay0, az0 = f[0], f[1], f[2], f[3], f[4], f[5], f[6]
    cph, sph, cth, sth, cps, sps = math.cos(ph), math.sin(ph), math.cos(th), math.sin(th), math.cos(ps), math.sin(ps)
    drag_x, drag_y, drag_z = _drag(c, f, vx, vy, vz)
    return (
        a * (cph * sth * cps + sph * sps) - drag_x + dpx,
        a * (cph * sth * sps - sph * cps) - drag_y + dpy,
        a * cph * cth - drag_z + dpz,
        dph, dth, dps,
        c[GX] * dth * dps - c[FX] * dph + ax0,
        c[GY] * dph * dps - c[FY] * dth + ay0,
        c[GZ] * dph * dth - c[FZ] * dps + az0,
    )


@register_jitable
def rigid_body_step(s, c, h, thrust, tx, ty, tz):  # noqa: ANN001, ANN201 - kernel
    """Advance the rigid body by h seconds with U = (thrust, tx, ty, tz) held constant (classical RK4)."""
    f = _forcing(s, c, thrust, tx, ty, tz)
    resting, x0, y0 = s[LANDED] == 1.0, s[X], s[Y]
    vx, vy, vz = s[VX], s[VY], s[VZ]
    qw, qx, qy, qz = s[QW], s[QX], s[QY], s[QZ]
    wx, wy, wz = s[WX], s[WY], s[WZ]
    hh = 0.5 * h
    k1 = _rigid_body_slopes(c, f, vx, vy, vz, qw, qx, qy, qz, wx, wy, wz)
    k2 = _rigid_body_slopes(c, f, vx + hh * k1[0], vy + hh * k1[1], vz + hh * k1[2], qw + hh * k1[3], qx + hh * k1[4],
                            qy + hh * k1[5], qz + hh * k1[6], wx + hh * k1[7], wy + hh * k1[8], wz + hh * k1[9])
    k3 = _rigid_body_slopes(c, f, vx + hh * k2[0], vy + hh * k2[1], vz + hh * k2[2], qw + hh * k2[3], qx + hh * k2[4],
                            qy + hh * k2[5], qz + hh * k2[6], wx + hh * k2[7], wy + hh * k2[8], wz + hh * k2[9])
    k4 = _rigid_body_slopes(c, f, vx + h * k3[0], vy + h * k3[1], vz + h * k3[2], qw + h * k3[3], qx + h * k3[4],
                            qy + h * k3[5], qz + h * k3[6], wx + h * k3[7], wy + h * k3[8], wz + h * k3[9])
    h6 = h / 6.0
    # ṗ = v, so the position increment of RK4 is h·(v + h/6·(k1 + k2 + k3)) on the velocity slopes
    s[X] += h * (vx + h6 * (k1[0] + k2[0] + k3[0]))
    s[Y] += h * (vy + h6 * (k1[1] + k2[1] + k3[1]))
    s[Z] += h * (vz + h6 * (k1[2] + k2[2] + k3[2]))
    s[VX] = vx + h6 * (k1[0] + 2.0 * (k2[0] + k3[0]) + k4[0])
    s[VY] = vy + h6 * (k1[1] + 2.0 * (k2[1] + k3[1]) + k4[1])
    s[VZ] = vz + h6 * (k1[2] + 2.0 * (k2[2] + k3[2]) + k4[2])
    qw += h6 * (k1[3] + 2.0 * (k2[3] + k3[3]) + k4[3])
    qx += h6 * (k1[4] + 2.0 * (k2[4] + k3[4]) + k4[4])
    qy += h6 * (k1[5] + 2.0 * (k2[5] + k3[5]) + k4[5])
    qz += h6 * (k1[6] + 2.0 * (k2[6] + k3[6]) + k4[6])
    n = 1.0 / math.sqrt(qw * qw + qx * qx + qy * qy + qz * qz)
    qw, qx, qy, qz = qw * n, qx * n, qy * n, qz * n
    s[WX] = wx + h6 * (k1[7] + 2.0 * (k2[7] + k3[7]) + k4[7])
    s[WY] = wy + h6 * (k1[8] + 2.0 * (k2[8] + k3[8]) + k4[8])
    s[WZ] = wz + h6 * (k1[9] + 2.0 * (k2[9] + k3[9]) + k4[9])
    landed = _ground(s, f[0] * (1.0 - 2.0 * (qx * qx + qy * qy)) + f[3])
    if landed and resting:
        # static friction: a vehicle that stays on the ground does not creep or turn
        s[X], s[Y] = x0, y0
        qw, qx, qy, qz = s[QW], s[QX], s[QY], s[QZ]
        s[WX] = s[WY] = s[WZ] = 0.0
    elif landed:
        # touching down on its legs: level, not rotating, heading kept
        yaw = math.atan2(2.0 * (qw * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))
        qw, qx, qy, qz = math.cos(0.5 * yaw), 0.0, 0.0, math.sin(0.5 * yaw)
        s[WX] = s[WY] = s[WZ] = 0.0
    s[QW], s[QX], s[QY], s[QZ] = qw, qx, qy, qz
    s[LANDED] = 1.0 if landed else 0.0


@register_jitable
def euler_step(s, c, h, thrust, tx, ty, tz):  # noqa: ANN001, ANN201 - kernel
    """Advance the paper's Euler-angle model by h seconds with U held constant (classical RK4)."""
    f = _forcing(s, c, thrust, tx, ty, tz)
    resting, x0, y0 = s[LANDED] == 1.0, s[X], s[Y]
    vx, vy, vz = s[VX], s[VY], s[VZ]
    ph, th, ps, dph, dth, dps = s[ROLL], s[PITCH], s[YAW], s[DROLL], s[DPITCH], s[DYAW]
    hh = 0.5 * h
    k1 = _euler_slopes(c, f, vx, vy, vz, ph, th, ps, dph, dth, dps)
    k2 = _euler_slopes(c, f, vx + hh * k1[0], vy + hh * k1[1], vz + hh * k1[2], ph + hh * k1[3], th + hh * k1[4],
                       ps + hh * k1[5], dph + hh * k1[6], dth + hh * k1[7], dps + hh * k1[8])
    k3 = _euler_slopes(c, f, vx + hh * k2[0], vy + hh * k2[1], vz + hh * k2[2], ph + hh * k2[3], th + hh * k2[4],
                       ps + hh * k2[5], dph + hh * k2[6], dth + hh * k2[7], dps + hh * k2[8])
    k4 = _euler_slopes(c, f, vx + h * k3[0], vy + h * k3[1], vz + h * k3[2], ph + h * k3[3], th + h * k3[4],
                       ps + h * k3[5], dph + h * k3[6], dth + h * k3[7], dps + h * k3[8])
    h6 = h / 6.0
    s[X] += h * (vx + h6 * (k1[0] + k2[0] + k3[0]))
    s[Y] += h * (vy + h6 * (k1[1] + k2[1] + k3[1]))
    s[Z] += h * (vz + h6 * (k1[2] + k2[2] + k3[2]))
    # velocity, angles and angle rates are consecutive slots
    for i in range(9):
        s[VX + i] += h6 * (k1[i] + 2.0 * (k2[i] + k3[i]) + k4[i])
    landed = _ground(s, f[0] * math.cos(s[ROLL]) * math.cos(s[PITCH]) + f[3])
    if landed:
        if resting:  # static friction: no creep, no turn
            s[X], s[Y], s[YAW] = x0, y0, ps
        s[ROLL] = s[PITCH] = 0.0
        s[DROLL] = s[DPITCH] = s[DYAW] = 0.0
    s[LANDED] = 1.0 if landed else 0.0


@register_jitable
def plant_step(s, c, h, thrust, tx, ty, tz):  # noqa: ANN001, ANN201 - kernel
    """Advance the model that ``c[MODEL]`` names by h seconds with U held constant."""
    if c[MODEL] == RIGID_BODY:
        rigid_body_step(s, c, h, thrust, tx, ty, tz)
    else:
        euler_step(s, c, h, thrust, tx, ty, tz)


@register_jitable
def euler_angles(s, c):  # noqa: ANN001, ANN201 - kernel
    """(φ, θ, ψ), ZYX: what a trace records, without the rates' trigonometry."""
    if c[MODEL] == EULER:
        return s[ROLL], s[PITCH], s[YAW]
    return _quaternion_to_euler(s[QW], s[QX], s[QY], s[QZ])


@register_jitable
def euler_and_rates(s, c):  # noqa: ANN001, ANN201 - kernel
    """(φ, θ, ψ, φ̇, θ̇, ψ̇): the attitude the paper's controller feeds back."""
    roll, pitch, yaw = euler_angles(s, c)
    if c[MODEL] == EULER:
        return roll, pitch, yaw, s[DROLL], s[DPITCH], s[DYAW]
    droll, dpitch, dyaw = _body_rates_to_euler_rates(roll, pitch, s[WX], s[WY], s[WZ])
    return roll, pitch, yaw, droll, dpitch, dyaw


@register_jitable
def cos_tilt(s, c):  # noqa: ANN001, ANN201 - kernel
    """Cosine of the angle between body z (the thrust) and world z: < 0 when upside down."""
    if c[MODEL] == EULER:
        return math.cos(s[ROLL]) * math.cos(s[PITCH])
    return 1.0 - 2.0 * (s[QX] * s[QX] + s[QY] * s[QY])


@register_jitable
def body_rates(s, c):  # noqa: ANN001, ANN201 - kernel
    """ω (rigid body, FLU) or Θ̇ (the Euler model's own reading, EQUATIONS A6), rad/s."""
    if c[MODEL] == EULER:
        return s[DROLL], s[DPITCH], s[DYAW]
    return s[WX], s[WY], s[WZ]


@register_jitable
def is_finite(s):  # noqa: ANN001, ANN201 - kernel
    """Position, velocity and attitude (of both models) all finite."""
    # Element by element: one sum of them found a non-finite one too, but an inf and a -inf in it made
    # numpy warn on stderr while the kernel ran interpreted (before its first compile).
    for i in range(X, WZ + 1):
        if not math.isfinite(s[i]):
            return False
    return True


def _slot(index: int, doc: str) -> property:
    def get(self: _PlantBase) -> float:
        return self.state.item(index)

    def put(self: _PlantBase, value: float) -> None:
        self.state[index] = value

    return property(get, put, doc=doc)


class _PlantBase:
    """Translational state, the vehicle constants, disturbances and ground contact."""

    model = RIGID_BODY

    def __init__(self, vehicle: VehicleConfig, position: tuple[float, float, float],
                 state: np.ndarray | None, constants: np.ndarray | None) -> None:
        self.vehicle = vehicle
        m = vehicle.mass_kg
        jx, jy, jz = vehicle.inertia_kg_m2
        fx, fy, fz = vehicle.rotational_friction_N_m_s_per_rad
        c = np.zeros(CONSTANTS.size) if constants is None else constants
        c[INV_M] = 1.0 / m
        c[KX:KZ + 1] = [k / m for k in vehicle.drag_N_s_per_m]
        # f(Θ̇) of eq. (4) / the gyroscopic term of ω × Jω, divided by the inertia
        c[GX:GZ + 1] = (jy - jz) / jx, (jz - jx) / jy, (jx - jy) / jz
        c[FX:FZ + 1] = fx / jx, fy / jy, fz / jz
        c[IX:IZ + 1] = 1.0 / jx, 1.0 / jy, 1.0 / jz
        c[GRAVITY] = vehicle.gravity_m_s2
        c[MODEL] = self.model
        c[BODY_DRAG] = 0.0  # set by make_plant
        self.constants = c
        self.state = np.zeros(STATE.size) if state is None else state
        self.state[:] = 0.0
        self.state[X:Z + 1] = position
        self.state[LANDED] = self.state[Z] <= 0.0

    x, y, z = _slot(X, "m, NWU"), _slot(Y, "m, NWU"), _slot(Z, "m, NWU (up)")
    vx, vy, vz = _slot(VX, "m/s"), _slot(VY, "m/s"), _slot(VZ, "m/s")
    dpx, dpy, dpz = _slot(DPX, "m/s²"), _slot(DPY, "m/s²"), _slot(DPZ, "m/s²")
    dtx, dty, dtz = _slot(DTX, "rad/s²"), _slot(DTY, "rad/s²"), _slot(DTZ, "rad/s²")

    @property
    def landed(self) -> bool:
        return self.state.item(LANDED) != 0.0

    @landed.setter
    def landed(self, value: bool) -> None:
        self.state[LANDED] = 1.0 if value else 0.0

    def set_disturbance(self, dpx: float, dpy: float, dpz: float, dtx: float, dty: float, dtz: float) -> None:
        self.state[DPX:DTZ + 1] = dpx, dpy, dpz, dtx, dty, dtz

    def is_finite(self) -> bool:
        return is_finite(self.state)

    def step(self, h: float, thrust: float, tx: float, ty: float, tz: float) -> None:
        """Advance by h seconds with U = (thrust, tx, ty, tz) held constant (classical RK4)."""
        plant_step(self.state, self.constants, float(h), float(thrust), float(tx), float(ty), float(tz))


class RigidBodyPlant(_PlantBase):
    """6-DOF rigid body: quaternion attitude (body FLU -> world NWU) and body rates (rad/s, FLU)."""

    model = RIGID_BODY

    def __init__(self, vehicle: VehicleConfig, position: tuple[float, float, float] = (0.0, 0.0, 0.0), yaw: float = 0.0,
                 state: np.ndarray | None = None, constants: np.ndarray | None = None) -> None:
        super().__init__(vehicle, position, state, constants)
        self.state[QW:QZ + 1] = frames.euler_to_quaternion(0.0, 0.0, yaw)

    qw, qx, qy, qz = _slot(QW, ""), _slot(QX, ""), _slot(QY, ""), _slot(QZ, "")
    wx, wy, wz = _slot(WX, "rad/s, FLU"), _slot(WY, "rad/s, FLU"), _slot(WZ, "rad/s, FLU")

    def euler(self) -> tuple[float, float, float]:
        """ZYX Euler angles (roll, pitch, yaw) in rad, NWU/FLU."""
        return frames.quaternion_to_euler(*self.state[QW:QZ + 1].tolist())

    def euler_and_rates(self) -> tuple[float, float, float, float, float, float]:
        """(φ, θ, ψ, φ̇, θ̇, ψ̇): the attitude the paper's controller feeds back."""
        qw, qx, qy, qz, wx, wy, wz = self.state[QW:WZ + 1].tolist()
        roll, pitch, yaw = frames.quaternion_to_euler(qw, qx, qy, qz)
        droll, dpitch, dyaw = frames.body_rates_to_euler_rates(roll, pitch, wx, wy, wz)
        return roll, pitch, yaw, droll, dpitch, dyaw

    def quaternion(self) -> tuple[float, float, float, float]:
        return tuple(self.state[QW:QZ + 1].tolist())

    def body_rates(self) -> tuple[float, float, float]:
        return tuple(self.state[WX:WZ + 1].tolist())


class EulerPlant(_PlantBase):
    """The paper's eq. (4): ZYX Euler angles (rad) and their rates, which the model uses as body rates."""

    model = EULER

    def __init__(self, vehicle: VehicleConfig, position: tuple[float, float, float] = (0.0, 0.0, 0.0), yaw: float = 0.0,
                 state: np.ndarray | None = None, constants: np.ndarray | None = None) -> None:
        super().__init__(vehicle, position, state, constants)
        self.state[YAW] = yaw

    roll, pitch, yaw = _slot(ROLL, "rad"), _slot(PITCH, "rad"), _slot(YAW, "rad")
    droll, dpitch, dyaw = _slot(DROLL, "rad/s"), _slot(DPITCH, "rad/s"), _slot(DYAW, "rad/s")

    def euler(self) -> tuple[float, float, float]:
        return tuple(self.state[ROLL:YAW + 1].tolist())

    def euler_and_rates(self) -> tuple[float, float, float, float, float, float]:
        return tuple(self.state[ROLL:DYAW + 1].tolist())

    def quaternion(self) -> tuple[float, float, float, float]:
        return frames.euler_to_quaternion(*self.state[ROLL:YAW + 1].tolist())

    def body_rates(self) -> tuple[float, float, float]:
        return tuple(self.state[DROLL:DYAW + 1].tolist())  # the model's own reading (EQUATIONS A6)


Plant = RigidBodyPlant | EulerPlant


def make_plant(vehicle: VehicleConfig, position: tuple[float, float, float] = (0.0, 0.0, 0.0), yaw: float = 0.0,
               state: np.ndarray | None = None, constants: np.ndarray | None = None, *,
               body_drag_kg_m: float = 0.0) -> Plant:
    """The plant model ``vehicle.model`` names, at rest at ``position`` (NWU) with heading ``yaw``;
    ``state``/``constants`` are the vehicle's rows of a batch (else it owns its arrays);
    ``body_drag_kg_m`` = ½ρ·C_d·A of the quadratic body drag on the airspeed (0: none)."""
    cls = RigidBodyPlant if vehicle.model == "rigid_body" else EulerPlant
    plant = cls(vehicle, position, yaw, state, constants)
    plant.constants[BODY_DRAG] = body_drag_kg_m / vehicle.mass_kg
    return plant
