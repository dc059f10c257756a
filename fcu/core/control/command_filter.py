"""Second-order command filter that gives Θ_c, Θ̇_c, Θ̈_c from the extracted Θ_ref (EQUATIONS A10).

    ÿ = ω_n² (r − y) − 2 ζ ω_n ẏ,    per axis, r held over each step

discretised exactly for a zero-order-held r (matrix exponential, computed once per step size), so it
is stable and exact at any ω_n·dt.  Yaw is filtered unwrapped: its input is moved to within π of the
filter state, so the filter turns the short way round.

:func:`command_filter_update` is the step on a (3, 3) register array (rows ``Y``, ``YD``,
``YDD``; columns roll, pitch, yaw) and the coefficient vector of :class:`CommandFilter`.
"""

from __future__ import annotations

import functools
import math

import numpy as np
from numba.extending import register_jitable
from scipy.linalg import expm

from fcu.config import CommandFilterConfig

# Rows of the register array, and slots of the coefficient vector: y⁺ = a11 y + a12 ẏ + b1 r,
# ẏ⁺ = a21 y + a22 ẏ + b2 r (the exact discretisation), ÿ = ω_n² (r − y) − 2ζω_n ẏ.
Y, YD, YDD = range(3)
A11, A12, B1, A21, A22, B2, WN2, TWO_ZETA_WN = range(8)
N_COEFFICIENTS = 8


@register_jitable
def command_filter_update(reg, coef, roll_ref, pitch_ref, yaw_ref):  # noqa: ANN001, ANN201 - kernel
    """Advance the three filters one step with input Θ_ref held over the step."""
    y_yaw = reg[Y, 2]
    r = (roll_ref, pitch_ref, y_yaw + (yaw_ref - y_yaw + math.pi) % (2.0 * math.pi) - math.pi)
    for i in range(3):
        yi, ydi, ri = reg[Y, i], reg[YD, i], r[i]
        reg[Y, i] = coef[A11] * yi + coef[A12] * ydi + coef[B1] * ri
        reg[YD, i] = coef[A21] * yi + coef[A22] * ydi + coef[B2] * ri
        reg[YDD, i] = coef[WN2] * (ri - reg[Y, i]) - coef[TWO_ZETA_WN] * reg[YD, i]


@functools.cache
def _coefficients(wn: float, zeta: float, dt: float) -> tuple[float, ...]:
    """The coefficient vector for ω_n, ζ and the step: one ``expm`` per distinct filter, however
    many vehicles of a sweep share it."""
    a = np.array([[0.0, 1.0, 0.0], [-wn * wn, -2.0 * zeta * wn, wn * wn], [0.0, 0.0, 0.0]])
    phi = expm(a * dt)
    return (phi[0, 0], phi[0, 1], phi[0, 2], phi[1, 0], phi[1, 1], phi[1, 2], wn * wn, 2.0 * zeta * wn)


class CommandFilter:
    """Three independent second-order filters (roll, pitch, yaw), rad.

    ``registers`` (3, 3) may be a view into the cascade's registers.  Read ``y``, ``yd``, ``ydd``.
    """

    def __init__(self, cfg: CommandFilterConfig, dt: float, registers: np.ndarray | None = None) -> None:
        self.cfg = cfg
        self.dt = dt
        self.coefficients = np.array(_coefficients(cfg.natural_frequency_rad_s, cfg.damping, dt))
        self.registers = np.zeros((3, 3)) if registers is None else registers
        self.reset((0.0, 0.0, 0.0))

    def reset(self, value: tuple[float, float, float]) -> None:
        """Start at rest at ``value`` (the filter output equals its input, zero rates)."""
        self.registers[Y] = value
        self.registers[YD:] = 0.0

    def update(self, ref: tuple[float, float, float]) -> None:
        """Advance one step with input ``ref``; read ``y``, ``yd``, ``ydd``."""
        command_filter_update(self.registers, self.coefficients, float(ref[0]), float(ref[1]), float(ref[2]))

    y = property(lambda self: self.registers[Y].tolist(), doc="Θ_c (rad)")
    yd = property(lambda self: self.registers[YD].tolist(), doc="Θ̇_c (rad/s)")
    ydd = property(lambda self: self.registers[YDD].tolist(), doc="Θ̈_c (rad/s²)")
