#!/usr/bin/env python3
"""Benchmark of the flight core (plant + controller + delay + mixer at 1 kHz) on the paper scenario.

A script, not a test: ``python bench/bench_core.py [--runs N] [--json FILE] [--no-startup]``.  It reports

* ``steps_per_s``: :meth:`FlightCore.step` calls per second against the paper's reference (the
  references are sampled beforehand, so this is plant + controller + delay + mixer + disturbance);
* ``realtime_factor``: simulated / wall seconds of ``simulate(load_config("configs/paper.yaml"))``
  (20 s at 1 kHz, the figure ``fcu sim`` prints), median of ``--runs`` runs, with its tracking error
  so that a speed-up that changed the flight shows;
* ``breakdown_us``: µs per step of each component, timed in the real closed loop through the
  components' own Python entry points (``Cascade.update``, ``delay.push``, ``Mixer.allocate``,
  ``plant.step``, ...), one ``perf_counter`` pair around each, the pair's own cost subtracted.  This
  loop does what one ``FlightCore.step`` does, call by call, and is checked to end in the very
  same state; ``FlightCore.step`` itself runs all of it in one compiled call, so its figure is
  smaller than the sum;
* ``startup_s``: wall time of ``python -m fcu sim --duration 0.1`` with an empty compile cache (cold:
  what a fresh clone pays once) and again with that cache filled (warm), in a private cache
  directory (``NUMBA_CACHE_DIR``), so the checkout's own cache is left alone.

Only the public API is used, so the same script measures an older checkout (``PYTHONPATH=...``).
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

ROOT = Path(__file__).resolve().parent.parent
PAPER = ROOT / "configs" / "paper.yaml"


def _start(cfg):  # noqa: ANN001, ANN202
    from fcu.flight_core import FlightCore
    from fcu.trajectory import make_trajectory

    trajectory = make_trajectory(cfg.scenario.trajectory)
    ref0 = trajectory.sample(0.0)
    core = FlightCore(cfg, position=(ref0.px, ref0.py, ref0.pz), yaw=ref0.yaw, seed=cfg.disturbance.seed, airborne=True)
    return core, trajectory


def steps_per_second(cfg, steps: int) -> float:  # noqa: ANN001
    core, trajectory = _start(cfg)
    refs = [trajectory.sample(k * core.dt) for k in range(steps)]
    step = core.step
    t0 = time.perf_counter()
    for ref in refs:
        step(ref)
    return steps / (time.perf_counter() - t0)


def realtime_factor(cfg) -> tuple[float, float]:  # noqa: ANN001
    from fcu.simulation import simulate

    metrics = simulate(cfg).metrics
    return metrics["realtime_factor"], metrics["position_rmse_after_5s_m"]


def breakdown(cfg, steps: int) -> dict[str, float]:  # noqa: ANN001
    """µs per step of each component in the closed loop (control at every plant step, as in the paper)."""
    pc = time.perf_counter
    pair = min(_pair_cost() for _ in range(5))
    core, trajectory = _start(cfg)
    if core.control_every != 1:
        raise SystemExit("the breakdown assumes controller rate = plant rate")
    plant, cascade, delay, mixer, disturbance = core.plant, core.cascade, core.delay, core.mixer, core.disturbance
    names = ("trajectory", "attitude feedback", "controller", "disturbance", "delay", "mixer", "plant", "checks")
    total = dict.fromkeys(names, 0.0)
    cascade.reset(plant.euler())
    for k in range(steps):
        t0 = pc()
        ref = trajectory.sample(k * core.dt)
        t1 = pc()
        roll, pitch, yaw, droll, dpitch, dyaw = plant.euler_and_rates()
        t2 = pc()
        u = cascade.update((plant.x, plant.y, plant.z), (plant.vx, plant.vy, plant.vz),
                           (roll, pitch, yaw), (droll, dpitch, dyaw), ref)
        t3 = pc()
        plant.set_disturbance(*disturbance.next())
        t4 = pc()
        segments = delay.push(u)
        t5 = pc()
        total["trajectory"] += t1 - t0
        total["attitude feedback"] += t2 - t1
        total["controller"] += t3 - t2
        total["disturbance"] += t4 - t3
        total["delay"] += t5 - t4
        for duration, v in segments:
            t6 = pc()
            _, applied, _ = mixer.allocate(*v)
            t7 = pc()
            plant.step(duration, *applied)
            t8 = pc()
            total["mixer"] += t7 - t6 - pair
            total["plant"] += t8 - t7 - pair
        t9 = pc()
        finite = plant.is_finite()
        total["checks"] += pc() - t9 - pair
        if not finite:
            raise SystemExit("the breakdown loop diverged")
    for name in names[:5]:
        total[name] -= steps * pair
    # the same flight through FlightCore.step must end in the same state
    again, _ = _start(cfg)
    for k in range(steps):
        again.step(trajectory.sample(k * again.dt))
    if (again.plant.x, again.plant.y, again.plant.z) != (plant.x, plant.y, plant.z):
        raise SystemExit("the breakdown loop no longer does what FlightCore.step does")
    result = {name: 1e6 * value / steps for name, value in total.items()}
    result["sum of the above"] = sum(result.values())
    return result


def _pair_cost() -> float:
    pc = time.perf_counter
    n = 20000
    t0 = pc()
    for _ in range(n):
        pc()
        pc()
    return (pc() - t0) / n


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
    subprocess.run([python, "-c", "import fcu.flight_core"], check=True, capture_output=True, cwd=ROOT)
    out["import fcu.flight_core"] = time.perf_counter() - t0
    return out


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--runs", type=int, default=5, help="runs per figure; the median is reported")
    parser.add_argument("--json", type=Path, help="also write the figures as JSON")
    parser.add_argument("--no-startup", action="store_true", help="skip the cold/warm start measurement")
    args = parser.parse_args()
    from fcu.config import load_config

    cfg = load_config(PAPER)
    steps = round(cfg.scenario.duration_s * cfg.rates.plant_hz)
    report: dict = {"python": sys.version.split()[0], "scenario": str(PAPER.relative_to(ROOT)), "steps": steps}
    if not args.no_startup:
        report["startup_s"] = startup(sys.executable)
    t0 = time.perf_counter()
    import fcu.flight_core  # noqa: F401

    t1 = time.perf_counter()
    _start(cfg)  # the first FlightCore compiles its kernel, or loads it from the cache
    report["import_s"] = t1 - t0
    report["first_flight_core_s"] = time.perf_counter() - t1
    report["steps_per_s"] = statistics.median(steps_per_second(cfg, steps) for _ in range(args.runs))
    runs = [realtime_factor(cfg) for _ in range(args.runs)]
    report["realtime_factor"] = statistics.median(r for r, _ in runs)
    report["realtime_factor_runs"] = [round(r, 1) for r, _ in runs]
    report["position_rmse_after_5s_m"] = runs[0][1]
    breakdown(cfg, 10)  # compiles the entry points it calls (only core_step is cached on disk)
    parts = [breakdown(cfg, steps) for _ in range(max(1, args.runs // 2))]
    report["breakdown_us"] = {name: statistics.median(p[name] for p in parts) for name in parts[0]}
    report["flight_core_step_us"] = 1e6 / report["steps_per_s"]
    report["simulate_step_us"] = 1e6 / (report["realtime_factor"] * cfg.rates.plant_hz)

    print(f"paper scenario, {steps} steps at {cfg.rates.plant_hz:g} Hz, Python {report['python']}, median of {args.runs}")
    if "startup_s" in report:
        s = report["startup_s"]
        print(f"  fcu sim --duration 0.1   cold {s['cold']:.2f} s   warm {s['warm']:.2f} s   "
              f"(import fcu.flight_core {s['import fcu.flight_core']:.2f} s)")
    print(f"  in this process          import {report['import_s']:.2f} s, first FlightCore {report['first_flight_core_s']:.2f} s"
          " (compile or cache load)")
    print(f"  FlightCore.step          {report['steps_per_s']:,.0f} steps/s  ({report['flight_core_step_us']:.2f} us/step)")
    print(f"  simulate(paper.yaml)     {report['realtime_factor']:.0f}x real time  ({report['simulate_step_us']:.2f} us/step;"
          f" runs {report['realtime_factor_runs']})")
    print(f"                           position_rmse_after_5s_m = {report['position_rmse_after_5s_m']:.5f}")
    print("  per component, us/step, each through its own Python entry point in the real loop:")
    for name, value in report["breakdown_us"].items():
        print(f"    {name:20s} {value:7.2f}")
    if args.json is not None:
        args.json.write_text(json.dumps(report, indent=2) + "\n")
    ok = math.isfinite(report["realtime_factor"])
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
