"""The input delay of the paper (eq. 6): the plant receives u(t − τ) instead of u(t).

Both models act on the four inputs U = (U_T, U_φ, U_θ, U_ψ), which the controller holds constant over
each plant step (zero-order hold).  Before t = 0 the input is ``initial`` (hover: (mg, 0, 0, 0)).
``push(u)`` takes the input of the step that starts now and returns what the plant receives during
that step, as segments ``[(duration_s, U), ...]`` that add up to the step.

* :class:`TransportDelay` is exact: τ need not be a multiple of the step; when it is not, the step is
  split where the delayed input changes.
* :class:`PadeDelay` is the first-order Padé model, u(t − τ) ≈ η − u with η̇ = −(2/τ)η + (4/τ)u.  η
  is propagated exactly under the zero-order hold (explicit integration is unstable for τ = 20 µs
  and a 1 ms step), and the plant receives the step's mean of η − u, the exact integral of the
  model's output over the step.
"""

from __future__ import annotations

import math
from collections import deque

U4 = tuple[float, float, float, float]


class TransportDelay:
    """An exact delay line: output(t) = input(t − τ) for a zero-order-held input of step ``dt``."""

    model = "transport"

    def __init__(self, delay_s: float, dt: float, initial: U4) -> None:
        self.delay_s = delay_s
        self.dt = dt
        whole = math.floor(delay_s / dt)
        frac = delay_s - whole * dt
        tol = 1e-6 * dt
        if dt - frac < tol:
            whole, frac = whole + 1, 0.0
        elif frac < tol:
            frac = 0.0
        self._whole = whole
        self._frac = frac
        # history[-1] is the newest input, history[0] the one delayed by whole + 1 steps
        self._history: deque[U4] = deque([initial] * (whole + 2), maxlen=whole + 2)

    def push(self, u: U4) -> list[tuple[float, U4]]:
        history = self._history
        history.append(u)
        if self._frac == 0.0:
            return [(self.dt, history[1])]
        return [(self._frac, history[0]), (self.dt - self._frac, history[1])]

    def last_output(self) -> U4:
        """The input the plant receives at the end of the latest step."""
        return self._history[1]


class PadeDelay:
    """First-order Padé approximation of e^{−τs}, per input channel, with exact ZOH propagation."""

    model = "pade"

    def __init__(self, delay_s: float, dt: float, initial: U4) -> None:
        if delay_s <= 0.0:
            raise ValueError("PadeDelay needs delay_s > 0")
        self.delay_s = delay_s
        self.dt = dt
        decay = math.exp(-2.0 * dt / delay_s)
        self._decay = decay
        # mean over a step of (η(t) − 2u) relative to its value at the step's start
        self._mean_factor = (1.0 - decay) * delay_s / (2.0 * dt)
        self._eta = [2.0 * v for v in initial]  # the model's steady state for the pre-start input
        self._last: U4 = initial

    def push(self, u: U4) -> list[tuple[float, U4]]:
        eta, decay, mean = self._eta, self._decay, self._mean_factor
        out = []
        for i in range(4):
            ui = u[i]
            target = 2.0 * ui
            e0 = eta[i]
            out.append(target + (e0 - target) * mean - ui)
            eta[i] = target + (e0 - target) * decay
        self._last = (out[0], out[1], out[2], out[3])
        return [(self.dt, self._last)]

    def last_output(self) -> U4:
        return self._last


InputDelay = TransportDelay | PadeDelay


def make_input_delay(model: str, delay_s: float, dt: float, initial: U4) -> InputDelay:
    """The delay model named by ``model`` ("transport" or "pade")."""
    if model == "pade":
        return PadeDelay(delay_s, dt, initial)
    return TransportDelay(delay_s, dt, initial)
