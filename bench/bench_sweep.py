#!/usr/bin/env python3
"""Benchmark of ``fcu sweep``: vehicle-steps per second of a 256-point grid of the paper scenario.

A script, not a test: ``python bench/bench_sweep.py [--workers N] [--duration S] [--json FILE]``.
The grid is the paper scenario (full cascade, 20 ms-class input delays, the literal disturbance,
RK4 at 1 kHz, 20 s) over 2 controllers x 4 delays x 4 disturbance scales x 8 seeds = 256 points.
It reports

* ``vehicle_steps_per_s``: plant steps flown per second of ``fcu sweep`` on its local cluster
  (every core, or ``--workers``), from the command's own ``summary.json`` (flying time: from the
  first chunk handed out to the last one back), and the command's whole wall time (cluster start,
  a probe flight for the columns, figures);
* ``one_core``: the same points' first chunk (128 vehicles) flown in this process by the
  function a worker runs, vehicle-steps per second of one core, and where that time goes: the
  compiled kernel, the disturbance draws (``Disturbance.refill``: 60 uniform numbers per step and
  vehicle for the literal model), the tracking figures (``TrackingMetrics.add``), setting the
  vehicles up (``BatchCore``), and the rest.

Take it on a quiet machine: the figures scale with whatever else the cores are doing.
"""

from __future__ import annotations

import argparse
import cProfile
import json
import os
import pstats
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from fcu.app.sweep.cli import main as sweep_main  # noqa: E402
from fcu.app.sweep.grid import grid_from_mapping, point_config  # noqa: E402
from fcu.app.sweep.points import MAX_CHUNK, run_chunk  # noqa: E402
from fcu.config import load_config, with_override  # noqa: E402
from fcu.core.compiling import compile_kernel  # noqa: E402

GRID = {
    "controller.type": ["iftsmc", "smc"],
    "delay.input_delay_s": [0.0, 0.01, 0.02, 0.03],
    "disturbance.position_scale_m_s2": [0.0, 0.05, 0.1, 0.2],
    "disturbance.seed": list(range(8)),
}
# Where one core's time goes: (label, the function as the profiler names it, its file or "" for a built-in)
PARTS = (
    ("compiled kernel", "<built-in method fcu.core.kernel.core_run>", ""),
    ("disturbance draws", "refill", "disturbance.py"),
    ("tracking figures", "add", "metrics.py"),
    ("vehicle set-up", "__init__", "batch_core.py"),
)


def one_core(duration: float) -> dict:
    """A chunk flown in this process: vehicle-steps per second and where the time goes."""
    base = with_override(load_config("paper"), "scenario.duration_s", duration)
    grid = grid_from_mapping(GRID, base)
    points = list(grid.points())[:MAX_CHUNK]
    compile_kernel()
    run_chunk(base, grid.keys, points[:2])  # warm: imports, caches
    profile = cProfile.Profile()
    t0 = time.perf_counter()
    profile.enable()
    rows, steps = run_chunk(base, grid.keys, points)
    profile.disable()
    wall = time.perf_counter() - t0
    stats = pstats.Stats(profile).stats
    parts = {}
    for label, function, where in PARTS:
        parts[label] = sum(entry[2] if not where else entry[3] for (file, _, fn), entry in stats.items()
                           if fn == function and file.endswith(where))
    # the set-up draws each vehicle's first block: counted with the draws, not twice
    parts["vehicle set-up"] -= sum(caller[3] for (file, _, fn), entry in stats.items()
                                   if fn == "refill" and file.endswith("disturbance.py")
                                   for (_, _, by), caller in entry[4].items() if by == "__init__")
    parts["the rest"] = wall - sum(parts.values())
    assert len(rows) == len(points) and point_config(base, grid.keys, points[0]).scenario.duration_s == duration
    return {"vehicles": len(points), "vehicle_steps": steps, "seconds": wall,
            "vehicle_steps_per_s": steps / wall, "seconds_by_part": parts}


def full_sweep(duration: float, workers: int | None) -> dict:
    """``fcu sweep`` over the grid on the local cluster; its summary's figures."""
    import yaml

    with tempfile.TemporaryDirectory() as tmp:
        grid = Path(tmp) / "grid.yaml"
        grid.write_text(yaml.safe_dump({**GRID, "scenario.duration_s": [duration]}, sort_keys=False))
        args = ["--grid", str(grid), "--out", str(Path(tmp) / "out")]
        if workers:
            args += ["--workers", str(workers)]
        t0 = time.perf_counter()
        if sweep_main(args) != 0:
            raise SystemExit("fcu sweep failed")
        wall = time.perf_counter() - t0
        summary = json.loads((Path(tmp) / "out" / "summary.json").read_text())
    return {"points": summary["counts"]["points"], "finite": summary["counts"]["finite"],
            "workers": summary["workers"], "vehicle_steps": summary["vehicle_steps"],
            "flying_seconds": summary["flying_seconds"], "vehicle_steps_per_s": summary["vehicle_steps_per_s"],
            "command_seconds": wall}


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--workers", type=int, help="workers of the local cluster (default: every core)")
    p.add_argument("--duration", type=float, default=20.0, help="simulated seconds per point (default 20)")
    p.add_argument("--json", type=Path, help="write the figures as JSON")
    args = p.parse_args()
    report = {"cores": len(os.sched_getaffinity(0)), "load_average": os.getloadavg()[0]}
    report["one_core"] = one = one_core(args.duration)
    print(f"one core: {one['vehicles']} vehicles x {args.duration:g} s: {one['vehicle_steps_per_s']:.3g} "
          f"vehicle-steps/s ({one['seconds']:.2f} s)")
    for label, seconds in one["seconds_by_part"].items():
        print(f"  {label:18s} {seconds:7.2f} s  {1e9 * seconds / one['vehicle_steps']:6.0f} ns per vehicle-step")
    report["sweep"] = sweep = full_sweep(args.duration, args.workers)
    print(f"fcu sweep: {sweep['points']} points ({sweep['finite']} finite) on {sweep['workers']} workers: "
          f"{sweep['vehicle_steps_per_s']:.3g} vehicle-steps/s ({sweep['vehicle_steps']} steps in "
          f"{sweep['flying_seconds']:.1f} s of flying, {sweep['command_seconds']:.1f} s for the command); "
          f"load average {report['load_average']:.1f} on {report['cores']} cores")
    if args.json:
        args.json.write_text(json.dumps(report, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
