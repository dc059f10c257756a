"""N vehicles' flight cores in one set of arrays, stepped together by one kernel call.

Each vehicle has its own configuration (gains, limits, delay, disturbance, mass and inertia), start
and disturbance seed; all share the plant step.  :meth:`BatchCore.step` advances every vehicle by
one step (each flies the reference in its row of ``vehicles.reference`` when its command is
``FLY``); :meth:`BatchCore.run` flies a whole block of per-vehicle reference samples in one call
and returns the trace.  Python touches a vehicle only when the kernel reports an event for it (a
fault, a used-up disturbance block).  The per-vehicle Python objects (``plants[i]``,
``cascades[i]``, ...) are views of vehicle i's rows, for telemetry.  Core frame NWU/FLU.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from fcu.config import Config
from fcu.core import compiling
from fcu.core.control.cascade import PARAMS, REGISTERS, Cascade
from fcu.core.control.predictor import LINE, PREDICTOR, Predictor, line_rows
from fcu.core.disturbance import BLOCK, COLUMNS, DRAWS, Disturbance
from fcu.core.input_delay import DELAY, InputDelay, make_input_delay, ring_rows
from fcu.core.kernel import (
    COMMAND,
    CONTROL_EVERY,
    CONTROLLER_FAULT,
    CORE,
    CURSOR,
    ENGAGED,
    FAULT,
    FAULTED,
    FAULTS,
    FLY,
    OUTPUTS,
    REFERENCE,
    REFILL,
    ROTORS,
    STATUS,
    TRACE,
    U_APPLIED,
    U_CMD,
    Vehicles,
)
from fcu.core.mixer import MIXER, Mixer
from fcu.core.plant import CONSTANTS, STATE, Plant, make_plant

Position = tuple[float, float, float]


class BatchCore:
    """The flight cores of ``len(configs)`` vehicles; vehicle i starts at ``positions[i]`` (NWU, m)
    with heading ``yaws[i]`` (rad), its disturbance seeded with ``seeds[i]`` (None: its config's
    seed), hovering if ``airborne[i]`` (the input before t = 0 is (mg, 0, 0, 0)) or with the motors
    off.  Every vehicle starts with command ``OFF`` (``vehicles.status[i, COMMAND]``)."""

    def __init__(self, configs: Sequence[Config], *, positions: Sequence[Position] | None = None,
                 yaws: Sequence[float] | None = None, seeds: Sequence[int | None] | None = None,
                 airborne: Sequence[bool] | bool = False, compile: bool = True) -> None:
        n = len(configs)
        if n < 1:
            raise ValueError("a batch needs at least one vehicle")
        plant_hz = {cfg.rates.plant_hz for cfg in configs}
        if len(plant_hz) != 1:
            raise ValueError(f"the vehicles of a batch share one plant rate, not {sorted(plant_hz)}")
        if compile:
            compiling.ensure_compiled(CORE)
            compiling.ensure_compiled(DRAWS)
        self.dt = 1.0 / plant_hz.pop()
        rows = max(2, *(ring_rows(c.delay.model, c.delay.input_delay_s, self.dt) for c in configs))
        predictor_rows = max(1, *(line_rows(c, self.dt) for c in configs))
        self.vehicles = Vehicles(
            state=STATE.zeros(n), constants=CONSTANTS.zeros(n), registers=REGISTERS.zeros(n, 3),
            params=PARAMS.zeros(n), mixer=MIXER.zeros(n), delay_line=np.zeros((n, rows, 4)),
            delay_state=DELAY.zeros(n), disturbance=np.zeros((n, BLOCK, COLUMNS)), predictor=PREDICTOR.zeros(n),
            predictor_line=np.zeros((n, predictor_rows, LINE.size)), reference=REFERENCE.zeros(n),
            status=np.zeros((n, STATUS.size), dtype=np.int64), outputs=OUTPUTS.zeros(n),
        )
        self.n = n
        self.steps = 0
        self.configs: list[Config] = list(configs)
        self.plants: list[Plant] = [None] * n  # type: ignore[list-item]
        self.cascades: list[Cascade] = [None] * n  # type: ignore[list-item]
        self.mixers: list[Mixer] = [None] * n  # type: ignore[list-item]
        self.delays: list[InputDelay] = [None] * n  # type: ignore[list-item]
        self.predictors: list[Predictor] = [None] * n  # type: ignore[list-item]
        self.disturbances: list[Disturbance] = [None] * n  # type: ignore[list-item]
        self.seeds: list[int | None] = list(seeds) if seeds is not None else [None] * n
        self.faults: list[str | None] = [None] * n
        self.fault_steps: list[int | None] = [None] * n
        positions = positions if positions is not None else [(0.0, 0.0, 0.0)] * n
        yaws = yaws if yaws is not None else [0.0] * n
        flying = [airborne] * n if isinstance(airborne, bool) else list(airborne)
        for i, cfg in enumerate(configs):
            self.reset(i, cfg, positions[i], yaws[i], airborne=flying[i])

    @property
    def t(self) -> float:
        """Simulated time, s."""
        return self.steps * self.dt

    def reset(self, i: int, cfg: Config | None = None, position: Position = (0.0, 0.0, 0.0), yaw: float = 0.0,
              *, airborne: bool = False) -> None:
        """Vehicle i anew (its config, or ``cfg``): at rest at ``position``, controller disengaged,
        delay line and disturbance stream from their start, fault cleared; its command is kept
        (a new batch starts with every command ``OFF``)."""
        cfg = self.configs[i] if cfg is None else cfg
        self.configs[i] = cfg
        v = self.vehicles
        control_every = round(cfg.rates.plant_hz / cfg.rates.control_hz)
        self.plants[i] = make_plant(cfg.vehicle, position, yaw, v.state[i], v.constants[i],
                                    body_drag_kg_m=_body_drag(cfg))
        seed = self.seeds[i]
        self.disturbances[i] = Disturbance(cfg.disturbance, seed, v.disturbance[i], dt=self.dt)
        self.mixers[i] = Mixer(cfg.vehicle, v.mixer[i])
        v.registers[i] = 0.0
        self.cascades[i] = Cascade(cfg, self.dt * control_every, v.registers[i], v.params[i])
        u = (cfg.vehicle.mass_kg * cfg.vehicle.gravity_m_s2, 0.0, 0.0, 0.0) if airborne else (0.0, 0.0, 0.0, 0.0)
        self._set_delay(i, cfg, u)
        self._set_predictor(i, cfg, u)
        v = self.vehicles
        out = v.outputs[i]
        out[:] = 0.0
        out[U_CMD:U_CMD + 4] = u
        out[U_APPLIED:U_APPLIED + 4] = u
        out[ROTORS:ROTORS + 4] = self.mixers[i].rotor_thrusts(*u)
        command = v.status[i, COMMAND]
        v.status[i] = 0
        v.status[i, COMMAND], v.status[i, CONTROL_EVERY] = command, control_every
        self.faults[i] = self.fault_steps[i] = None

    def configure(self, i: int, cfg: Config) -> None:
        """Apply a changed configuration to vehicle i at once (gains, limits, delay) without resetting its flight."""
        self.configs[i] = cfg
        self.cascades[i].configure(cfg)
        self.mixers[i] = Mixer(cfg.vehicle, self.vehicles.mixer[i])
        delay = self.delays[i]
        if (cfg.delay.model, cfg.delay.input_delay_s) != (delay.model, delay.delay_s):
            self._set_delay(i, cfg, delay.last_output())
        predictor = self.predictors[i]
        if line_rows(cfg, self.dt) > self.vehicles.predictor_line.shape[1] or (cfg.controller.predictor
                                                                               and not predictor.on):
            # its ring held no commands while it was off: it starts from the latest one
            self._set_predictor(i, cfg, tuple(self.vehicles.outputs[i, U_CMD:U_CMD + 4].tolist()))
        else:
            predictor.configure(cfg, self.dt, _body_drag(cfg))

    def _set_delay(self, i: int, cfg: Config, initial: tuple[float, float, float, float]) -> None:
        rows = ring_rows(cfg.delay.model, cfg.delay.input_delay_s, self.dt)
        v = self.vehicles
        if rows > v.delay_line.shape[1]:
            # a longer delay than any so far: every vehicle's ring moves to a longer line
            line = np.zeros((self.n, rows, 4))
            line[:, :v.delay_line.shape[1]] = v.delay_line
            self.vehicles = v = v._replace(delay_line=line)
            for j, delay in enumerate(self.delays):
                if delay is not None:
                    delay.line = line[j]
        self.delays[i] = make_input_delay(cfg.delay.model, cfg.delay.input_delay_s, self.dt, initial,
                                          v.delay_line[i], v.delay_state[i])

    def _set_predictor(self, i: int, cfg: Config, initial: tuple[float, float, float, float]) -> None:
        rows = line_rows(cfg, self.dt)
        v = self.vehicles
        if rows > v.predictor_line.shape[1]:
            # a longer prediction than any so far: every vehicle's ring moves to a longer line
            line = np.zeros((self.n, rows, LINE.size))
            line[:, :v.predictor_line.shape[1]] = v.predictor_line
            self.vehicles = v = v._replace(predictor_line=line)
            for j, predictor in enumerate(self.predictors):
                if predictor is not None:
                    predictor.line = line[j]
        self.predictors[i] = Predictor(cfg, self.dt, v.predictor[i], v.predictor_line[i], initial, _body_drag(cfg))

    def step(self) -> int:
        """Advance every vehicle one plant step; returns the kernel's event bits (handled already)."""
        events = CORE.kernels.step(self.vehicles, self.steps)
        self.steps += 1
        if events:
            self.handle(events)
        return events

    def run(self, references: np.ndarray, *, stop_on_fault: bool = False) -> np.ndarray:
        """Fly every vehicle through ``references`` (K, N, REFERENCE.size; vehicle i tracks
        ``references[k, i]`` in step k, command ``FLY``) in as few kernel calls as the events allow.
        Returns the trace (k, N, TRACE.size) of the k steps flown: all K, or up to the first fault
        when ``stop_on_fault``.  ``faults``/``fault_steps`` say which vehicle faulted, and when."""
        references = np.ascontiguousarray(references, dtype=float)
        if references.ndim != 3 or references.shape[1:] != (self.n, REFERENCE.size):
            raise ValueError(f"references must be (steps, {self.n}, {REFERENCE.size}), not {references.shape}")
        trace = np.zeros((references.shape[0], self.n, TRACE.size))
        self.vehicles.status[:, COMMAND] = FLY
        done = 0
        while done < references.shape[0]:
            k, events = CORE.kernels.run(self.vehicles, self.steps, references[done:], trace[done:])
            done += k
            self.steps += k
            if events:
                self.handle(events)
                if stop_on_fault and events & FAULTED:
                    break
        return trace[:done]

    def handle(self, events: int) -> list[int]:
        """Act on the kernel's events: refill used-up disturbance blocks, name new faults.  Returns
        the vehicles whose fault is new (``faults[i]``)."""
        faulted = []
        status = self.vehicles.status
        if events & REFILL:
            for i in np.flatnonzero(status[:, CURSOR] >= BLOCK).tolist():
                self.disturbances[i].refill()
                status[i, CURSOR] = 0
        if events & FAULTED:
            for i in np.flatnonzero(status[:, FAULT]).tolist():
                code = int(status[i, FAULT])
                status[i, FAULT] = 0
                if code == CONTROLLER_FAULT or self.faults[i] is None:
                    self.faults[i] = FAULTS[code]
                    self.fault_steps[i] = self.steps
                    faulted.append(i)
        return faulted

    def clear_fault(self, i: int) -> None:
        """Acknowledge vehicle i's fault (the caller has acted on it); its controller re-engages from scratch."""
        self.faults[i] = self.fault_steps[i] = None
        self.vehicles.status[i, ENGAGED] = 0


def _body_drag(cfg: Config) -> float:
    """½ρ·C_d·A of the vehicle's quadratic body drag (kg/m; 0: none)."""
    wind = cfg.disturbance.wind
    return 0.5 * wind.air_density_kg_m3 * wind.drag_area_m2
