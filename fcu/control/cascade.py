"""The paper's cascade: position loop -> thrust/attitude extraction -> command filter -> attitude loop.

Input: the measured state (position and velocity NWU, ZYX Euler angles and their rates) and a
:class:`~fcu.reference.Reference`; output U = (U_T, U_φ, U_θ, U_ψ) in N and N·m.  The IFTSMC or
the nominal SMC law runs in both loops, chosen by ``controller.type``.  Every intermediate term of
the last update is an attribute, for telemetry (PX4's pure control libraries are the model):

* ``position`` / ``attitude``: the loop laws, with ``e``, ``e_dot``, ``s``, ``integral``, ``u_eq``,
  ``u_sw``, ``u`` (accelerations; the attitude torques are ``torque_eq``/``torque_sw``/``torque``);
* ``attitude_ref`` (raw Θ_ref of eq. 13) and ``command_filter`` (Θ_c = ``y``, Θ̇_c, Θ̈_c);
* ``thrust``, ``guard_activations``, ``tilt_limited_steps``.
"""

from __future__ import annotations

import math

from fcu.config import Config
from fcu.control.attitude_model import AttitudeModel
from fcu.control.command_filter import CommandFilter
from fcu.control.extraction import attitude_from_thrust_vector
from fcu.control.iftsmc import IftsmcLaw
from fcu.control.sliding import wrap_pi
from fcu.control.smc import SmcLaw
from fcu.reference import Reference

_ZERO3 = (0.0, 0.0, 0.0)


class Cascade:
    """The full controller of one vehicle, stepped at the control rate ``dt``."""

    def __init__(self, cfg: Config, dt: float) -> None:
        self.dt = dt
        self.command_filter = CommandFilter(cfg.controller.command_filter, dt)
        self.guard_activations = 0
        self.tilt_limited_steps = 0
        self.configure(cfg)
        self.reset((0.0, 0.0, 0.0))

    def configure(self, cfg: Config) -> None:
        """Push gains and limits from ``cfg``; integrals are kept unless the law type changes."""
        c, v = cfg.controller, cfg.vehicle
        self.cfg = cfg
        self.kind = c.type
        self.mass = v.mass_kg
        self.gravity = v.gravity_m_s2
        self.drag = tuple(k / v.mass_kg for k in v.drag_N_s_per_m)
        self.model = AttitudeModel(v)
        self.min_vertical_accel = c.thrust_guard_min_accel_m_s2
        self.tan_tilt = None if c.tilt_limit_deg is None else math.tan(math.radians(c.tilt_limit_deg))
        pos_gains = c.iftsmc.position if c.type == "iftsmc" else c.smc.position
        att_gains = c.iftsmc.attitude if c.type == "iftsmc" else c.smc.attitude
        law = IftsmcLaw if c.type == "iftsmc" else SmcLaw
        if isinstance(getattr(self, "position", None), law):
            self.position.set_gains(pos_gains)
            self.attitude.set_gains(att_gains)
        else:
            self.position, self.attitude = law(pos_gains), law(att_gains)
        if c.command_filter != self.command_filter.cfg:
            held = tuple(self.command_filter.y)
            self.command_filter = CommandFilter(c.command_filter, self.dt)
            self.command_filter.reset(held)

    def reset(self, attitude: tuple[float, float, float]) -> None:
        """Engage: zero the integrals and start the command filter at rest at ``attitude``."""
        self.position.reset()
        self.attitude.reset()
        self.command_filter.reset(attitude)
        self.attitude_ref = attitude
        self.thrust = 0.0
        self.torque_eq = self.torque_sw = self.torque = _ZERO3

    def update(
        self,
        pos: tuple[float, float, float],
        vel: tuple[float, float, float],
        euler: tuple[float, float, float],
        euler_rates: tuple[float, float, float],
        ref: Reference,
    ) -> tuple[float, float, float, float]:
        """One control step; returns U = (U_T, U_φ, U_θ, U_ψ)."""
        dt = self.dt
        kx, ky, kz = self.drag
        ux, uy, uz = self.position.update(
            dt,
            (pos[0] - ref.px, pos[1] - ref.py, pos[2] - ref.pz),
            (vel[0] - ref.vx, vel[1] - ref.vy, vel[2] - ref.vz),
            (kx * vel[0], ky * vel[1], kz * vel[2]),
            (ref.ax, ref.ay, ref.az),
        )
        thrust, roll_ref, pitch_ref, guarded, tilted = attitude_from_thrust_vector(
            ux, uy, uz, ref.yaw, self.mass, self.gravity, self.min_vertical_accel, self.tan_tilt
        )
        self.guard_activations += guarded
        self.tilt_limited_steps += tilted
        self.thrust = thrust
        self.attitude_ref = (roll_ref, pitch_ref, ref.yaw)
        cf = self.command_filter
        cf.update(self.attitude_ref)
        th, thd, thdd = cf.y, cf.yd, cf.ydd
        f = self.model.drift(*euler_rates)
        a = self.attitude.update(
            dt,
            (euler[0] - th[0], euler[1] - th[1], wrap_pi(euler[2] - th[2])),
            (euler_rates[0] - thd[0], euler_rates[1] - thd[1], euler_rates[2] - thd[2]),
            (-f[0], -f[1], -f[2]),
            (thdd[0], thdd[1], thdd[2]),
        )
        jx, jy, jz = self.model.inertia
        law = self.attitude
        self.torque_eq = (jx * law.u_eq[0], jy * law.u_eq[1], jz * law.u_eq[2])
        self.torque_sw = (jx * law.u_sw[0], jy * law.u_sw[1], jz * law.u_sw[2])
        self.torque = (jx * a[0], jy * a[1], jz * a[2])
        return thrust, self.torque[0], self.torque[1], self.torque[2]
