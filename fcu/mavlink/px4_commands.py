"""What the px4 personality does with commands, SET_MODE and position targets (Commander.cpp,
navigator, mavlink_receiver.cpp), in the autopilot's terms.  The server calls these; the answers are
(MAV_RESULT, reason) as PX4 gives them."""

from __future__ import annotations

import math
from typing import Any

from pymavlink.dialects.v20 import common as mavlink2

from fcu.autopilot.autopilot import Autopilot
from fcu.autopilot.mode_types import Mode
from fcu.autopilot.setpoint import OffboardTarget
from fcu.mavlink import px4
from fcu.mavlink.setpoint_decoding import decode_position_target

R = mavlink2
command_for_us = px4.command_for_us
NOT_OURS_RESULT: int | None = px4.COMMAND_NOT_OURS_RESULT
SET_MODE_ACK_COMMAND = px4.SET_MODE_ACK_COMMAND
REQUEST_MESSAGE_UNKNOWN_RESULT = px4.REQUEST_MESSAGE_UNKNOWN_RESULT
INTERVAL_FAILED_RESULT = px4.INTERVAL_FAILED_RESULT
interval_request_us = px4.interval_request_us
TARGET_PREFIX = "Offboard"


def position_target(ap: Autopilot, msg: Any) -> OffboardTarget | None:
    """The target of a SET_POSITION_TARGET_*; None for the global message, which PX4's multicopter offboard
    mode does not fly.  Raises ValueError with the reason for one it cannot read."""
    if msg.get_type() != "SET_POSITION_TARGET_LOCAL_NED":
        return None
    # Only a body frame turns by the heading: the state is decoded for nothing else (a setpoint flood's cost).
    yaw = ap.snapshot.state.attitude[2] if msg.coordinate_frame == R.MAV_FRAME_BODY_NED else 0.0
    return decode_position_target(msg, current_yaw_nwu=yaw)


def set_mode_message(ap: Autopilot, base_mode: int, custom: int, wall_t: float) -> tuple[int, str]:
    main, sub = px4.split_custom_mode(custom)
    return _set_mode(ap, px4.mode_from_set_mode(base_mode, main, sub), wall_t)


def _set_mode(ap: Autopilot, mode: Mode | str | None, wall_t: float) -> tuple[int, str]:
    if mode is None:  # the request names no mode: PX4 acknowledges it and changes nothing
        return R.MAV_RESULT_ACCEPTED, ""
    if not isinstance(mode, Mode):  # a PX4 mode this emulator cannot fly (Commander's printRejectMode)
        return R.MAV_RESULT_TEMPORARILY_REJECTED, f"Switching to {mode} is not possible"
    return ap.set_mode(mode, wall_t)


def vehicle_command(ap: Autopilot, cmd: int, p: list[float], frame: int | None,
                    wall_t: float) -> tuple[int, str] | None:
    """A command about the vehicle; None for the ones the server answers itself (intervals, requests)."""
    if cmd == R.MAV_CMD_COMPONENT_ARM_DISARM:  # Commander: lroundf(param1) must be 1 or 0
        force = _finite(p[1]) and round(p[1]) == px4.FORCE_MAGIC
        action = round(p[0]) if _finite(p[0]) and abs(p[0]) < 1e6 else None
        if action not in (0, 1):
            return R.MAV_RESULT_UNSUPPORTED, f"Unsupported ARM_DISARM param: {p[0]:.3f}"
        return ap.arm(force, wall_t) if action == 1 else ap.disarm(force, wall_t)
    if cmd == R.MAV_CMD_DO_SET_MODE:
        return _set_mode(ap, px4.mode_from_set_mode(p[0], p[1], p[2]), wall_t)
    if cmd == R.MAV_CMD_NAV_TAKEOFF:
        # param7 is an AMSL altitude, as PX4 reads it (NaN: MIS_TAKEOFF_ALT above here)
        return ap.takeoff(p[6] - ap.cfg.home.alt_m if _finite(p[6]) else None, wall_t)
    if cmd == R.MAV_CMD_NAV_LAND:
        return ap.set_mode(Mode.LAND, wall_t)
    if cmd == R.MAV_CMD_NAV_RETURN_TO_LAUNCH:
        return ap.set_mode(Mode.RTL, wall_t)
    if cmd == R.MAV_CMD_DO_REPOSITION:
        return _reposition(ap, p, wall_t)
    if cmd == R.MAV_CMD_DO_CHANGE_SPEED:  # navigator: param2 > 0 sets the cruise speed, else resets it
        return ap.change_speed(p[1] if _finite(p[1]) else 0.0)
    if cmd == R.MAV_CMD_NAV_LOITER_UNLIM:
        return ap.set_mode(Mode.HOLD, wall_t)
    if cmd == R.MAV_CMD_MISSION_START:  # Commander: AUTO.MISSION, from item param1 when it is one
        if _finite(p[0]) and p[0] >= 0 and ap.mission_items():
            ap.set_mission_current(int(p[0]))
        return ap.set_mode(Mode.MISSION, wall_t)
    return None


def _reposition(ap: Autopilot, p: list[float], wall_t: float) -> tuple[int, str]:
    decoded = px4.decode_reposition(p, ap.cfg.home)
    if decoded is None:
        return R.MAV_RESULT_UNSUPPORTED, "Reposition: param2 must be 1 (change mode)"
    return ap.reposition(*decoded, wall_t)


def _finite(value: float) -> bool:
    return isinstance(value, (int, float)) and math.isfinite(value)
