"""The integral fast terminal sliding mode law (IFTSM, eqs. 8–11 and 14–15), three axes.

For an error e = state − reference on each axis (the paper's sign),

    s    = ė + k1 e + k2 ∫ sig^α(e) dt                         (9) / (15)
    u_eq = c + r̈ − k1 ė − k2 sig^α(e)                          (11) / (14)
    u_sw = −k3 s − k4 tanh(s)
    u    = u_eq + u_sw,

where c cancels the model's drift (position loop: c = (K/m) ṗ; attitude loop: c = −f(Θ̇)) and r̈ is
the reference acceleration.  u is an acceleration (m/s² or rad/s²); the attitude loop multiplies it
by J.  The closed loop is ṡ = −k3 s − k4 tanh(s) + d.  The integral is the rectangle rule on the
current error, so s uses the error of this very step.
"""

from __future__ import annotations

import math

from fcu.config import IftsmcLoopGains
from fcu.control.sliding import sig

_ZERO3 = (0.0, 0.0, 0.0)


class IftsmcLaw:
    """One IFTSMC loop over three axes; every term of the last update is kept for telemetry."""

    has_integral = True

    def __init__(self, gains: IftsmcLoopGains) -> None:
        self.gains = gains
        self.reset()

    def set_gains(self, gains: IftsmcLoopGains) -> None:
        """New gains take effect at the next update; the integral is kept (no bump in s)."""
        self.gains = gains

    def reset(self) -> None:
        """Zero the integral: called when the loop engages."""
        self.integral = [0.0, 0.0, 0.0]
        self.e = self.e_dot = self.s = self.u_eq = self.u_sw = self.u = _ZERO3

    def update(self, dt: float, e: tuple, e_dot: tuple, cancel: tuple, ref_acc: tuple) -> tuple[float, float, float]:
        g = self.gains
        alpha, k1, k2, k3, k4 = g.alpha, g.k1, g.k2, g.k3, g.k4
        integral = self.integral
        s, u_eq, u_sw = [0.0, 0.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]
        for i in range(3):
            ei, edi = e[i], e_dot[i]
            sg = sig(ei, alpha)
            integral[i] += sg * dt
            si = edi + k1 * ei + k2 * integral[i]
            s[i] = si
            u_eq[i] = cancel[i] + ref_acc[i] - k1 * edi - k2 * sg
            u_sw[i] = -k3 * si - k4 * math.tanh(si)
        self.e, self.e_dot = e, e_dot
        self.s, self.u_eq, self.u_sw = tuple(s), tuple(u_eq), tuple(u_sw)
        self.u = (u_eq[0] + u_sw[0], u_eq[1] + u_sw[1], u_eq[2] + u_sw[2])
        return self.u
