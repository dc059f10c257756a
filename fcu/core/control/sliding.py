"""Scalar pieces shared by the sliding-mode laws, and the register layout of a law's terms.

The functions marked ``register_jitable`` are plain Python; numba compiles them into the flight
core's step kernel (:mod:`fcu.core.flight_core`), as it does every such function of the control laws.
"""

from __future__ import annotations

import math

import numpy as np
from numba.extending import register_jitable

from fcu.core import frames

# Rows of a law's (7, 3) register array: every term of the last update, per axis (x/y/z or φ/θ/ψ).
E, E_DOT, S, INTEGRAL, U_EQ, U_SW, U = range(7)
LAW_ROWS = 7


@register_jitable
def _power(x: float, alpha: float) -> float:
    """x^α for x > 0; for the paper's α = 0.5 the square root, which is x^0.5 correctly rounded (libm's
    pow is within an ulp of it, differing in about one case in a thousand) at a fifth of pow's cost."""
    return math.sqrt(x) if alpha == 0.5 else x**alpha


@register_jitable
def sig(x: float, alpha: float) -> float:
    """sig^α(x) = |x|^α sign(x)."""
    if x > 0.0:
        return _power(x, alpha)
    if x < 0.0:
        return -_power(-x, alpha)
    return 0.0


@register_jitable
def sign(x: float) -> float:
    return 1.0 if x > 0.0 else -1.0 if x < 0.0 else 0.0


# [−π, π): yaw errors go the short way round (the very function of fcu.core.frames, made compilable)
wrap_pi = register_jitable(frames.wrap_pi)


def vec3(v) -> tuple[float, float, float]:  # noqa: ANN001 - any 3-sequence
    """A 3-tuple of floats (the laws' Python entry points accept any 3-sequence of numbers)."""
    return float(v[0]), float(v[1]), float(v[2])


class LawTerms:
    """Telemetry view of a law's registers: ``e``, ``e_dot``, ``s``, ``u_eq``, ``u_sw``, ``u`` as
    tuples of 3 floats (``integral`` is the IFTSMC's own)."""

    def __init__(self, registers: np.ndarray | None) -> None:
        self.registers = np.zeros((LAW_ROWS, 3)) if registers is None else registers

    def reset(self) -> None:
        """Zero every term (and the integral): called when the loop engages."""
        self.registers[:] = 0.0

    def _row(self, row: int) -> tuple[float, float, float]:
        return tuple(self.registers[row].tolist())

    e = property(lambda self: self._row(E), doc="error, state − reference")
    e_dot = property(lambda self: self._row(E_DOT), doc="error rate")
    s = property(lambda self: self._row(S), doc="sliding variable")
    u_eq = property(lambda self: self._row(U_EQ), doc="equivalent control")
    u_sw = property(lambda self: self._row(U_SW), doc="switching control")
    u = property(lambda self: self._row(U), doc="u_eq + u_sw (an acceleration)")
