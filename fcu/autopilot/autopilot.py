"""The autopilot of ``fcu run``: vehicle state machine + reference filter + flight core, stepped together.

Pure: no sockets, no clocks; every call takes the times it needs (``wall_t`` monotonic wall seconds
for the link timeouts; simulated time is the core's own ``t``).  It speaks project types only: the
MAVLink server decodes messages into calls on this class and turns its answers into acks and
STATUSTEXT; the daemon paces :meth:`step`, which returns the step's
:class:`~fcu.autopilot.snapshot.StepSnapshot`, all that the readers (MAVLink outbound, zenoh, logs)
see of the vehicle.  Everything the vehicle says (mode changes, failsafes, every refusal, the edges'
through :meth:`Autopilot.announce`) is one :class:`~fcu.autopilot.events.EventStream`, carried by the
snapshots' ``events``.  Core frame NWU/FLU throughout; home is the origin.

An :class:`Autopilot` is one vehicle of a :class:`~fcu.autopilot.fleet.Fleet`: the fleet's kernel
flies what the vehicle's mode logic last asked for (:meth:`refresh` writes it into the vehicle's
rows) and wakes the mode logic when it has something to decide (:mod:`fcu.autopilot.mode_watch`); a
standalone ``Autopilot`` is the vehicle of a fleet of one, which :meth:`step` steps.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

from fcu.autopilot import fleet_kernel as fk
from fcu.autopilot.battery import Battery
from fcu.autopilot.events import EventStream
from fcu.autopilot.mission import Home, MissionEvent, MissionItem
from fcu.autopilot.mode_rules import PX4_RULES, ModeRules
from fcu.autopilot.mode_watch import ModeWatch, mode_watch
from fcu.autopilot.modes import SEVERITY_CRITICAL, SEVERITY_INFO, CommandResult, Event, Mode, ModeStateMachine, Moment
from fcu.autopilot.reference_filter import OUTPUT, ReferenceFilter
from fcu.autopilot.return_mode import loiter_altitude, return_altitude
from fcu.autopilot.setpoint import Fence, OffboardTarget, clamp_setpoint, setpoint_problem
from fcu.autopilot.snapshot import SnapshotBuilder, StepSnapshot
from fcu.config import Config, ConfigError, with_override
from fcu.core.flight_core import VehicleCore
from fcu.core.reference import Reference


class Autopilot:
    """One simulated vehicle with its flight modes, on the ground at home, disarmed, motors off."""

    def __init__(self, cfg: Config, *, sysid: int, rules: ModeRules = PX4_RULES) -> None:
        from fcu.autopilot.fleet import Fleet

        Fleet([cfg], [sysid], rules=rules, members=[self])

    def bind(self, fleet: Any, index: int, cfg: Config, sysid: int, rules: ModeRules) -> None:
        """Become vehicle ``index`` of ``fleet`` (its rows of the fleet's arrays)."""
        self.fleet, self.index = fleet, index
        self.cfg = cfg
        self.sysid = sysid
        a = fleet.arrays
        self.core = VehicleCore(fleet.core, index)
        home = Home(cfg.home.lat_deg, cfg.home.lon_deg, cfg.home.alt_m)
        self.modes = ModeStateMachine(cfg.failsafe, cfg.limits, rules=rules, home=home,
                                      acceptance_radius_m=cfg.rtl.acceptance_radius_m)
        self.refilter = ReferenceFilter(cfg.limits, fleet.dt, a.filters[index], a.limits[index])
        self.battery = Battery(cfg.battery, a.battery[index], a.battery_params[index])
        self._flight = a.commands[index]
        self._flown_target: OffboardTarget | None = None  # the offboard target in the flight command
        self.return_alt_m = 0.0  # of the current Return, fixed when it starts (PX4: on_activation)
        self._clamping = False  # the latest setpoint was clamped
        self.source = "idle"
        self.fence = Fence.from_limits(cfg.limits)
        self.on_config_change: Callable[[Config], None] | None = None
        self._events = EventStream()
        self.faults = 0
        self._snapshots = SnapshotBuilder(self.core)
        self._snapshot_at = -1
        self._snapshot: StepSnapshot | None = None
        self.watch: ModeWatch = mode_watch(self.modes, True, fleet.dt)
        self.refresh(0.0)

    @property
    def mode(self) -> Mode:
        """The mode now (a command may have changed it since the latest snapshot)."""
        return self.modes.mode

    @property
    def t(self) -> float:
        """Simulated time of the latest step, s."""
        return self.core.t

    @property
    def has_events(self) -> bool:
        """Whether something was said since the latest snapshot (the next one carries it)."""
        return bool(self._events)

    @property
    def snapshot_taken(self) -> bool:
        """Whether the snapshot of the latest step is built (it has taken what was said before it)."""
        return self._snapshot is not None and self._snapshot_at == self.core.steps

    @property
    def dt(self) -> float:
        """The plant step, s of simulated time."""
        return self.core.dt

    def _now(self, wall_t: float) -> Moment:
        position, landed = self._snapshots.position_and_landed()
        return Moment(self.core.t, wall_t, position, landed)

    # ------------------------------------------------------------------ the loop

    def step(self, wall_t: float) -> StepSnapshot:
        """One plant step of a standalone autopilot (a fleet of one): decide, shape the reference of
        its mode, fly; the snapshot of the result (also ``self.snapshot`` until the next step).  A
        vehicle of a larger fleet is stepped with the fleet."""
        if self.fleet.n != 1:
            raise ValueError(f"vehicle {self.sysid} is one of a fleet of {self.fleet.n}: step the fleet")
        self.fleet.step(wall_t)
        return self.snapshot

    @property
    def snapshot(self) -> StepSnapshot:
        """The snapshot of the latest step, with everything said since the previous snapshot (built
        when first read within its step)."""
        steps = self.core.steps
        if self._snapshot is None or self._snapshot_at != steps:
            self._snapshot_at = steps
            modes = self.modes
            self._snapshot = self._snapshots.snapshot(self.sysid, modes.mode, modes.armed, modes.failsafe,
                                                      self.source, self.faults, self.reference, self._events.drain(),
                                                      self.battery.state())
        return self._snapshot

    @property
    def position(self) -> tuple[float, float, float]:
        """Where the vehicle is now (m, NWU about its home), without taking a snapshot."""
        return self._snapshots.position_and_landed()[0]

    @property
    def reference(self) -> Reference | None:
        """What the controller tracked in the latest step (NWU); None: motors off."""
        if self._flight.item(fk.F_SOURCE) == fk.IDLE:
            return None
        return Reference(*self.refilter.state[OUTPUT].tolist())

    # ------------------------------------------------------------------ the fleet's calls

    def announce(self, severity: int, text: str, wall_t: float) -> None:
        """Say ``text`` (MAV_SEVERITY ``severity``) on the vehicle's event stream now, the vehicle noted for a
        visit: what the edges refuse (a message they cannot read, a parameter out of range, a command they
        decode), and what a call says without waking the mode logic (a clamped setpoint), so that it goes
        out the way the mode logic's events go.  A text the autopilot has just said is not said again."""
        self._events.say(severity, text, wall_t)
        self.fleet.noted.add(self.index)

    def take_events(self) -> tuple[Event, ...]:
        """What was said since the previous snapshot, now (an edge that must answer after it); the next
        snapshot then carries only what follows."""
        return self._events.drain()

    # ------------------------------------------------------------------ the fleet's calls

    def update(self, wall_t: float) -> None:
        """The mode logic's step (woken by the fleet when it has something to decide), then what the
        vehicle flies from the next step on."""
        modes = self.modes
        modes.update(self._now(wall_t))
        self.refresh(wall_t)

    def pass_on(self, wall_t: float) -> None:
        """What the mode machine said, into the event stream, in its order (after a step the fleet
        touched this vehicle in, and after each command)."""
        for severity, text in self.modes.drain_events():
            self._events.say(severity, text, wall_t)

    def refresh(self, wall_t: float) -> None:
        """Write what the vehicle flies into its flight command, and when its mode logic must look again."""
        modes = self.modes
        source = modes.reference_source
        if source == "mission":
            source = "mission-" + modes.mission.leg.kind
        if source != self.source:
            self._switch_source(source, wall_t)
        self._command(source)
        f = self._flight
        f[fk.F_MOTORS_ON] = 1.0 if modes.motors_on else 0.0
        f[fk.F_BATTERY_WARNING] = modes.battery_warning
        self.watch = mode_watch(modes, self._snapshots.position_and_landed()[1], self.fleet.dt)
        self.fleet.watch_changed(self.index, self.watch)

    def _command(self, source: str) -> None:
        modes = self.modes
        if source.startswith("mission-"):
            leg = modes.mission.leg
            if leg.kind == "goto":
                speed = min(leg.speed_xy_m_s or self.cruise_speed_m_s(), self.cfg.limits.xy_vel_max_m_s)
                self._fly(fk.GOTO, goto=(*leg.target, math.nan), speed=speed)
            elif leg.kind == "takeoff":
                self._fly(fk.TAKEOFF, takeoff_alt=leg.target[2])
            elif leg.kind in ("land", "rtl"):
                self._fly(fk.LAND if leg.kind == "land" else fk.RTL)
            else:
                self._fly(fk.HOLD)
        elif source == "offboard":
            target = modes.offboard_target
            if target is not None:
                self._fly_target(target)
            self._fly(fk.OFFBOARD if target is not None else fk.HOLD)
        elif source == "hold" and modes.hold_target is not None:
            target = modes.hold_target
            self._fly(fk.GOTO, goto=target, speed=self.cruise_speed_m_s())
        else:
            self._fly({"idle": fk.IDLE, "takeoff": fk.TAKEOFF, "land": fk.LAND, "rtl": fk.RTL}.get(source, fk.HOLD),
                      takeoff_alt=modes.takeoff_altitude_m)

    def _fly_target(self, target: OffboardTarget) -> None:
        """Into the flight command, if it is not there yet: the kernel's filter starts shaping it when
        the serial changes."""
        if target is not self._flown_target:
            self._flown_target = target
            f = self._flight
            f[fk.F_TARGET:fk.F_TARGET + 11] = target
            f[fk.F_SERIAL] += 1.0

    def _fly(self, code: int, *, takeoff_alt: float | None = None, goto: tuple | None = None,
             speed: float = math.nan) -> None:
        f = self._flight
        f[fk.F_SOURCE] = code
        if takeoff_alt is not None:
            f[fk.F_TAKEOFF_ALT] = takeoff_alt
        if goto is not None:
            f[fk.F_GOTO:fk.F_GOTO + 4] = goto
            f[fk.F_GOTO_SPEED] = speed
        if code == fk.RTL:
            alt = self.return_alt_m
            f[fk.F_RETURN_ALT], f[fk.F_LOITER_ALT] = alt, loiter_altitude(alt, self.cfg.rtl)
            f[fk.F_RETURN_SPEED] = self.cruise_speed_m_s()

    def _switch_source(self, source: str, wall_t: float) -> None:
        state = self.core.plant  # where the vehicle is now, before the next step
        if self.source == "idle" or source == "idle":
            self._flight[fk.F_RESET] = 1.0  # the kernel resets the filter from the plant
        if source in ("rtl", "mission-rtl"):
            x, y, z = state.x, state.y, state.z
            self.return_alt_m = return_altitude(math.hypot(x, y), z, self.cfg.rtl)
            self._events.say(SEVERITY_INFO, f"Return at {self.return_alt_m:.0f} m above home", wall_t)
        self.source = source

    def _answer(self, result: Any, wall_t: float) -> Any:
        """A command's answer, after what the mode machine said about it; the mode logic runs before
        the next step."""
        self.pass_on(wall_t)
        self.fleet.touch(self.index)
        return result

    def _touched(self, result: Any) -> Any:
        """A change that says nothing (speeds, missions, parameters): the mode logic runs before the next step."""
        self.fleet.touch(self.index)
        return result

    def cruise_speed_m_s(self) -> float:
        """The horizontal speed of the auto modes now: DO_REPOSITION's, DO_CHANGE_SPEED's or MPC_XY_CRUISE."""
        modes = self.modes
        speed = modes.reposition_speed_m_s or modes.cruise_speed_m_s or self.cfg.limits.xy_cruise_m_s
        return min(speed, self.cfg.limits.xy_vel_max_m_s)

    def fault(self, reason: str, wall_t: float) -> None:
        """The core faulted (divergence, non-finite output): land or disarm, and say so."""
        self.faults += 1
        self.core.clear_fault()
        if not self.core.plant.is_finite():
            # nothing sensible can be flown from a non-finite state: put the vehicle down at home
            self.core.reset()
        self.modes.fault(reason, self._now(wall_t))
        self._events.say(SEVERITY_CRITICAL, f"Failsafe: {reason}", wall_t)
        self.fleet.touch(self.index)

    def battery_rose(self, wall_t: float) -> None:
        """The battery's warning level rose (the fleet's kernel saw it): the mode logic decides."""
        self.modes.set_battery_warning(self.battery.warning, self.cfg.battery.low_battery_action, self._now(wall_t))
        self.fleet.touch(self.index)

    # ------------------------------------------------------------------ commands: (MAV_RESULT, reason)

    def arm(self, force: bool, wall_t: float) -> CommandResult:
        return self._answer(self.modes.arm(force, self._now(wall_t)), wall_t)

    def disarm(self, force: bool, wall_t: float) -> CommandResult:
        return self._answer(self.modes.disarm(force, self._now(wall_t)), wall_t)

    def set_mode(self, mode: Mode, wall_t: float) -> CommandResult:
        return self._answer(self.modes.set_mode(mode, self._now(wall_t)), wall_t)

    def takeoff(self, altitude_m: float | None, wall_t: float) -> CommandResult:
        """Take off to ``altitude_m`` above home (m, core z), or MIS_TAKEOFF_ALT above here when None or
        NaN, as PX4 v1.15's navigator: always ACCEPTED, never descending, capped at the fence."""
        return self._answer(self.modes.takeoff(altitude_m, self._now(wall_t)), wall_t)

    def reposition(self, x: float, y: float, z: float, yaw: float, speed_m_s: float | None,
                   wall_t: float) -> CommandResult:
        """Fly to (x, y, z) NWU and hold there, turning to ``yaw`` (NaN: keep); NaN coordinates keep the
        vehicle's own; ``speed_m_s`` None = the cruise speed."""
        here = self._snapshots.position_and_landed()[0]
        x, y, z = (h if math.isnan(v) else v for v, h in zip((x, y, z), here))
        fence = self.fence
        inside = (math.hypot(x - fence.home_x_m, y - fence.home_y_m) <= fence.radius_m
                  and z - fence.home_z_m <= fence.alt_max_m)
        return self._answer(self.modes.reposition((x, y, z, yaw), speed_m_s, inside, self._now(wall_t)), wall_t)

    def change_speed(self, speed_m_s: float) -> CommandResult:
        """The cruise speed of the auto modes (m/s); not > 0 = MPC_XY_CRUISE."""
        return self._touched(self.modes.change_speed(speed_m_s))

    def offboard_setpoint(self, target: OffboardTarget, wall_t: float) -> str | None:
        """A new offboard setpoint (NWU, NaN = unset); None if taken, else the reason it was rejected.
        Beyond the limits or the fence it is clamped into them and kept, as PX4's position controller
        clamps; the first clamped one of a run says so."""
        problem = setpoint_problem(target)
        if problem is not None:
            return problem
        target, note = clamp_setpoint(target, self.cfg.limits, self.fence)
        if note and not self._clamping:
            self.announce(SEVERITY_INFO, f"Offboard: {note}", wall_t)
        self._clamping = bool(note)
        if self.modes.offboard_setpoint(target, wall_t) != "target":
            self.fleet.touch(self.index)
        elif self.source == "offboard":  # what refresh would write, without waking the mode logic for it
            self._fly_target(self.modes.offboard_target)
        return None

    # ------------------------------------------------------------------ missions (fcu.mavlink.mission_protocol's store)

    def mission_items(self) -> tuple[MissionItem, ...]:
        return self.modes.mission.items

    def set_mission(self, items: tuple[MissionItem, ...]) -> str:
        return self._touched(self.modes.set_mission(items))

    def set_mission_current(self, seq: int) -> bool:
        return self._touched(self.modes.set_mission_current(seq))

    def mission_current(self) -> int:
        return self.modes.mission.current

    def drain_mission_events(self) -> list[MissionEvent]:
        """Items reached, skipped, the mission finished, since the last call."""
        return self.modes.mission.drain_events()

    # ------------------------------------------------------------------ parameters

    def set_config_value(self, key: str, value: Any) -> str:
        """Change one configuration value (dotted key) in flight: '' when the new value is in force,
        else the reason it is not."""
        try:
            cfg = with_override(self.cfg, key, value)
        except ConfigError as err:
            return str(err)
        self._set_config(cfg)
        return ""

    def _set_config(self, cfg: Config) -> None:
        self.cfg = cfg
        self.core.configure(cfg)
        self._snapshots.bind(self.core)
        self.fleet.touch(self.index)
        self.refilter.limits = cfg.limits
        self.modes.failsafe_cfg = cfg.failsafe
        self.modes.limits = cfg.limits
        self.modes.acceptance_radius_m = cfg.rtl.acceptance_radius_m
        self.battery.cfg = cfg.battery
        self.fence = Fence.from_limits(cfg.limits)
        if self.on_config_change is not None:
            self.on_config_change(cfg)
