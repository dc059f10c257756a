"""Offline flight of a scenario: the flight core against a trajectory, as fast as the CPU allows.

No clocks are read inside :func:`simulate` except to report the wall time it took; the flight
itself depends only on the configuration and the seed.
"""

from __future__ import annotations

import enum
import time
from dataclasses import dataclass

import numpy as np

from fcu.config import Config
from fcu.flight_core import FlightCore
from fcu.metrics import tracking_metrics
from fcu.trajectory import make_trajectory


class ExitStatus(enum.Enum):
    COMPLETE = "complete"
    DIVERGED = "diverged"


@dataclass(frozen=True)
class History:
    """Per-step samples, core frame NWU: t (N,), position/position_ref (N, 3) m, attitude and the
    raw eq.-(13) attitude reference (N, 3) rad, inputs U as commanded (N, 4)."""

    t: np.ndarray
    position: np.ndarray
    position_ref: np.ndarray
    attitude: np.ndarray
    attitude_ref: np.ndarray
    inputs: np.ndarray


@dataclass(frozen=True)
class SimResult:
    status: ExitStatus
    reason: str | None
    history: History
    metrics: dict


def simulate(cfg: Config, *, seed: int | None = None) -> SimResult:
    """Fly ``cfg.scenario`` with ``cfg.controller`` and return the history and the metrics."""
    scenario = cfg.scenario
    trajectory = make_trajectory(scenario.trajectory)
    start = trajectory.sample(0.0)
    position = (start.px, start.py, start.pz) if scenario.initial_state == "ref" else (0.0, 0.0, 0.0)
    seed = cfg.disturbance.seed if seed is None else seed
    core = FlightCore(cfg, position=position, yaw=start.yaw, seed=seed, airborne=True)
    steps = round(scenario.duration_s / core.dt)
    plant, cascade, sample = core.plant, core.cascade, trajectory.sample
    rows = []
    append = rows.append
    status, reason = ExitStatus.COMPLETE, None
    wall0 = time.perf_counter()
    for _ in range(steps):
        ref = sample(core.t)
        core.step(ref)
        roll, pitch, yaw = plant.euler()
        att_ref = cascade.attitude_ref
        append((core.t, plant.x, plant.y, plant.z, ref.px, ref.py, ref.pz, roll, pitch, yaw,
                att_ref[0], att_ref[1], att_ref[2], *core.u_cmd))
        if core.fault is not None:
            status, reason = ExitStatus.DIVERGED, f"{core.fault} at t = {core.t:.3f} s"
            break
    wall = time.perf_counter() - wall0
    data = np.array(rows, dtype=float)
    history = History(data[:, 0], data[:, 1:4], data[:, 4:7], data[:, 7:10], data[:, 10:13], data[:, 13:17])
    finite = status is ExitStatus.COMPLETE and bool(np.isfinite(data).all())
    metrics = {
        "controller": cfg.controller.type,
        "delay_s": cfg.delay.input_delay_s,
        "delay_model": cfg.delay.model,
        "seed": seed,
        **tracking_metrics(history.t, history.position, history.position_ref, history.attitude,
                           history.attitude_ref, history.inputs),
        "duration_s": core.t,
        "guard_activations": core.guard_activations,
        "rotor_saturation_steps": core.saturation_steps,
        "finite": finite,
        "exit_status": status.value,
        "sim_seconds": core.t,
        "wall_seconds": wall,
        "realtime_factor": core.t / wall if wall > 0 else None,
    }
    return SimResult(status, reason, history, metrics)
