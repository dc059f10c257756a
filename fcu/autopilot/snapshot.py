"""One step of the vehicle as every reader sees it: the :class:`StepSnapshot`, and the one place
that reads a :class:`~fcu.core.flight_core.FlightCore` (:class:`SnapshotBuilder`).

:meth:`Autopilot.step <fcu.autopilot.autopilot.Autopilot.step>` returns one snapshot per step; MAVLink
outbound, the zenoh publisher and the daemon's status line read only that.  Core frame NWU world /
FLU body, SI units, simulated time.

A snapshot is built 1000 times a second and on most steps nobody reads most of it, so building one
must cost next to nothing.  Its time, status, reference and events are values taken at once; its
state, controller terms and actuators are decoded from the arrays the core's kernel writes when first
read, and are values from then on.  The next step overwrites those arrays, so a part first read after
its step raises :class:`StaleSnapshot` instead of showing a later step: read what you need during the
step (the daemon's readers all do).
"""

from __future__ import annotations

from operator import itemgetter
from typing import NamedTuple

from fcu.autopilot.battery import BatteryState
from fcu.autopilot.mode_types import Event, Mode
from fcu.config import VehicleConfig
from fcu.core.control.cascade import ATTITUDE, ATTITUDE_REF, FILTER, GUARDS, MISC, POSITION, THRUST, TORQUE, TORQUE_EQ
from fcu.core.control.sliding import E_DOT, INTEGRAL, LAW_ROWS, U_EQ, E, S, U
from fcu.core.flight_core import FlightCore
from fcu.core.kernel import ROTORS, SATURATED, SATURATION_STEPS, U_APPLIED, U_CMD
from fcu.core.plant import LANDED, VX, VZ, X, Z
from fcu.core.reference import Reference

Vec3 = tuple[float, float, float]
U4 = tuple[float, float, float, float]


class StaleSnapshot(RuntimeError):
    """A snapshot's view was read after the core had stepped again."""


class VehicleStatus(NamedTuple):
    """What the autopilot decided this step."""

    sysid: int
    mode: Mode
    armed: bool
    failsafe: bool  # a failsafe (offboard loss, fault) is in charge
    landed: bool  # resting on the ground (the plant's contact)
    source: str  # the reference generator flown: "idle", "takeoff", "hold", "land", "rtl", "offboard"
    faults: int  # numerical faults since start


class LoopTerms(NamedTuple):
    """One sliding-mode loop's terms of the last control update, per axis (x, y, z or φ, θ, ψ): error
    (state − reference), its rate, the integral (IFTSMC only, else None), the sliding variable, the
    equivalent, switching and total control (accelerations, m/s²; the attitude loop's as torques J·u,
    N·m)."""

    e: Vec3
    e_dot: Vec3
    integral: Vec3 | None
    s: Vec3
    u_eq: Vec3
    u_sw: Vec3
    u: Vec3


class CommandFilterOutput(NamedTuple):
    """Θ_c, Θ̇_c, Θ̈_c: the attitude the attitude loop tracks (rad, rad/s, rad/s²)."""

    theta: Vec3
    theta_dot: Vec3
    theta_ddot: Vec3


class VehicleState(NamedTuple):
    """Position and velocity (m, m/s, NWU), attitude (ZYX Euler, rad; quaternion w, x, y, z, body FLU ->
    world NWU), body rates (rad/s, FLU; the Euler model's own Θ̇)."""

    position: Vec3
    velocity: Vec3
    attitude: Vec3
    quaternion: tuple[float, float, float, float]
    body_rates: Vec3


class ControllerTerms(NamedTuple):
    """The cascade's internals after its last update."""

    kind: str  # "iftsmc" or "smc"
    position: LoopTerms  # accelerations, m/s²
    attitude: LoopTerms  # controls as torques J·u, N·m
    attitude_ref: Vec3  # the raw Θ_ref of eq. (13), rad, before the command filter
    command_filter: CommandFilterOutput
    thrust: float  # U_T of the last update, N
    guard_activations: int  # updates in which eq. (13)'s thrust guard acted, since start


class PredictorTerms(NamedTuple):
    """The delay predictor after the last control update: τ (s), the state predicted at t + τ (p, ṗ in m,
    m/s NWU; Θ, Θ̇ in rad, rad/s), the disturbance estimate (d_p m/s² NWU, d_Θ rad/s² in the model's
    rates) and the prediction error (measured p, ṗ now minus those predicted τ ago)."""

    delay_s: float
    position: Vec3
    velocity: Vec3
    attitude: Vec3
    attitude_rate: Vec3
    disturbance_p: Vec3
    disturbance_theta: Vec3
    error_position: Vec3
    error_velocity: Vec3


class Actuators(NamedTuple):
    """The inputs U = (U_T N, U_φ, U_θ, U_ψ N·m) as commanded and as applied (after the input delay and
    the rotor limits), the rotor thrusts T1..T4 (N), and rotor saturation."""

    u_cmd: U4
    u_applied: U4
    rotor_thrusts: U4
    saturated: bool  # the rotor limits acted in this step
    saturation_steps: int
    rotor_thrust_max_N: float  # a rotor's maximum; with unlimited rotors twice its hover thrust (a scale)


_STATE, _CONTROLLER, _ACTUATORS, _PREDICTOR = range(4)  # slots of a snapshot's decoded parts


class StepSnapshot(tuple):
    """The vehicle after one step: ``t`` (simulated s), ``status``, the ``reference`` the controller
    tracked (NWU; None: motors off), the ``events`` since the previous snapshot (oldest first), the
    ``battery``, and
    ``state``, ``controller`` (None while the controller is not engaged), ``actuators`` and ``predictor``
    (None unless the controller is engaged with its predictor on), each decoded from the core's arrays
    when first read (within the step: later raises StaleSnapshot)."""

    __slots__ = ()

    t = property(itemgetter(0), doc="simulated time after the step, s")
    status = property(itemgetter(1), doc="the autopilot's :class:`VehicleStatus`")
    reference = property(itemgetter(2), doc="the :class:`Reference` tracked (NWU); None: motors off")
    events = property(itemgetter(3), doc="the :class:`Event` s since the previous snapshot, oldest first")
    battery = property(itemgetter(4), doc="the pack's :class:`BatteryState` (updated at 100 Hz)")

    def _part(self, slot: int):  # noqa: ANN202
        decoded = self[7]
        part = decoded[slot]
        if part is None:
            builder, step = self[5], self[6]
            if builder.core.steps != step:
                raise StaleSnapshot(f"the snapshot of step {step} read at step {builder.core.steps}")
            part = decoded[slot] = _DECODERS[slot](builder)
        return part

    @property
    def state(self) -> VehicleState:
        return self._part(_STATE)

    @property
    def controller(self) -> ControllerTerms | None:
        return self._part(_CONTROLLER)

    @property
    def actuators(self) -> Actuators:
        return self._part(_ACTUATORS)

    @property
    def predictor(self) -> PredictorTerms | None:
        return self._part(_PREDICTOR)

    def __repr__(self) -> str:
        return (f"StepSnapshot(t={self.t!r}, status={self.status!r}, reference={self.reference!r}, "
                f"events={self.events!r})")


def rotor_thrust_scale(vehicle: VehicleConfig) -> float:
    """A rotor's maximum thrust (N); with unlimited rotors twice its hover thrust, as a scale for PWM."""
    return vehicle.rotor_thrust_max_N or 2.0 * vehicle.mass_kg * vehicle.gravity_m_s2 / 4.0


class SnapshotBuilder:
    """Reads a :class:`FlightCore`: the only code that does, for the autopilot.
    :meth:`bind` again when the core is replaced or reconfigured."""

    def __init__(self, core: FlightCore) -> None:
        self.bind(core)

    def bind(self, core: FlightCore) -> None:
        self.core = core
        vehicle = core.cfg.vehicle
        self.controller_kind = core.cascade.kind
        self.has_integral = core.cascade.position.has_integral
        self.rotor_thrust_max_N = rotor_thrust_scale(vehicle)

    def position_and_landed(self) -> tuple[Vec3, bool]:
        """Where the vehicle is now (m, NWU) and whether it rests on the ground."""
        state = self.core.plant.state
        return tuple(state[X:Z + 1].tolist()), state.item(LANDED) != 0.0

    def snapshot(self, sysid: int, mode: Mode, armed: bool, failsafe: bool, source: str, faults: int,
                 reference: Reference | None, events: tuple[Event, ...], battery: BatteryState) -> StepSnapshot:
        """The snapshot of the core's latest step, which tracked ``reference``, with the autopilot's status."""
        core = self.core
        landed = core.plant.state.item(LANDED) != 0.0
        status = VehicleStatus(sysid, mode, armed, failsafe, landed, source, faults)
        return StepSnapshot((core.t, status, reference, events, battery, self, core.steps, [None, None, None, None]))

    def state(self) -> VehicleState:
        plant = self.core.plant
        state = plant.state
        return VehicleState(tuple(state[X:Z + 1].tolist()), tuple(state[VX:VZ + 1].tolist()), plant.euler(),
                            plant.quaternion(), plant.body_rates())

    def controller(self) -> ControllerTerms | None:
        core = self.core
        if not core.engaged:
            return None
        reg = core.cascade.registers
        position = reg[POSITION:POSITION + LAW_ROWS].tolist()
        attitude = reg[ATTITUDE:ATTITUDE + LAW_ROWS].tolist()
        theta, theta_dot, theta_ddot = reg[FILTER:FILTER + 3].tolist()
        return ControllerTerms(
            self.controller_kind,
            self._loop(position, *position[U_EQ:U + 1]),
            self._loop(attitude, *reg[TORQUE_EQ:TORQUE + 1].tolist()),  # torque_eq, torque_sw, torque
            tuple(reg[ATTITUDE_REF].tolist()),
            CommandFilterOutput(tuple(theta), tuple(theta_dot), tuple(theta_ddot)),
            reg.item(MISC, THRUST),
            int(reg.item(MISC, GUARDS)),
        )

    def _loop(self, rows: list[list[float]], u_eq: list[float], u_sw: list[float], u: list[float]) -> LoopTerms:
        """A loop from its register rows and its controls (the attitude loop's as torques)."""
        return LoopTerms(tuple(rows[E]), tuple(rows[E_DOT]), tuple(rows[INTEGRAL]) if self.has_integral else None,
                         tuple(rows[S]), tuple(u_eq), tuple(u_sw), tuple(u))

    def actuators(self) -> Actuators:
        out = self.core.outputs.tolist()
        return Actuators(tuple(out[U_CMD:U_CMD + 4]), tuple(out[U_APPLIED:U_APPLIED + 4]),
                         tuple(out[ROTORS:ROTORS + 4]), out[SATURATED] != 0.0, int(out[SATURATION_STEPS]),
                         self.rotor_thrust_max_N)


    def predictor(self) -> PredictorTerms | None:
        core = self.core
        predictor = core.batch.predictors[core.i]
        if not (core.engaged and predictor.on):
            return None
        p, d, e = predictor.predicted, predictor.disturbance, predictor.error
        return PredictorTerms(predictor.delay_s, p[0:3], p[3:6], p[6:9], p[9:12], d[0:3], d[3:6], e[0:3], e[3:6])


_DECODERS = (SnapshotBuilder.state, SnapshotBuilder.controller, SnapshotBuilder.actuators,
             SnapshotBuilder.predictor)
