"""Offline flight of a scenario: the flight core against a trajectory, as fast as the CPU allows.

No clocks are read inside :func:`simulate` except to report the wall time it took; the flight
itself depends only on the configuration and the seed.  :func:`simulate_many` flies many
configurations as batches of vehicles on the same kernel, with the same figures.
"""

from __future__ import annotations

import enum
import functools
import time
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from fcu.analysis.metrics import TrackingMetrics
from fcu.config import Config, TrajectoryConfig
from fcu.core.batch_core import BatchCore
from fcu.core.kernel import SATURATION_STEPS, TRACE
from fcu.core.trajectory import make_trajectory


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
    history: History | None  # None from simulate_many (it keeps only the metrics)
    metrics: dict


# Steps per kernel call: the block of references and trace handed over at once, (STEPS, N, ...).
# Large enough that the Python around a call is nothing per step, small enough to stay in cache.
STEPS_PER_CALL = 1024


def simulate(cfg: Config, *, seed: int | None = None) -> SimResult:
    """Fly ``cfg.scenario`` with ``cfg.controller`` and return the history and the metrics."""
    return _fly([cfg], [seed], keep_history=True)[0]


def simulate_many(configs: Sequence[Config], seeds: Sequence[int | None] | None = None) -> list[SimResult]:
    """Each config's :func:`simulate` metrics (no history), flown as batches of vehicles: one batch
    per scenario and plant rate.  A vehicle's figures are those it has flown alone (to rounding)."""
    seeds = list(seeds) if seeds is not None else [None] * len(configs)
    groups: dict[tuple, list[int]] = {}
    for i, cfg in enumerate(configs):
        groups.setdefault((cfg.rates.plant_hz, cfg.scenario), []).append(i)
    results: list[SimResult | None] = [None] * len(configs)
    for members in groups.values():
        flown = _fly([configs[i] for i in members], [seeds[i] for i in members], keep_history=False)
        for i, result in zip(members, flown):
            results[i] = result
    return results  # type: ignore[return-value]


def _fly(configs: Sequence[Config], seeds: Sequence[int | None], *, keep_history: bool) -> list[SimResult]:
    """One batch: vehicles of one scenario and plant rate, each with its own config and seed.

    The reference is sampled once per step for the whole batch; the kernel flies STEPS_PER_CALL
    steps per call, returning early at a fault.  A vehicle that faulted is done: its figures stop
    at that step (as its own run would), and it is started afresh so that a diverged state does
    not stop every later call; it flies on outside the figures.
    """
    scenario = configs[0].scenario
    trajectory = make_trajectory(scenario.trajectory)
    start = trajectory.sample(0.0)
    position = (start.px, start.py, start.pz) if scenario.initial_state == "ref" else (0.0, 0.0, 0.0)
    n = len(configs)
    seeds = [cfg.disturbance.seed if seed is None else seed for cfg, seed in zip(configs, seeds)]
    core = BatchCore(configs, positions=[position] * n, yaws=[start.yaw] * n, seeds=seeds, airborne=True)
    dt = core.dt
    steps = round(scenario.duration_s / dt)
    wall0 = time.perf_counter()
    # step k tracks the sample at its start, k·dt; the history compares p after it with the next sample
    samples = _samples(scenario.trajectory, dt, steps, 0.0)
    # a predicting controller tracks the reference of k·dt + τ (the trajectory is known beforehand)
    leads = np.array([cfg.delay.input_delay_s if cfg.controller.predictor else 0.0 for cfg in configs])
    tracked = {lead: _samples(scenario.trajectory, dt, steps, lead) for lead in np.unique(leads).tolist()}
    figures = TrackingMetrics(n)
    ended = np.zeros(n, dtype=bool)
    flown = np.full(n, steps)
    finite = np.ones(n, dtype=bool)
    reasons: list[str | None] = [None] * n
    guard = [0] * n
    saturation = [0] * n
    traces = []
    k = 0
    while k < steps and not ended.all():
        k1 = min(steps, k + STEPS_PER_CALL)
        block = np.empty((k1 - k, n, samples.shape[1]))
        for lead, rows in tracked.items():
            block[:, leads == lead] = rows[k:k1, None, :]
        trace = core.run(block, stop_on_fault=True)
        done = trace.shape[0]
        valid = np.arange(k, k + done)[:, None] < flown[None, :]
        figures.add(np.arange(k + 1, k + done + 1) * dt, trace[:, :, TRACE.span("position")],
                    samples[k + 1:k + done + 1, None, 0:3], trace[:, :, TRACE.span("attitude")],
                    trace[:, :, TRACE.span("attitude_ref")], trace[:, :, TRACE.span("u_cmd")], valid)
        finite &= ~(valid & ~np.isfinite(trace).all(axis=2)).any(axis=0)
        if keep_history:
            traces.append(trace)
        k += done
        for i in [i for i, fault in enumerate(core.faults) if fault is not None]:
            if not ended[i]:
                ended[i], flown[i] = True, k
                reasons[i] = f"{core.faults[i]} at t = {k * dt:.3f} s"
                guard[i] = core.cascades[i].guard_activations
                saturation[i] = int(core.vehicles.outputs[i, SATURATION_STEPS])
            core.reset(i, position=position, yaw=start.yaw, airborne=True)
    wall = time.perf_counter() - wall0
    for i in np.flatnonzero(~ended).tolist():
        guard[i] = core.cascades[i].guard_activations
        saturation[i] = int(core.vehicles.outputs[i, SATURATION_STEPS])
    results = []
    for i, (cfg, tracking) in enumerate(zip(configs, figures.result())):
        status = ExitStatus.DIVERGED if ended[i] else ExitStatus.COMPLETE
        t_end = int(flown[i]) * dt
        metrics = {
            "controller": cfg.controller.type,
            "predictor": cfg.controller.predictor,
            "delay_s": cfg.delay.input_delay_s,
            "delay_model": cfg.delay.model,
            "seed": seeds[i],
            **tracking,
            "duration_s": t_end,
            "guard_activations": guard[i],
            "rotor_saturation_steps": saturation[i],
            "finite": status is ExitStatus.COMPLETE and bool(finite[i]),
            "exit_status": status.value,
            "sim_seconds": t_end,
            "wall_seconds": wall,
            "realtime_factor": t_end / wall if wall > 0 else None,
        }
        history = _history(np.concatenate(traces)[:flown[i], i], samples, dt) if keep_history else None
        results.append(SimResult(status, reasons[i], history, metrics))
    return results


@functools.lru_cache(maxsize=8)
def _samples(trajectory: TrajectoryConfig, dt: float, steps: int, lead: float) -> np.ndarray:
    """The reference at k·dt + lead for k = 0..steps (read-only).  Every batch of a scenario flies the
    same, so a sweep's worker samples it once instead of once per chunk (20,001 Python calls for 20 s)."""
    sampler = make_trajectory(trajectory)
    samples = np.array([sampler.sample(k * dt + lead) for k in range(steps + 1)], dtype=float)
    samples.flags.writeable = False
    return samples


def _history(trace: np.ndarray, samples: np.ndarray, dt: float) -> History:
    done = trace.shape[0]
    t = np.arange(1, done + 1) * dt  # the time after each step: steps·dt
    return History(t, trace[:, TRACE.span("position")], samples[1:done + 1, 0:3], trace[:, TRACE.span("attitude")],
                   trace[:, TRACE.span("attitude_ref")], trace[:, TRACE.span("u_cmd")])
