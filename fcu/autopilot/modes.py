"""The vehicle's mode logic: arming, modes, the offboard gate, missions and the failsafes.

Pure: no sockets, clocks or logging.  Every input comes with a :class:`Moment`: both clocks and
the plant (``sim_t`` simulated seconds, ``wall_t`` monotonic wall seconds, position NWU, landed from the
plant's ground contact).  Commands answer a :class:`CommandResult` (MAV_RESULT code, one-line reason);
what the vehicle wants said goes to a bounded queue of :class:`Event` (MAV_SEVERITY, text <= 50 chars)
for STATUSTEXT and zenoh.  The vehicle integrates nothing: ``reference_source`` tells the caller which
reference generator runs ("idle", "takeoff", "hold", "land", "rtl", "offboard", "mission").

Modes (:class:`Mode`, the autopilot's own names; a personality maps them to its wire encoding) and the
PX4 behaviour they copy (Commander.cpp, UserModeIntention.cpp, failsafe/failsafe.cpp, framework.cpp);
where ArduCopter differs, :class:`~fcu.autopilot.mode_rules.ModeRules` says how:

* Disarmed, any mode is accepted, as PX4's UserModeIntention allows ("always allow mode change while
  disarmed"); the checks apply when arming and, armed, when switching.  Disarmed the vehicle starts in
  HOLD (never AUTO.READY); after a disarm it is HOLD again, unless a manual mode was selected.
* The manual modes (MANUAL, STABILIZED, ACRO, ALTCTL, POSCTL) need manual control input, which this
  emulator never has: armed, switching to one is TEMPORARILY_REJECTED, and arming in one is refused
  ("Arming denied: no manual control input"), as PX4 without RC or joystick.  Armed in one by force,
  the vehicle holds its position.
* Arming while armed and disarming while disarmed: ACCEPTED, as PX4 (TRANSITION_NOT_CHANGED).  Arming
  in the air and disarming in the air: TEMPORARILY_REJECTED ("... denied: not landed") unless forced
  (param2 21196); a forced arm skips every arming check.  Arming in OFFBOARD needs a fresh setpoint.
* OFFBOARD, armed, needs a setpoint received within COM_OF_LOSS_T wall seconds (else
  TEMPORARILY_REJECTED, "Offboard: no setpoint stream").
* TAKEOFF follows PX4 v1.15's navigator (takeoff.cpp): the altitude is the given one (above home, the
  caller converts PX4's AMSL param7), or the current altitude + MIS_TAKEOFF_ALT ("Using default takeoff
  altitude"); one below the current altitude is raised to it ("Already higher than takeoff altitude"),
  so on the ground the vehicle stays down in TAKEOFF (the navigator's mission_block reaches no item
  while landed) until the preflight auto-disarm, which counts from the arming, as Commander's.  Beyond
  the fence it is capped at the fence.  A default-altitude takeoff while taking off changes nothing
  (PX4 would add MIS_TAKEOFF_ALT to the altitude reached: a resent command would climb higher).  It is
  always ACCEPTED; disarmed it waits for the arming.  It switches to HOLD within TAKEOFF_ALT_ACCEPT_M of
  the altitude (PX4: NAV_MC_ALT_RAD).
* HOLD with a reposition target (DO_REPOSITION) flies there at the cruise speed, then holds; a target
  outside the fence is not flown ("Reposition is outside geofence"), as PX4's navigator refuses it.  The
  cruise speed (DO_CHANGE_SPEED) lasts until a takeoff or a return resets it, as PX4's navigator does.
* LAND and RTL: accepted in any state; armed on the ground the vehicle stays idle and disarms.
* MISSION flies the plan (:mod:`fcu.autopilot.mission_mode`); armed, it needs one ("no mission"), and on
  the ground it takes off by flying its first item.  BRAKE (ArduCopter) holds where it is.
* Battery (COM_LOW_BAT_ACT, PX4 failsafe.cpp): each new warning level is said once; with action 2 the
  critical level lands, with action 3 it returns and the emergency level lands, after holding
  COM_FAIL_ACT_T (wall) like every PX4 failsafe.  Arming is refused at the critical level.
* Every repeat of a command is harmless: an accepted one changes nothing and says nothing again; a
  refused one is refused (and reported) again, the autopilot's event stream rate-limits what is said.
* Auto-disarm (PX4 ``COM_DISARM_PRFLT`` / ``COM_DISARM_LAND``, simulated time): auto_disarm_s after
  the arming without having left the ground since, in any mode (Commander's preflight timer; ArduCopter's
  waits while a takeoff spools up), or landed for land_disarm_s after a touchdown, unless climbing.
* Offboard loss (wall time, PX4 PR 12010): in OFFBOARD, no setpoint for COM_OF_LOSS_T -> HOLD and
  ``failsafe``; offboard_loss_land_delay_s later still without one -> LAND.  A user mode change ends the
  failsafe.  When the stream comes back during it, the vehicle returns to OFFBOARD by default: PX4's
  offboard-loss fallback clears when its condition clears (failsafe.cpp checkModeFallback,
  ClearCondition::WhenConditionClears) while the user's intended mode stays OFFBOARD.  With
  ``resume_offboard=False`` the user must switch again.
* ``fault(reason)`` (non-finite controller output, divergence): LAND in the air, disarm on the ground;
  it does not resume by itself.
"""

from __future__ import annotations

import math
from collections import deque

from fcu.autopilot.battery import WARNING_CRITICAL, WARNING_EMERGENCY, WARNING_LOW
from fcu.autopilot.mission import NAV_TAKEOFF, Home, MissionItem
from fcu.autopilot.mission_mode import MissionRunner
from fcu.autopilot.mode_rules import PX4_RULES, ModeRules
from fcu.autopilot.mode_types import (
    MANUAL_MODES,
    MAV_RESULT_ACCEPTED,
    MAV_RESULT_TEMPORARILY_REJECTED,
    SEVERITY_CRITICAL,
    SEVERITY_INFO,
    SEVERITY_WARNING,
    CommandResult,
    Event,
    Mode,
    Moment,
)
from fcu.autopilot.setpoint import OffboardTarget
from fcu.config import FailsafeConfig, LimitsConfig

HOLD, POSCTL, OFFBOARD, TAKEOFF, LAND, RTL = Mode.HOLD, Mode.POSCTL, Mode.OFFBOARD, Mode.TAKEOFF, Mode.LAND, Mode.RTL
TAKEOFF_ALT_ACCEPT_M = 0.2
# A takeoff from the ground spools up only to a target this far above it (PX4's FlightTask _checkTakeoff);
# the ground is the home plane, z = 0.
TAKEOFF_TRIGGER_M = 0.2
_HOME_AT_ORIGIN = Home(0.0, 0.0, 0.0)
EVENT_QUEUE_MAX = 64  # the oldest events go first when nobody drains the queue

# leave a landed vehicle down (TAKEOFF: one that is not climbing, to a target on the ground)
_RESTING_MODES = (HOLD, LAND, RTL, TAKEOFF, Mode.MISSION, Mode.BRAKE, *MANUAL_MODES)
_MODE_SOURCES = {HOLD: "hold", OFFBOARD: "offboard", TAKEOFF: "takeoff", LAND: "land", RTL: "rtl",
                 Mode.MISSION: "mission", Mode.BRAKE: "hold", **{mode: "hold" for mode in MANUAL_MODES}}
_BATTERY_TEXTS = {WARNING_LOW: "Low battery level", WARNING_CRITICAL: "Critical battery level",
                  WARNING_EMERGENCY: "Emergency battery level"}


class ModeStateMachine:
    """The mode, arming and failsafe state machine of one vehicle.  ``failsafe_cfg`` and ``limits`` may be replaced
    at any time (a changed parameter)."""

    def __init__(self, failsafe_cfg: FailsafeConfig, limits: LimitsConfig, *, resume_offboard: bool = True,
                 rules: ModeRules = PX4_RULES, home: Home = _HOME_AT_ORIGIN,
                 acceptance_radius_m: float = 2.0) -> None:
        self.failsafe_cfg = failsafe_cfg
        self.limits = limits
        self.resume_offboard = resume_offboard
        self.rules = rules
        self.acceptance_radius_m = acceptance_radius_m  # of mission waypoints without their own
        self.mission = MissionRunner(home, first_seq=rules.mission_first_seq)
        self.mode: Mode = Mode(rules.initial_mode)
        self.armed = False
        self.takeoff_altitude_m = failsafe_cfg.takeoff_alt_m
        self.offboard_target: OffboardTarget | None = None
        self.hold_target: tuple[float, float, float, float] | None = None  # reposition: x, y, z, yaw (NWU)
        self.reposition_speed_m_s: float | None = None  # DO_REPOSITION's own ground speed
        self.cruise_speed_m_s: float | None = None  # DO_CHANGE_SPEED; None = MPC_XY_CRUISE
        self.battery_warning = 0
        self._battery_action: Mode | None = None  # what the battery failsafe does after its hold
        self._events: deque[Event] = deque(maxlen=EVENT_QUEUE_MAX)
        self._stage: str | None = None  # failsafe: "offboard-hold", "offboard-land", "fault"
        self._last_setpoint_wall: float | None = None
        self._loss_wall = 0.0
        self._landed_since: float | None = None  # sim time; None while in the air or disarmed
        self._taken_off = False
        self._touched_down = False  # landed in LAND/RTL: stay idle through a bounce
        self._takeoff_in_place = False  # climbing within the mode (rules.takeoff_in_place)
        self._target_expired = False  # GUID_TIMEOUT applied to the current target

    # ------------------------------------------------------------------ outputs

    @property
    def failsafe(self) -> bool:
        return self._stage is not None

    @property
    def motors_on(self) -> bool:
        return self.armed

    @property
    def reference_source(self) -> str:
        if not self.armed or self._touched_down:
            return "idle"
        if self._takeoff_in_place:
            return "takeoff"
        if self._climbing:
            return _MODE_SOURCES[self.mode]
        if self._landed_since is not None and (self.mode in _RESTING_MODES or self.rules.guided):
            return "idle"  # ArduCopter's GUIDED flies nothing on the ground before a takeoff
        return _MODE_SOURCES[self.mode]

    @property
    def _climbing(self) -> bool:
        """Leaving the ground on purpose: the landed timer waits, the reference flies."""
        return (self.mode == TAKEOFF and self.takeoff_altitude_m > TAKEOFF_TRIGGER_M) or self._takeoff_in_place \
            or (self.mode == Mode.MISSION and self.mission.flying and not self.mission.landing)

    def drain_events(self) -> list[Event]:
        events = list(self._events)
        self._events.clear()
        return events

    def offboard_fresh(self, wall_t: float) -> bool:
        """A setpoint arrived within COM_OF_LOSS_T wall seconds."""
        last = self._last_setpoint_wall
        return last is not None and wall_t - last <= self.failsafe_cfg.offboard_loss_timeout_s

    # ------------------------------------------------------------------ commands

    def arm(self, force: bool, now: Moment) -> CommandResult:
        if self.armed:
            return CommandResult(MAV_RESULT_ACCEPTED, "Already armed")
        rules = self.rules
        if not force and not now.landed:
            return self._refuse(rules.refused, "Arming denied: not landed")
        if not force and self.mode in rules.unarmable_modes:
            return self._refuse(rules.refused, f"Arm: {rules.name(self.mode)} mode not armable")
        if not force and self.mode == OFFBOARD and not rules.guided and not self.offboard_fresh(now.wall_t):
            return self._refuse(MAV_RESULT_TEMPORARILY_REJECTED, "Arming denied: no offboard signal")
        if not force and self.mode in MANUAL_MODES and self.mode not in rules.held_pilot_modes:
            return self._refuse(MAV_RESULT_TEMPORARILY_REJECTED, "Arming denied: no manual control input")
        if not force and self.mode == Mode.MISSION and not self.mission.has_items:
            return self._refuse(MAV_RESULT_TEMPORARILY_REJECTED, "Arming denied: no valid mission")
        if not force and self.battery_warning >= WARNING_CRITICAL:
            return self._refuse(MAV_RESULT_TEMPORARILY_REJECTED, "Arming denied: battery critical")
        self.armed = True
        self._stage = None
        self._landed_since = now.sim_t if now.landed else None
        self._taken_off = not now.landed
        self._touched_down = False
        self._say(SEVERITY_INFO, "Armed by external command" + (" (forced)" if force else ""))
        return CommandResult(MAV_RESULT_ACCEPTED, "Armed")

    def disarm(self, force: bool, now: Moment) -> CommandResult:
        if not self.armed:
            return CommandResult(MAV_RESULT_ACCEPTED, "Already disarmed")
        if not force and not now.landed:
            return self._refuse(self.rules.refused, "Disarming denied: not landed")
        self._disarm(SEVERITY_INFO, "Disarmed by external command" + (" (forced)" if force else ""))
        return CommandResult(MAV_RESULT_ACCEPTED, "Disarmed")

    def set_mode(self, name: Mode, now: Moment) -> CommandResult:
        """Switch to a mode; TAKEOFF, LAND and RTL as their commands."""
        if name == TAKEOFF:
            return self.takeoff(None, now)
        if name == LAND:
            return self.land(now)
        if name == RTL:
            return self.rtl(now)
        rules = self.rules
        shown = rules.name(name)
        if name == self.mode and self._stage is None:
            return CommandResult(MAV_RESULT_ACCEPTED, f"Already in {shown}")
        if self.armed:
            if name in MANUAL_MODES and name not in rules.held_pilot_modes:
                return self._refuse(MAV_RESULT_TEMPORARILY_REJECTED, f"Switching to {shown}: no manual control")
            if name == Mode.MISSION and not self.mission.has_items:
                return self._refuse(rules.refused, f"Switching to {shown} is not possible: no mission")
            if name == Mode.MISSION and rules.guided and now.landed and not _is_takeoff(self.mission.next_item()):
                return self._refuse(rules.refused, "Auto: Missing Takeoff Cmd")
            if name == OFFBOARD and not rules.guided and not self.offboard_fresh(now.wall_t):
                return self._refuse(MAV_RESULT_TEMPORARILY_REJECTED, "Offboard: no setpoint stream")
        if name == OFFBOARD and rules.guided:
            self.offboard_target = None  # GUIDED starts by holding where it is
        self._enter(name, f"Mode {shown}")
        if name == Mode.MISSION:
            self.mission.start(self.acceptance_radius_m)
        return CommandResult(MAV_RESULT_ACCEPTED, f"Mode {shown}")

    def takeoff(self, altitude_m: float | None, now: Moment) -> CommandResult:
        """MAV_CMD_NAV_TAKEOFF to ``altitude_m`` above home (core z), as PX4 v1.15's navigator reads it
        (or ArduCopter's do_user_takeoff, with ``rules.takeoff_in_place``)."""
        if self.rules.takeoff_in_place:
            return self._takeoff_in_mode(altitude_m, now)
        current = now.position[2]
        default = altitude_m is None or math.isnan(altitude_m)
        if default and self.mode == TAKEOFF and self._stage is None and self._climbing:
            # a repeat (MAVSDK resends an unacknowledged command) must not raise a climb already under way
            return CommandResult(MAV_RESULT_ACCEPTED, "Already taking off")
        if default:
            target = current + self.failsafe_cfg.takeoff_alt_m
            note = f"Using default takeoff altitude: {self.failsafe_cfg.takeoff_alt_m:.1f} m"
        else:
            target, note = altitude_m, ""
        if target < current:
            target, note = current, "Already higher than takeoff altitude"
        if target > self.limits.fence_alt_max_m:
            target = self.limits.fence_alt_max_m
            note = f"Takeoff altitude capped at the fence, {target:g} m"
        if self.mode == TAKEOFF and self._stage is None and abs(target - self.takeoff_altitude_m) < 1e-3:
            return CommandResult(MAV_RESULT_ACCEPTED, "Already taking off")
        if note:
            self._say(SEVERITY_CRITICAL if note.startswith("Already") else SEVERITY_INFO, note)
        self.takeoff_altitude_m = target
        self.cruise_speed_m_s = None
        self._enter(TAKEOFF, f"Takeoff to {target:.1f} m")
        return CommandResult(MAV_RESULT_ACCEPTED, f"Takeoff to {target:.1f} m")

    def _takeoff_in_mode(self, altitude_m: float | None, now: Moment) -> CommandResult:
        """ArduCopter: armed, on the ground, in a mode that takes off, and only upward; it stays in the mode."""
        rules = self.rules
        if not self.armed:
            return self._refuse(rules.refused, "Takeoff: vehicle not armed")
        if self.mode not in rules.takeoff_in_place:
            return self._refuse(rules.refused, f"Takeoff: not possible in {rules.name(self.mode)}")
        if altitude_m is None or math.isnan(altitude_m):
            altitude_m = self.failsafe_cfg.takeoff_alt_m
        target = min(altitude_m, self.limits.fence_alt_max_m)
        if self._takeoff_in_place and abs(target - self.takeoff_altitude_m) < 1e-3:
            return CommandResult(MAV_RESULT_ACCEPTED, "Already taking off")
        if self._taken_off and not now.landed:
            return self._refuse(rules.refused, "Takeoff: already flying")
        if target <= now.position[2]:
            return self._refuse(rules.refused, "Takeoff: altitude below the vehicle")
        self.takeoff_altitude_m = target
        self._takeoff_in_place = True
        self.offboard_target = None
        self.hold_target = None
        self._say(SEVERITY_INFO, f"Takeoff to {target:.1f} m")
        return CommandResult(MAV_RESULT_ACCEPTED, f"Takeoff to {target:.1f} m")

    def land(self, now: Moment) -> CommandResult:
        if self.mode == LAND and self._stage is None:
            return CommandResult(MAV_RESULT_ACCEPTED, "Already landing")
        self._enter(LAND, "Landing at current position")
        return CommandResult(MAV_RESULT_ACCEPTED, "Landing")

    def rtl(self, now: Moment) -> CommandResult:
        if self.mode == RTL and self._stage is None:
            return CommandResult(MAV_RESULT_ACCEPTED, "Already returning")
        self.cruise_speed_m_s = None
        self._enter(RTL, "Returning to launch")
        return CommandResult(MAV_RESULT_ACCEPTED, "Returning to launch")

    def reposition(self, target: tuple[float, float, float, float], speed_m_s: float | None,
                   inside_fence: bool, now: Moment) -> CommandResult:
        """DO_REPOSITION: HOLD, flying to ``target`` (x, y, z, yaw NWU; NaN yaw = keep) when armed, at
        ``speed_m_s`` or the cruise speed.  Always ACCEPTED, as Commander switches to AUTO.LOITER."""
        self._enter(HOLD, "Reposition")
        if not self.armed:
            return CommandResult(MAV_RESULT_ACCEPTED, "Hold")  # PX4 stores no target while disarmed
        if not inside_fence:
            self._say(SEVERITY_CRITICAL, "Reposition is outside geofence")
            return CommandResult(MAV_RESULT_ACCEPTED, "Hold")
        self.hold_target = target
        self.reposition_speed_m_s = speed_m_s
        return CommandResult(MAV_RESULT_ACCEPTED, "Reposition")

    def change_speed(self, speed_m_s: float) -> CommandResult:
        """DO_CHANGE_SPEED: the cruise speed of the auto modes; not > 0 restores MPC_XY_CRUISE."""
        self.cruise_speed_m_s = speed_m_s if speed_m_s > 0.0 else None
        self.reposition_speed_m_s = None
        return CommandResult(MAV_RESULT_ACCEPTED, "Cruise speed set")

    def set_battery_warning(self, level: int, low_battery_action: int, now: Moment) -> None:
        """The battery's warning level (0..3) now; a higher one is said once and, by COM_LOW_BAT_ACT
        ``low_battery_action`` (0 warn, 2 land, 3 return then land), may start the failsafe."""
        if level <= self.battery_warning:
            return
        self.battery_warning = level
        action = {2: {WARNING_CRITICAL: LAND, WARNING_EMERGENCY: LAND},
                  3: {WARNING_CRITICAL: RTL, WARNING_EMERGENCY: LAND}}.get(low_battery_action, {}).get(level)
        if action is None or not self.armed or now.landed:
            self._say(SEVERITY_CRITICAL if level > WARNING_LOW else SEVERITY_WARNING, _BATTERY_TEXTS[level])
            return
        self._battery_action = action
        self._loss_wall = now.wall_t
        self._set_mode(HOLD)
        self._stage = "battery-hold"
        delay = self.failsafe_cfg.offboard_loss_land_delay_s
        self._say(SEVERITY_CRITICAL, f"{_BATTERY_TEXTS[level]}: {action} in {delay:g} s")

    def offboard_setpoint(self, target: OffboardTarget, wall_t: float) -> str:
        """A valid setpoint arrived: proof of life for the offboard gate (any mode), and the latest target.
        "dropped" under GUIDED's rules outside GUIDED; "target" when only the target changed, so that the
        mode logic has nothing to decide (disarmed, or an OFFBOARD flight with a live target and no failsafe
        under way: its watch's loss deadline, earlier than the new one, wakes it in time); else "decide"."""
        if self.rules.guided and self.mode != OFFBOARD:
            return "dropped"
        routine = not self.armed or (self.mode == OFFBOARD and self._stage is None and self.offboard_target is not None
                                     and not self._target_expired and not self._takeoff_in_place)
        self._last_setpoint_wall = wall_t
        self.offboard_target = target
        self._target_expired = False
        if self.rules.guided:
            self._takeoff_in_place = False  # a new target replaces a takeoff under way, as in ArduCopter
        return "target" if routine else "decide"

    # ------------------------------------------------------------------ missions

    def set_mission(self, items: tuple[MissionItem, ...]) -> str:
        """A new plan (an upload or a clear); '' when taken.  A mission under way restarts from its first item."""
        self.mission.set_items(items, self.acceptance_radius_m)
        if self.mode == Mode.MISSION and not self.mission.has_items and self.armed:
            self._enter(HOLD, "Mission cleared")
        return ""

    def set_mission_current(self, seq: int) -> bool:
        return self.mission.set_current(seq)

    def fault(self, reason: str, now: Moment) -> None:
        """A numerical fault (``reason`` short, e.g. "Controller output not finite"): land, or disarm."""
        if not self.armed:
            return
        if now.landed:
            self._disarm(SEVERITY_CRITICAL, f"{reason}: disarmed")
        elif not (self._stage == "fault" and self.mode == LAND):
            self._set_mode(LAND)
            self._stage = "fault"
            self._say(SEVERITY_CRITICAL, f"{reason}: landing")

    # ------------------------------------------------------------------ the step

    def update(self, now: Moment) -> None:
        """Once per control step: landed tracking, takeoff completion, auto-disarm, offboard failsafe."""
        if not self.armed:
            return
        if now.landed:
            # before the first lift-off PX4's preflight disarm counts from the arming in every mode, a
            # takeoff that cannot leave the ground included; ArduCopter's waits while a takeoff spools up
            if self._landed_since is None or (self._climbing and (self._taken_off or self.rules.takeoff_in_place)):
                self._landed_since = now.sim_t
            if self.mode in (LAND, RTL) or (self.mode == Mode.MISSION and self.mission.landing and self._taken_off):
                self._touched_down = True
        else:
            self._landed_since = None
            self._taken_off = True
        if now.position[2] >= self.takeoff_altitude_m - TAKEOFF_ALT_ACCEPT_M:
            if self.mode == TAKEOFF and not now.landed:  # the navigator reaches no item on the ground
                self._enter(HOLD, "Takeoff complete")
            elif self._takeoff_in_place and not now.landed:
                self._takeoff_in_place = False
                self._say(SEVERITY_INFO, "Takeoff complete")
        if self.mode == Mode.MISSION:
            self._fly_mission(now)  # after a touchdown too: that completes a LAND or RTL item
        if self.rules.guided and self.mode == OFFBOARD:
            self._expire_target(now.wall_t)
        if self._landed_since is not None:
            cfg = self.failsafe_cfg
            limit, why = ((cfg.land_disarm_s, "Disarmed by landing") if self._taken_off
                          else (cfg.auto_disarm_s, "Disarmed by auto preflight disarming"))
            if now.sim_t - self._landed_since >= limit:
                self._disarm(SEVERITY_INFO, why)
                return
        if self._stage == "battery-hold" \
                and now.wall_t - self._loss_wall >= self.failsafe_cfg.offboard_loss_land_delay_s:
            self._set_mode(self._battery_action or LAND)
            self._stage = "battery"
            self._say(SEVERITY_CRITICAL, f"Failsafe: battery, {self._battery_action}")
        self._watch_offboard(now.wall_t)

    def _fly_mission(self, now: Moment) -> None:
        for event in self.mission.update(now.sim_t, now.position, now.landed):
            if event.kind != "reached":
                self._say(SEVERITY_INFO, event.text)
            if event.kind == "finished" and self.rules.mission_end_mode is not None and not self._touched_down:
                self._enter(Mode(self.rules.mission_end_mode))

    def _expire_target(self, wall_t: float) -> None:
        """GUID_TIMEOUT: velocity, acceleration and yaw rate go to zero; positions stay (mode_guided.cpp)."""
        target, last = self.offboard_target, self._last_setpoint_wall
        if target is None or self._target_expired or last is None \
                or wall_t - last <= self.failsafe_cfg.guided_timeout_s:
            return
        self._target_expired = True
        if all(math.isnan(v) for v in target[3:9]) and math.isnan(target.yaw_rate):
            return  # a position target persists
        nan = math.nan
        stop = [nan if p == p else 0.0 for p in target[:3]]
        self.offboard_target = target._replace(vx=stop[0], vy=stop[1], vz=stop[2], ax=nan, ay=nan, az=nan,
                                               yaw_rate=nan)
        self._say(SEVERITY_INFO, "Guided: target timed out, stopping")

    def _watch_offboard(self, wall_t: float) -> None:
        if self.rules.guided:
            return  # GUIDED has no loss failsafe
        fresh = self.offboard_fresh(wall_t)
        cfg = self.failsafe_cfg
        if self._stage is None:
            if self.mode == OFFBOARD and not fresh:
                self._loss_wall = wall_t
                self._set_mode(HOLD)
                self._stage = "offboard-hold"
                self._say(SEVERITY_CRITICAL, f"Failsafe: offboard lost, hold {cfg.offboard_loss_land_delay_s:g} s"
                                             " then land")
        elif self._stage in ("offboard-hold", "offboard-land"):
            if fresh and self.resume_offboard:
                self._enter(OFFBOARD, "Offboard signal regained")
            elif self._stage == "offboard-hold" and wall_t - self._loss_wall >= cfg.offboard_loss_land_delay_s:
                self._set_mode(LAND)
                self._stage = "offboard-land"
                self._say(SEVERITY_CRITICAL, "Failsafe: offboard lost, landing")

    # ------------------------------------------------------------------ internals

    def _enter(self, mode: Mode, text: str | None = None) -> None:
        """A mode the user (or the mission logic) chose: it ends any failsafe."""
        self._stage = None
        self._set_mode(mode)
        self._say(SEVERITY_INFO, text or f"Mode {mode}")

    def _set_mode(self, mode: Mode) -> None:
        self.hold_target = None
        if mode != self.mode:
            self._touched_down = False
            self._takeoff_in_place = False
            if self.mode == Mode.MISSION:
                self.mission.stop()
        self.mode = mode

    def _disarm(self, severity: int, text: str) -> None:
        self.armed = False
        self._stage = None
        self._landed_since = None
        self._taken_off = False
        self._touched_down = False
        self._takeoff_in_place = False
        if not (self.rules.keep_mode_on_disarm or self.mode in MANUAL_MODES):
            self._set_mode(HOLD)
        self.hold_target = None
        self._say(severity, text)

    def _refuse(self, result: int, reason: str) -> CommandResult:
        self._say(SEVERITY_CRITICAL, reason)  # PX4 reports refusals with mavlink_log_critical
        return CommandResult(result, reason)

    def _say(self, severity: int, text: str) -> None:
        self._events.append(Event(severity, text))


def _is_takeoff(item: MissionItem | None) -> bool:
    return item is not None and item.command == NAV_TAKEOFF
