"""The rotational model terms the attitude laws invert: J and f(Θ̇) of eq. (4)."""

from __future__ import annotations

from fcu.config import VehicleConfig


class AttitudeModel:
    """f(Θ̇) = ((J_y−J_z)/J_x θ̇ψ̇ − K_φ/J_x φ̇, (J_z−J_x)/J_y φ̇ψ̇ − K_θ/J_y θ̇, (J_x−J_y)/J_z φ̇θ̇ − K_ψ/J_z ψ̇)."""

    def __init__(self, vehicle: VehicleConfig) -> None:
        jx, jy, jz = vehicle.inertia_kg_m2
        fx, fy, fz = vehicle.rotational_friction_N_m_s_per_rad
        self.inertia = (jx, jy, jz)
        self._gyro = ((jy - jz) / jx, (jz - jx) / jy, (jx - jy) / jz)
        self._friction = (fx / jx, fy / jy, fz / jz)

    def drift(self, droll: float, dpitch: float, dyaw: float) -> tuple[float, float, float]:
        """f(Θ̇) in rad/s² for Euler rates (φ̇, θ̇, ψ̇) in rad/s."""
        gx, gy, gz = self._gyro
        fx, fy, fz = self._friction
        return (
            gx * dpitch * dyaw - fx * droll,
            gy * droll * dyaw - fy * dpitch,
            gz * droll * dpitch - fz * dyaw,
        )
