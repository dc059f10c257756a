"""One vehicle's flight core: controller -> input delay -> rotor limits -> plant, at a fixed step.

Pure: simulated time advances by ``dt`` per :meth:`FlightCore.step`; nothing here reads a clock or
does I/O.  ``fcu sim`` and the ``fcu run`` daemon both drive this class.  Core frame NWU/FLU.
"""

from __future__ import annotations

import math

from fcu.config import Config
from fcu.control.cascade import Cascade
from fcu.delay import make_input_delay
from fcu.disturbance import Disturbance
from fcu.mixer import Mixer
from fcu.plant import make_plant
from fcu.reference import Reference

U4 = tuple[float, float, float, float]
_OFF: U4 = (0.0, 0.0, 0.0, 0.0)
# Beyond these the state is called diverged (a controller/delay mismatch, not flight).
MAX_SPEED_M_S = 100.0
MAX_BODY_RATE_RAD_S = 100.0


class FlightCore:
    """Plant, disturbance, input delay, mixer and the paper's cascade for one vehicle.

    ``airborne``: the input before t = 0 is hover thrust (mg, 0, 0, 0), as in the paper's scenario;
    otherwise the motors were off.  After each step read ``t``, ``plant`` (state), ``cascade``
    (controller terms), ``u_cmd`` (controller output), ``u_applied`` (after delay and rotor limits),
    ``rotor_thrusts``, ``saturated``, ``saturation_steps``, ``fault``.
    """

    def __init__(
        self,
        cfg: Config,
        *,
        position: tuple[float, float, float] = (0.0, 0.0, 0.0),
        yaw: float = 0.0,
        seed: int | None = None,
        airborne: bool = False,
    ) -> None:
        self.cfg = cfg
        self.dt = 1.0 / cfg.rates.plant_hz
        self.control_every = round(cfg.rates.plant_hz / cfg.rates.control_hz)
        self.t = 0.0
        self.steps = 0
        self.plant = make_plant(cfg.vehicle, position, yaw)
        self.disturbance = Disturbance(cfg.disturbance, seed)
        self.mixer = Mixer(cfg.vehicle)
        self.cascade = Cascade(cfg, self.dt * self.control_every)
        hover: U4 = (cfg.vehicle.mass_kg * cfg.vehicle.gravity_m_s2, 0.0, 0.0, 0.0)
        self.u_cmd: U4 = hover if airborne else _OFF
        self.delay = make_input_delay(cfg.delay.model, cfg.delay.input_delay_s, self.dt, self.u_cmd)
        self.u_applied: U4 = self.u_cmd
        self.rotor_thrusts = self.mixer.rotor_thrusts(*self.u_cmd)
        self.saturated = False
        self.saturation_steps = 0
        self.engaged = False
        self.fault: str | None = None

    @property
    def guard_activations(self) -> int:
        return self.cascade.guard_activations

    def configure(self, cfg: Config) -> None:
        """Apply a changed configuration at once (gains, limits, delay) without resetting the flight."""
        self.cfg = cfg
        self.cascade.configure(cfg)
        self.mixer = Mixer(cfg.vehicle)
        if (cfg.delay.model, cfg.delay.input_delay_s) != (self.delay.model, self.delay.delay_s):
            self.delay = make_input_delay(cfg.delay.model, cfg.delay.input_delay_s, self.dt, self.delay.last_output())

    def step(self, ref: Reference | None) -> None:
        """Advance one plant step.  ``ref`` None = motors off (disarmed, or armed idle on the ground)."""
        plant = self.plant
        if ref is None:
            self.engaged = False
            self.u_cmd = _OFF
        elif self.steps % self.control_every == 0 or not self.engaged:
            roll, pitch, yaw, droll, dpitch, dyaw = plant.euler_and_rates()
            if not self.engaged:
                self.cascade.reset((roll, pitch, yaw))
                self.engaged = True
            u = self.cascade.update(
                (plant.x, plant.y, plant.z), (plant.vx, plant.vy, plant.vz),
                (roll, pitch, yaw), (droll, dpitch, dyaw), ref,
            )
            if math.isfinite(u[0] + u[1] + u[2] + u[3]):
                self.u_cmd = u
            else:
                self.fault = "controller output not finite"
                self.engaged = False
                self.u_cmd = _OFF
        plant.set_disturbance(*self.disturbance.next())
        saturated = False
        for duration, u in self.delay.push(self.u_cmd):
            thrusts, applied, sat = self.mixer.allocate(*u)
            plant.step(duration, *applied)
            saturated |= sat
        self.rotor_thrusts, self.u_applied, self.saturated = thrusts, applied, saturated
        self.saturation_steps += saturated
        self.steps += 1
        self.t = self.steps * self.dt
        if self.fault is None:
            self.fault = self._divergence()

    def _divergence(self) -> str | None:
        p = self.plant
        if not p.is_finite():
            return "state not finite"
        if p.vx * p.vx + p.vy * p.vy + p.vz * p.vz > MAX_SPEED_M_S**2:
            return f"state diverged: speed above {MAX_SPEED_M_S:.0f} m/s"
        rates = p.body_rates()
        if max(abs(rates[0]), abs(rates[1]), abs(rates[2])) > MAX_BODY_RATE_RAD_S:
            return f"state diverged: body rate above {MAX_BODY_RATE_RAD_S:.0f} rad/s"
        return None

    def clear_fault(self) -> None:
        """Acknowledge a fault (the caller has acted on it); the controller re-engages from scratch."""
        self.fault = None
        self.engaged = False
