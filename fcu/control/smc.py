"""The paper's nominal sliding mode law (eq. 17), the baseline, three axes.

    s    = c1 e + ė
    u_eq = c + r̈ − c1 ė
    u_sw = −c2 s − c3 sign(s),    u = u_eq + u_sw

with the same drift cancellation c and reference acceleration r̈ as the IFTSMC law.  It has no
integral action, so a biased disturbance leaves a steady error of d / (c1 c2).
"""

from __future__ import annotations

from fcu.config import SmcLoopGains
from fcu.control.sliding import sign

_ZERO3 = (0.0, 0.0, 0.0)


class SmcLaw:
    """One nominal SMC loop over three axes; terms of the last update kept for telemetry."""

    has_integral = False

    def __init__(self, gains: SmcLoopGains) -> None:
        self.gains = gains
        self.reset()

    def set_gains(self, gains: SmcLoopGains) -> None:
        self.gains = gains

    def reset(self) -> None:
        self.integral = None
        self.e = self.e_dot = self.s = self.u_eq = self.u_sw = self.u = _ZERO3

    def update(self, dt: float, e: tuple, e_dot: tuple, cancel: tuple, ref_acc: tuple) -> tuple[float, float, float]:
        g = self.gains
        c1, c2, c3 = g.c1, g.c2, g.c3
        s = tuple(c1 * e[i] + e_dot[i] for i in range(3))
        u_eq = tuple(cancel[i] + ref_acc[i] - c1 * e_dot[i] for i in range(3))
        u_sw = tuple(-c2 * s[i] - c3 * sign(s[i]) for i in range(3))
        self.e, self.e_dot, self.s, self.u_eq, self.u_sw = e, e_dot, s, u_eq, u_sw
        self.u = (u_eq[0] + u_sw[0], u_eq[1] + u_sw[1], u_eq[2] + u_sw[2])
        return self.u
