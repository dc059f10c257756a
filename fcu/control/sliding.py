"""Scalar pieces shared by the sliding-mode laws."""

from __future__ import annotations

import math


def sig(x: float, alpha: float) -> float:
    """sig^α(x) = |x|^α sign(x)."""
    if x > 0.0:
        return x**alpha
    if x < 0.0:
        return -((-x) ** alpha)
    return 0.0


def sign(x: float) -> float:
    return 1.0 if x > 0.0 else -1.0 if x < 0.0 else 0.0


def wrap_pi(angle: float) -> float:
    """Angle wrapped to [−π, π): yaw errors go the short way round."""
    return (angle + math.pi) % (2.0 * math.pi) - math.pi
