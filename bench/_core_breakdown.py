"""``bench_core.py``'s breakdown of ``FlightCore.step``: µs per step of its Python part, of its kernel
call's dispatch and compiled work, and of each piece of the kernel (controller, delay, mixer, plant,
checks), the recorded flight replayed through each piece alone in a compiled loop.  On an older checkout
without the batched kernel, each component through its Python entry point instead.  Copy this file with
``bench_core.py`` to measure another checkout.
"""

from __future__ import annotations

import functools
import gc
import time


def start(cfg):  # noqa: ANN001, ANN202
    """A FlightCore hovering at the start of the paper scenario's trajectory, and that trajectory."""
    from fcu.core.flight_core import FlightCore
    from fcu.core.trajectory import make_trajectory

    trajectory = make_trajectory(cfg.scenario.trajectory)
    ref0 = trajectory.sample(0.0)
    core = FlightCore(cfg, position=(ref0.px, ref0.py, ref0.pz), yaw=ref0.yaw, seed=cfg.disturbance.seed, airborne=True)
    return core, trajectory


def breakdown(cfg, steps: int) -> dict[str, float]:  # noqa: ANN001
    """µs per step on the paper scenario (control at every plant step)."""
    try:
        import fcu.core.kernel as fk
    except ImportError:
        return python_api_breakdown(cfg, steps)  # an older checkout: no batched kernel
    core, trajectory = start(cfg)
    refs = [trajectory.sample(k * core.dt) for k in range(steps)]
    result = {"trajectory sample": _loop_us(lambda: [trajectory.sample(k * core.dt) for k in range(steps)], steps)}
    step = core.step
    step_us = _loop_us(lambda: [step(ref) for ref in refs], steps)
    core, _ = start(cfg)
    core.step(refs[0])  # engaged, so that every kernel call below runs the controller
    vehicles, kernel, noop = core.batch.vehicles, fk.CORE.kernels.step, _noop_like(vehicles_type(core.batch.vehicles))
    kernel_us = _loop_us(lambda: [kernel(vehicles, k) for k in range(steps)], steps)
    noop_us = _loop_us(lambda: [noop(vehicles, k) for k in range(steps)], steps)
    result.update({"step": step_us, "kernel": kernel_us, "noop": noop_us})
    result.update(_replay(cfg, refs))
    return result


def derive(raw: dict[str, float]) -> dict[str, float]:
    """The breakdown's lines from the raw loop timings of :func:`breakdown`."""
    if "step" not in raw:
        return raw
    out = {"trajectory sample": raw["trajectory sample"],
           "FlightCore.step: Python part": raw["step"] - raw["kernel"],
           "  kernel call: dispatch": raw["noop"],
           "  kernel call: compiled work": raw["kernel"] - raw["noop"]}
    out.update({k: v for k, v in raw.items() if k.startswith("    ")})
    return out


def _loop_us(fn, steps: int) -> float:  # noqa: ANN001
    """µs per step of ``fn`` (a loop over all steps), with the garbage collector off, as timeit does."""
    gc.disable()
    try:
        t0 = time.perf_counter()
        fn()
        return 1e6 * (time.perf_counter() - t0) / steps
    finally:
        gc.enable()


def vehicles_type(vehicles):  # noqa: ANN001, ANN202
    import numba

    return numba.typeof(vehicles)


@functools.cache
def _noop_like(vehicles_type):  # noqa: ANN001, ANN202
    """A compiled function with the step kernel's parameters that does nothing, called as the
    cores call the kernel (its compiled entry point): the cost of calling one."""
    import numba
    from numba import njit

    return njit(lambda vehicles, step: 0).compile((vehicles_type, numba.int64))


@functools.cache
def _replayers() -> dict:
    """Compiled loops that replay one recorded flight through one piece of core_step each."""
    from numba import njit

    import fcu.core.kernel as fk
    from fcu.core.control.cascade import cascade_update
    from fcu.core.input_delay import delay_push
    from fcu.core.mixer import allocate
    from fcu.core.plant import DPX, VX, VY, VZ, X, Y, Z, euler_and_rates, plant_step

    @njit
    def controller(states, refs, c, reg, par, u):  # noqa: ANN001, ANN202
        for k in range(states.shape[0]):
            s, r = states[k], refs[k]
            roll, pitch, psi, droll, dpitch, dpsi = euler_and_rates(s, c)
            u[k] = cascade_update(reg, par, (s[X], s[Y], s[Z]), (s[VX], s[VY], s[VZ]), (roll, pitch, psi),
                                  (droll, dpitch, dpsi), (r[0], r[1], r[2]), (r[3], r[4], r[5]), (r[6], r[7], r[8]),
                                  r[9])

    @njit
    def delay(u, line, state, segments, counts):  # noqa: ANN001, ANN202
        for k in range(u.shape[0]):
            n, first, second = delay_push(line, state, (u[k, 0], u[k, 1], u[k, 2], u[k, 3]))
            counts[k] = n
            segments[k, 0, 0] = first[0]
            segments[k, 1, 0] = second[0]
            for i in range(4):
                segments[k, 0, 1 + i] = first[1][i]
                segments[k, 1, 1 + i] = second[1][i]

    @njit
    def mixer(segments, counts, par, applied):  # noqa: ANN001, ANN202
        for k in range(counts.shape[0]):
            for j in range(counts[k]):
                seg = segments[k, j]
                _, a, _ = allocate(par, seg[1], seg[2], seg[3], seg[4])
                applied[k, j] = a

    @njit
    def plant(s, c, disturbances, segments, counts, applied):  # noqa: ANN001, ANN202
        for k in range(counts.shape[0]):
            s[DPX:DPX + 6] = disturbances[k]
            for j in range(counts[k]):
                a = applied[k, j]
                plant_step(s, c, segments[k, j, 0], a[0], a[1], a[2], a[3])

    @njit
    def checks(states, c):  # noqa: ANN001, ANN202
        faults = 0
        for k in range(states.shape[0]):
            faults += fk.divergence(states[k], c) != 0
        return faults

    return {"controller": controller, "delay": delay, "mixer": mixer, "plant": plant, "checks": checks}


def _replay(cfg, refs) -> dict[str, float]:  # noqa: ANN001
    """The kernel's compiled work split by piece: one real flight is recorded, then replayed through
    each piece on its own in a compiled loop (one call for all steps, so no dispatch in the figure),
    each piece fed what the previous one produced; the replayed flight must end in the very state
    FlightCore.step ended in."""
    import numpy as np

    from fcu.core.kernel import U_CMD
    from fcu.core.plant import DPX

    replay = _replayers()
    core, _ = start(cfg)
    n = len(refs)
    states, u_cmd, disturbances = np.empty((n, core.plant.state.size)), np.empty((n, 4)), np.empty((n, 6))
    state0 = core.plant.state.copy()
    for k, ref in enumerate(refs):
        states[k] = core.plant.state
        core.step(ref)
        u_cmd[k] = core.outputs[U_CMD:U_CMD + 4]
        disturbances[k] = core.plant.state[DPX:DPX + 6]
    fresh, _ = start(cfg)
    fresh.cascade.reset(fresh.plant.euler())
    c, reg, par = fresh.plant.constants, fresh.cascade.registers, fresh.cascade.params
    ref_rows = np.array([tuple(r) for r in refs], dtype=float)
    u, segments = np.empty((n, 4)), np.zeros((n, 2, 5))
    counts, applied = np.zeros(n, dtype=np.int64), np.zeros((n, 2, 4))
    s = state0.copy()
    runs = {
        "controller": lambda: replay["controller"](states, ref_rows, c, reg, par, u),
        "delay": lambda: replay["delay"](u_cmd, fresh.delay.line, fresh.delay.state, segments, counts),
        "mixer": lambda: replay["mixer"](segments, counts, fresh.mixer.params, applied),
        "plant": lambda: replay["plant"](s, c, disturbances, segments, counts, applied),
        "checks": lambda: replay["checks"](states, c),
    }
    out = {f"    {name}": _loop_us(run, n) for name, run in runs.items()}
    if u.tolist() != u_cmd.tolist() or s.tolist() != core.plant.state.tolist():
        raise SystemExit("the replay no longer does what FlightCore.step does")
    return out


def python_api_breakdown(cfg, steps: int) -> dict[str, float]:  # noqa: ANN001
    """µs per step of each component through its own Python entry point, in the closed loop."""
    pc = time.perf_counter
    pair = min(_pair_cost() for _ in range(5))
    core, trajectory = start(cfg)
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
    again, _ = start(cfg)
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
