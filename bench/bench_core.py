#!/usr/bin/env python3
"""Benchmark of the flight core (plant + controller + delay + mixer at 1 kHz) on the paper scenario.

A script, not a test: ``python bench/bench_core.py [--runs N] [--json FILE] [--no-startup] [--delay-s S]
[--predictor]``.  ``--delay-s``/``--predictor`` fly the paper scenario with that input delay / with the
delay predictor (``controller.predictor``; no breakdown then: the replay knows only the plain cascade).
It reports

* ``steps_per_s``: :meth:`FlightCore.step` calls per second against the paper's reference (the
  references are sampled beforehand, so this is plant + controller + delay + mixer + disturbance);
* ``vehicle_steps_per_s``: vehicle-steps per second of a batch of N paper vehicles (``--vehicles``),
  stepped one plant step per kernel call (the daemon's way) and flown through a block of reference
  samples per call (offline runs);
* ``realtime_factor``: simulated / wall seconds of ``simulate(load_config("paper"))``
  (20 s at 1 kHz, the figure ``fcu sim`` prints), median of ``--runs`` runs, with its tracking error
  so that a speed-up that changed the flight shows;
* ``breakdown_us``: µs per step of the paper flight: the trajectory sample; the Python part of
  ``FlightCore.step``; the dispatch of its one kernel call (a compiled no-op with the same
  parameters); the kernel's compiled work (kernel call minus dispatch), then split by piece
  (controller with its attitude feedback, delay, mixer, plant, checks): the recorded flight is
  replayed through each piece alone in a compiled loop, each fed what the piece before produced,
  and must end in the very state ``FlightCore.step`` ended in; and what ``simulate`` spends per
  step on recording the history.  Every figure is a loop over all steps timed as a whole, the
  least of ``--runs`` runs (``_core_breakdown.py``; on an older checkout without the compiled kernel,
  each component through its Python entry point, ``Cascade.update``, ``plant.step``, ..., one
  ``perf_counter`` pair around each);
* ``startup_s``: wall time of ``python -m fcu sim --duration 0.1`` with an empty compile cache (cold:
  what a fresh clone pays once) and again with that cache filled (warm), in a private cache
  directory (``NUMBA_CACHE_DIR``), so the checkout's own cache is left alone.

The figures other than the breakdown use only the public API, so the same script measures an
older checkout (copy it and ``_core_breakdown.py`` there and run it with ``PYTHONPATH`` on that checkout).
Take the median of a few runs on a quiet machine: the figures move by 10-20 % under load.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from _core_breakdown import breakdown, derive, start

ROOT = Path(__file__).resolve().parent.parent
PAPER = ROOT / "configs" / "paper.yaml"


def steps_per_second(cfg, steps: int) -> float:  # noqa: ANN001
    core, trajectory = start(cfg)
    refs = [trajectory.sample(k * core.dt) for k in range(steps)]
    step = core.step
    t0 = time.perf_counter()
    for ref in refs:
        step(ref)
    return steps / (time.perf_counter() - t0)


def vehicle_steps_per_second(cfg, n: int, steps: int) -> dict[str, float]:  # noqa: ANN001
    """Vehicle-steps per second of a batch of ``n`` paper vehicles (own disturbance seeds, 2 m
    apart, each holding its own position): stepped one plant step per call (:meth:`BatchCore.step`,
    the daemon's way) and flown through a block of reference samples in one call (:meth:`BatchCore.run`)."""
    import numpy as np

    from fcu.core.batch_core import BatchCore
    from fcu.core.kernel import COMMAND, FLY, REFERENCE

    positions = [(0.0, 2.0 * i, 2.0) for i in range(n)]
    references = np.zeros((steps, n, REFERENCE.size))
    references[:, :, 0:3] = positions

    def batch():  # noqa: ANN202
        b = BatchCore([cfg] * n, positions=positions, seeds=list(range(n)), airborne=True)
        b.vehicles.status[:, COMMAND] = FLY
        b.vehicles.reference[:] = references[0]
        return b

    # CPU seconds of this thread (the kernels run in it), so that other load on the machine counts less
    stepped = batch()
    t0 = time.thread_time()
    for _ in range(steps):
        stepped.step()
    step_rate = n * steps / (time.thread_time() - t0)
    ran = batch()
    t0 = time.thread_time()
    ran.run(references)
    run_rate = n * steps / (time.thread_time() - t0)
    if stepped.vehicles.state.tolist() != ran.vehicles.state.tolist():
        raise SystemExit("BatchCore.step and BatchCore.run flew differently")
    return {"step": step_rate, "run": run_rate}


def realtime_factor(cfg) -> tuple[float, float]:  # noqa: ANN001
    from fcu.app.simulation import simulate

    metrics = simulate(cfg).metrics
    return metrics["realtime_factor"], metrics["position_rmse_after_5s_m"]


def startup(python: str) -> dict[str, float]:
    """Wall seconds of ``fcu sim --duration 0.1``: cold (empty compile cache), then warm."""
    out = {}
    with tempfile.TemporaryDirectory() as cache:
        env = {**os.environ, "NUMBA_CACHE_DIR": cache}
        for label in ("cold", "warm"):
            t0 = time.perf_counter()
            proc = subprocess.run([python, "-m", "fcu", "sim", "--config", str(PAPER), "--duration", "0.1"],
                                  capture_output=True, text=True, env=env, cwd=ROOT)
            out[label] = time.perf_counter() - t0
            if proc.returncode != 0:
                raise SystemExit(f"fcu sim failed: {proc.stderr.strip()}")
    t0 = time.perf_counter()
    subprocess.run([python, "-c", "import fcu.core.flight_core"], check=True, capture_output=True, cwd=ROOT)
    out["import fcu.core.flight_core"] = time.perf_counter() - t0
    return out


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--runs", type=int, default=5, help="runs per figure; the median is reported")
    parser.add_argument("--json", type=Path, help="also write the figures as JSON")
    parser.add_argument("--no-startup", action="store_true", help="skip the cold/warm start measurement")
    parser.add_argument("--delay-s", type=float, help="fly with this input delay (delay.input_delay_s)")
    parser.add_argument("--predictor", action="store_true", help="fly with controller.predictor: true")
    parser.add_argument("--vehicles", default="1,10,100,1000",
                        help="batch sizes for the vehicle-steps/s figures (comma-separated; '' for none)")
    args = parser.parse_args()
    from fcu.config import load_config, with_override

    cfg = load_config(PAPER)
    if args.delay_s is not None:
        cfg = with_override(cfg, "delay.input_delay_s", args.delay_s)
    if args.predictor:
        cfg = with_override(cfg, "controller.predictor", True)
    steps = round(cfg.scenario.duration_s * cfg.rates.plant_hz)
    report: dict = {"python": sys.version.split()[0], "scenario": str(PAPER.relative_to(ROOT)), "steps": steps}
    if not args.no_startup:
        report["startup_s"] = startup(sys.executable)
    t0 = time.perf_counter()
    import fcu.core.flight_core  # noqa: F401

    t1 = time.perf_counter()
    start(cfg)  # the first FlightCore compiles its kernel, or loads it from the cache
    report["import_s"] = t1 - t0
    report["first_flight_core_s"] = time.perf_counter() - t1
    report["steps_per_s"] = statistics.median(steps_per_second(cfg, steps) for _ in range(args.runs))
    report["vehicle_steps_per_s"] = {}
    for n in (int(x) for x in args.vehicles.split(",") if x.strip()):
        block = max(2000, 400_000 // n)  # past a disturbance block, so refills count
        runs_n = [vehicle_steps_per_second(cfg, n, block) for _ in range(args.runs)]
        report["vehicle_steps_per_s"][n] = {way: statistics.median(r[way] for r in runs_n) for way in ("step", "run")}
    runs = [realtime_factor(cfg) for _ in range(args.runs)]
    report["realtime_factor"] = statistics.median(r for r, _ in runs)
    report["realtime_factor_runs"] = [round(r, 1) for r, _ in runs]
    report["position_rmse_after_5s_m"] = runs[0][1]
    report["delay_s"], report["predictor"] = cfg.delay.input_delay_s, cfg.controller.predictor
    report["breakdown_us"] = {}
    if not args.predictor:
        breakdown(cfg, 10)  # compiles what the breakdown calls
        parts = [breakdown(cfg, steps) for _ in range(args.runs)]
        # the least of the runs for each timed loop: load on the machine only ever adds to them
        report["breakdown_us"] = derive({name: min(p[name] for p in parts) for name in parts[0]})
    report["flight_core_step_us"] = 1e6 / report["steps_per_s"]
    report["simulate_step_us"] = 1e6 / (report["realtime_factor"] * cfg.rates.plant_hz)
    if "trajectory sample" in report["breakdown_us"]:
        report["breakdown_us"]["simulate: recording the history"] = (
            report["simulate_step_us"] - report["flight_core_step_us"] - report["breakdown_us"]["trajectory sample"])

    print(f"paper scenario, {steps} steps at {cfg.rates.plant_hz:g} Hz, delay {cfg.delay.input_delay_s * 1e3:g} ms"
          f"{' with the predictor' if cfg.controller.predictor else ''}, Python {report['python']}, "
          f"median of {args.runs}")
    if "startup_s" in report:
        s = report["startup_s"]
        print(f"  fcu sim --duration 0.1   cold {s['cold']:.2f} s   warm {s['warm']:.2f} s   "
              f"(import fcu.core.flight_core {s['import fcu.core.flight_core']:.2f} s)")
    print(f"  in this process          import {report['import_s']:.2f} s, "
          f"first FlightCore {report['first_flight_core_s']:.2f} s (compile or cache load)")
    print(f"  FlightCore.step          {report['steps_per_s']:,.0f} steps/s  "
          f"({report['flight_core_step_us']:.2f} us/step)")
    for n, rates in report["vehicle_steps_per_s"].items():
        print(f"  BatchCore, {n:4d} vehicles  {rates['step']:12,.0f} vehicle-steps/s stepped, {rates['run']:12,.0f} run"
              f"  ({1e6 / rates['step']:.2f} / {1e6 / rates['run']:.2f} us per vehicle-step)")
    print(f"  simulate(paper.yaml)     {report['realtime_factor']:.0f}x real time  "
          f"({report['simulate_step_us']:.2f} us/step; runs {report['realtime_factor_runs']})")
    print(f"                           position_rmse_after_5s_m = {report['position_rmse_after_5s_m']:.5f}")
    print("  breakdown, us/step (kernel pieces: replayed in compiled loops):")
    for name, value in report["breakdown_us"].items():
        print(f"    {name:32s} {value:7.2f}")
    if args.json is not None:
        args.json.write_text(json.dumps(report, indent=2) + "\n")
    ok = math.isfinite(report["realtime_factor"])
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
