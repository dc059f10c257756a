"""The flight core's step kernel: controller -> input delay -> rotor limits -> plant, for N vehicles per call.

Pure: no clock, no I/O (importing the module hashes the kernels' source files, the key of numba's
compile cache).  Every array of a batch has a leading vehicle axis and is named in :class:`Vehicles`;
the layouts of their last axes live beside the code that uses them (:data:`~fcu.core.plant.STATE`,
:data:`~fcu.core.control.cascade.REGISTERS`, ...) and here (:data:`STATUS`, :data:`OUTPUTS`,
:data:`REFERENCE`, :data:`TRACE`).  One vehicle is a batch of one.

* :func:`core_step` advances every vehicle one plant step; the daemon and :class:`FlightCore` call it.
* :func:`core_run` advances every vehicle through a whole block of reference samples in one call,
  recording a trace, for offline flights of many scenarios at once.

Both loop over the vehicles inside the compiled code and run the pieces' own functions
(:func:`~fcu.core.control.cascade.cascade_update`, :func:`~fcu.core.input_delay.delay_push`,
:func:`~fcu.core.mixer.allocate`, :func:`~fcu.core.plant.plant_step`) on each vehicle's rows in
place.  They are the :data:`CORE` kernel set (see :mod:`fcu.core.compiling` for when it is
compiled; until then the same kernels run interpreted).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import NamedTuple

import numba
import numpy as np
from numba.extending import register_jitable

from fcu.core.compiling import KernelSet, cache_key, register
from fcu.core.control.cascade import ATTITUDE_REF, cascade_reset, cascade_update
from fcu.core.control.predictor import DELAY as TAU
from fcu.core.control.predictor import ON, predictor_push, predictor_reset, predictor_update, reference_ahead
from fcu.core.disturbance import BLOCK, COLUMNS
from fcu.core.input_delay import delay_push
from fcu.core.layout import Layout
from fcu.core.mixer import allocate
from fcu.core.plant import (
    DPX,
    VX,
    VY,
    VZ,
    X,
    Y,
    Z,
    body_rates,
    cos_tilt,
    euler_and_rates,
    euler_angles,
    is_finite,
    plant_step,
)

# Beyond these the state is called diverged (a controller/delay mismatch, not flight).
MAX_SPEED_M_S = 100.0
MAX_BODY_RATE_RAD_S = 100.0

# Per vehicle, integers: what the caller asks (COMMAND), whether the controller is engaged, its
# period in plant steps, the next row of the disturbance block, and the fault of the last step.
STATUS = Layout("vehicle status", command=1, engaged=1, control_every=1, cursor=1, fault=1)
COMMAND, ENGAGED, CONTROL_EVERY, CURSOR, FAULT = (STATUS.command, STATUS.engaged, STATUS.control_every,
                                                  STATUS.cursor, STATUS.fault)
OFF, FLY = 0, 1  # values of COMMAND: motors off / track the vehicle's reference
OUTPUTS = Layout("core outputs", u_cmd=4, u_applied=4, rotors=4, saturated=1, saturation_steps=1)
U_CMD, U_APPLIED, ROTORS = OUTPUTS.u_cmd, OUTPUTS.u_applied, OUTPUTS.rotors
SATURATED, SATURATION_STEPS = OUTPUTS.saturated, OUTPUTS.saturation_steps
# The reference of each vehicle: the fields of fcu.core.reference.Reference, in its order.
REFERENCE = Layout("reference", position=3, velocity=3, acceleration=3, yaw=1, yaw_rate=1)
# What core_run records per vehicle and step: p (NWU), Θ (ZYX), the raw Θ_ref of eq. (13), U as commanded.
TRACE = Layout("trace", position=3, attitude=3, attitude_ref=3, u_cmd=4)

# Fault codes (0: none), and what the kernels return: a bit set of what needs the caller
CONTROLLER_FAULT, NOT_FINITE, TOO_FAST, SPINNING, INVERTED = 1, 2, 3, 4, 5
FAULTS = {
    CONTROLLER_FAULT: "controller output not finite",
    NOT_FINITE: "state not finite",
    TOO_FAST: f"state diverged: speed above {MAX_SPEED_M_S:.0f} m/s",
    SPINNING: f"state diverged: body rate above {MAX_BODY_RATE_RAD_S:.0f} rad/s",
    INVERTED: "state diverged: tilted past 90 deg",
}
FAULTED, REFILL = 1, 2  # a vehicle has a fault / a vehicle's disturbance block is used up


class Vehicles(NamedTuple):
    """The arrays of a batch of N vehicles, row i = vehicle i (float64, C order, except ``status``)."""

    state: np.ndarray         # (N, STATE.size): plant state
    constants: np.ndarray     # (N, CONSTANTS.size): plant constants
    registers: np.ndarray     # (N, REGISTERS.size, 3): controller registers
    params: np.ndarray        # (N, PARAMS.size): controller parameters
    mixer: np.ndarray         # (N, MIXER.size): rotor geometry and limits
    delay_line: np.ndarray    # (N, rows, 4): the transport delay's ring of inputs
    delay_state: np.ndarray   # (N, DELAY.size)
    disturbance: np.ndarray   # (N, BLOCK, COLUMNS): the next BLOCK disturbance and wind samples
    predictor: np.ndarray     # (N, PREDICTOR.size): the delay predictor
    predictor_line: np.ndarray  # (N, rows, LINE.size): its ring of commands and predictions
    reference: np.ndarray     # (N, REFERENCE.size): what each vehicle tracks this step
    status: np.ndarray        # (N, STATUS.size), int64
    outputs: np.ndarray       # (N, OUTPUTS.size)


@register_jitable
def _apply(out, s, c, mixer, duration, u):  # noqa: ANN001, ANN202
    """One segment of the step: rotor limits, then the plant for ``duration`` s; True if saturated."""
    thrusts, applied, saturated = allocate(mixer, u[0], u[1], u[2], u[3])
    plant_step(s, c, duration, applied[0], applied[1], applied[2], applied[3])
    for i in range(4):
        out[ROTORS + i] = thrusts[i]
        out[U_APPLIED + i] = applied[i]
    return saturated


@register_jitable
def divergence(s, c):  # noqa: ANN001, ANN201 - kernel
    """0, or the code of the first divergence found in plant state ``s``."""
    if not is_finite(s):
        return NOT_FINITE
    if s[VX] * s[VX] + s[VY] * s[VY] + s[VZ] * s[VZ] > MAX_SPEED_M_S**2:
        return TOO_FAST
    p, q, r = body_rates(s, c)
    if max(abs(p), abs(q), abs(r)) > MAX_BODY_RATE_RAD_S:
        return SPINNING
    # thrust pointing below the horizon: no multicopter recovers from that in flight (the paper's
    # hardest case, the start at the origin without limits, peaks at 83 deg and recovers)
    if cos_tilt(s, c) < 0.0:
        return INVERTED
    return 0


@register_jitable
def _control(v, i, step, ahead):  # noqa: ANN001, ANN202
    """The controller's part of vehicle i's step: U_CMD as the command asks; returns a fault code.
    ``ahead``: a predicting vehicle's reference row is already that of t + τ (else it is carried there)."""
    st, out = v.status[i], v.outputs[i]
    if st[COMMAND] == OFF:
        st[ENGAGED] = 0
        out[U_CMD:U_CMD + 4] = 0.0
        return 0
    s, c, reg, pr = v.state[i], v.constants[i], v.registers[i], v.predictor[i]
    roll, pitch, psi, droll, dpitch, dpsi = euler_and_rates(s, c)
    if st[ENGAGED] == 0:
        cascade_reset(reg, roll, pitch, psi)
        predictor_reset(pr)
        st[ENGAGED] = 1
    elif step % st[CONTROL_EVERY] != 0:
        return 0  # hold the last U
    r = v.reference[i]
    if pr[ON] != 0.0:
        pos, vel, euler, rates = predictor_update(pr, v.predictor_line[i], s)
        if ahead:
            ref_pos, ref_vel, ref_acc, yaw_ref = (r[0], r[1], r[2]), (r[3], r[4], r[5]), (r[6], r[7], r[8]), r[9]
        else:
            ref_pos, ref_vel, ref_acc, yaw_ref = reference_ahead(r, pr[TAU])
        u = cascade_update(reg, v.params[i], pos, vel, euler, rates, ref_pos, ref_vel, ref_acc, yaw_ref)
    else:
        u = cascade_update(reg, v.params[i], (s[X], s[Y], s[Z]), (s[VX], s[VY], s[VZ]), (roll, pitch, psi),
                           (droll, dpitch, dpsi), (r[0], r[1], r[2]), (r[3], r[4], r[5]), (r[6], r[7], r[8]), r[9])
    fault = 0
    if not math.isfinite(u[0] + u[1] + u[2] + u[3]):
        fault = CONTROLLER_FAULT
        st[ENGAGED] = 0
        u = (0.0, 0.0, 0.0, 0.0)
    for k in range(4):
        out[U_CMD + k] = u[k]
    return fault


@register_jitable
def _vehicle_step(v, i, step, ahead):  # noqa: ANN001, ANN202
    """One plant step of vehicle i (``ahead``: see :func:`_control`); returns the bits of
    :data:`FAULTED`/:data:`REFILL` it raised."""
    s, c, st, out = v.state[i], v.constants[i], v.status[i], v.outputs[i]
    fault = _control(v, i, step, ahead)
    row = v.disturbance[i, st[CURSOR]]
    for k in range(COLUMNS):  # d_p, d_Θ and the wind: consecutive slots of the state, from DPX on
        s[DPX + k] = row[k]
    st[CURSOR] += 1
    u = (out[U_CMD], out[U_CMD + 1], out[U_CMD + 2], out[U_CMD + 3])
    if v.predictor[i, ON] != 0.0:
        predictor_push(v.predictor_line[i], v.predictor[i], u)
    n, first, second = delay_push(v.delay_line[i], v.delay_state[i], u)
    mixer = v.mixer[i]
    saturated = _apply(out, s, c, mixer, first[0], first[1])
    if n == 2:
        saturated = _apply(out, s, c, mixer, second[0], second[1]) or saturated
    out[SATURATED] = 1.0 if saturated else 0.0
    if saturated:
        out[SATURATION_STEPS] += 1.0
    if fault == 0:
        fault = divergence(s, c)
    events = 0
    if fault != 0:
        # a controller fault is news even over a pending divergence: it has disengaged the controller
        if st[FAULT] == 0 or fault == CONTROLLER_FAULT:
            st[FAULT] = fault
        events |= FAULTED
    if st[CURSOR] == BLOCK:
        events |= REFILL
    return events


@register_jitable
def _record(v, trace):  # noqa: ANN001, ANN202
    """One step's row of :data:`TRACE` for every vehicle."""
    for i in range(v.state.shape[0]):
        s, c, out, rec = v.state[i], v.constants[i], v.outputs[i], trace[i]
        roll, pitch, psi = euler_angles(s, c)
        rec[0], rec[1], rec[2], rec[3], rec[4], rec[5] = s[X], s[Y], s[Z], roll, pitch, psi
        for k in range(3):
            rec[6 + k] = v.registers[i, ATTITUDE_REF, k]
        for k in range(4):
            rec[9 + k] = out[U_CMD + k]


class Kernels(NamedTuple):
    step: Callable
    run: Callable


def _make_kernels() -> Kernels:
    """The kernels as Python functions, closed over their cache key (see :mod:`fcu.core.compiling`)."""
    sources = None  # set below, before the first compile

    def core_step(v, step):  # noqa: ANN001, ANN202
        """Advance every vehicle of ``v`` (:class:`Vehicles`) one plant step; ``step`` counts the
        steps before this one.  Returns the :data:`FAULTED`/:data:`REFILL` bits of all vehicles."""
        sources  # noqa: B018 - the closure variable that keys the compile cache, see above
        events = 0
        for i in range(v.state.shape[0]):
            events |= _vehicle_step(v, i, step, False)
        return events

    def core_run(v, step, references, trace):  # noqa: ANN001, ANN202
        """Up to ``references.shape[0]`` steps of every vehicle, vehicle i tracking
        ``references[k, i]`` (:data:`REFERENCE`) in step k (for a predicting vehicle: the reference
        of step k's time + τ), recording ``trace[k]`` (:data:`TRACE`).  Stops after the first step
        that raised an event; returns (steps done, its events)."""
        sources  # noqa: B018
        for k in range(references.shape[0]):
            v.reference[:] = references[k]
            events = 0
            for i in range(v.state.shape[0]):
                events |= _vehicle_step(v, i, step + k, True)
            _record(v, trace[k])
            if events != 0:
                return k + 1, events
        return references.shape[0], 0

    sources = cache_key(core_step, core_run)
    return Kernels(core_step, core_run)


def example_vehicles() -> Vehicles:
    """A batch of one vehicle at rest: what the kernels are compiled for (any N has these types)."""
    from fcu.config import Config
    from fcu.core.batch_core import BatchCore

    return BatchCore([Config()], compile=False).vehicles


def _signatures() -> Kernels:
    """The argument types of each kernel, from an example batch (any N has the same types)."""
    v = numba.typeof(example_vehicles())
    i8, trace = numba.int64, numba.float64[:, :, ::1]
    return Kernels((v, i8), (v, i8, trace, trace))


CORE = register(KernelSet("flight core", _make_kernels(), _signatures))
