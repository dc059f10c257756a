"""Rotor mixing of the paper's eq. (3), both directions, with optional per-rotor thrust limits.

Rotor thrust T_i = k_t ω_i² (N).  With the Bouabdallah/Labbadi numbering (EQUATIONS A7), body FLU:

    U_T = T1 + T2 + T3 + T4
    U_φ = l (T4 − T2)
    U_θ = l (T3 − T1)
    U_ψ = (k_w / k_t) (−T1 + T2 − T3 + T4)
"""

from __future__ import annotations

from fcu.config import VehicleConfig


class Mixer:
    """U <-> rotor thrusts; :meth:`allocate` also clips to the rotor limits and says whether it did."""

    def __init__(self, vehicle: VehicleConfig) -> None:
        self.arm = vehicle.arm_length_m
        self.yaw_ratio = vehicle.yaw_coeff / vehicle.thrust_coeff
        self.t_min = vehicle.rotor_thrust_min_N
        self.t_max = vehicle.rotor_thrust_max_N

    def rotor_thrusts(self, ut: float, uphi: float, utheta: float, upsi: float) -> tuple[float, float, float, float]:
        """Inverse of eq. (3): the rotor thrusts (N) that produce U exactly (may be negative: infeasible)."""
        a = 0.25 * ut
        b = 0.5 * uphi / self.arm
        c = 0.5 * utheta / self.arm
        d = 0.25 * upsi / self.yaw_ratio
        return a - c - d, a - b + d, a + c - d, a + b + d

    def inputs(self, t1: float, t2: float, t3: float, t4: float) -> tuple[float, float, float, float]:
        """Eq. (3): rotor thrusts (N) -> U = (U_T, U_φ, U_θ, U_ψ)."""
        return (
            t1 + t2 + t3 + t4,
            self.arm * (t4 - t2),
            self.arm * (t3 - t1),
            self.yaw_ratio * (-t1 + t2 - t3 + t4),
        )

    def allocate(self, ut: float, uphi: float, utheta: float, upsi: float) -> tuple[tuple[float, float, float, float], tuple[float, float, float, float], bool]:
        """(rotor thrusts within limits, U actually produced, saturated?).  Without limits U passes unchanged.

        Attitude has priority over collective thrust, as in PX4's allocator: when a rotor would leave
        its range, the collective thrust is shifted first; only if the torque demand alone spans more
        than the rotor range are the torques scaled down.
        """
        thrusts = self.rotor_thrusts(ut, uphi, utheta, upsi)
        lo = float("-inf") if self.t_min is None else self.t_min
        hi = float("inf") if self.t_max is None else self.t_max
        if lo <= min(thrusts) and max(thrusts) <= hi:
            return thrusts, (ut, uphi, utheta, upsi), False
        mean = 0.25 * ut
        deltas = [t - mean for t in thrusts]
        spread = max(deltas) - min(deltas)
        if spread > hi - lo:
            scale = (hi - lo) / spread
            deltas = [scale * d for d in deltas]
        mean = min(max(mean, lo - min(deltas)), hi - max(deltas))
        clipped = tuple(mean + d for d in deltas)
        return clipped, self.inputs(*clipped), True
