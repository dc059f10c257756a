"""Second-order command filter that gives Θ_c, Θ̇_c, Θ̈_c from the extracted Θ_ref (EQUATIONS A10).

    ÿ = ω_n² (r − y) − 2 ζ ω_n ẏ,    per axis, r held over each step

discretised exactly for a zero-order-held r (matrix exponential, computed once per step size), so it
is stable and exact at any ω_n·dt.  Yaw is filtered unwrapped: its input is moved to within π of the
filter state, so the filter turns the short way round.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.linalg import expm

from fcu.config import CommandFilterConfig


class CommandFilter:
    """Three independent second-order filters (roll, pitch, yaw), rad."""

    def __init__(self, cfg: CommandFilterConfig, dt: float) -> None:
        self.cfg = cfg
        self.dt = dt
        wn, zeta = cfg.natural_frequency_rad_s, cfg.damping
        self._wn2, self._2zwn = wn * wn, 2.0 * zeta * wn
        a = np.array([[0.0, 1.0, 0.0], [-wn * wn, -2.0 * zeta * wn, wn * wn], [0.0, 0.0, 0.0]])
        phi = expm(a * dt)
        self._a11, self._a12, self._b1 = phi[0, 0], phi[0, 1], phi[0, 2]
        self._a21, self._a22, self._b2 = phi[1, 0], phi[1, 1], phi[1, 2]
        self.reset((0.0, 0.0, 0.0))

    def reset(self, value: tuple[float, float, float]) -> None:
        """Start at rest at ``value`` (the filter output equals its input, zero rates)."""
        self.y = list(value)
        self.yd = [0.0, 0.0, 0.0]
        self.ydd = [0.0, 0.0, 0.0]

    def update(self, ref: tuple[float, float, float]) -> None:
        """Advance one step with input ``ref``; read ``y``, ``yd``, ``ydd``."""
        y, yd, ydd = self.y, self.yd, self.ydd
        r = [ref[0], ref[1], y[2] + (ref[2] - y[2] + math.pi) % (2.0 * math.pi) - math.pi]
        for i in range(3):
            yi, ydi, ri = y[i], yd[i], r[i]
            y[i] = self._a11 * yi + self._a12 * ydi + self._b1 * ri
            yd[i] = self._a21 * yi + self._a22 * ydi + self._b2 * ri
            ydd[i] = self._wn2 * (ri - y[i]) - self._2zwn * yd[i]
