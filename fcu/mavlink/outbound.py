"""Outgoing MAVLink messages built from the autopilot's :class:`~fcu.autopilot.snapshot.StepSnapshot`.

The core works in NWU world / FLU body; MAVLink wants NED / FRD, so every vector goes through
``fcu.core.frames`` here and nowhere else.  ``time_boot_ms``/``time_usec`` are simulated time.  Builders
never raise on a diverged state: NaN or huge values become the field's "unknown" value or are clamped
into the integer field's range.

Conventions a client may care about:
* GLOBAL_POSITION_INT / GPS_RAW_INT: local NED -> lat/lon by an equirectangular (flat-earth) projection
  about home with PX4's earth radius 6 371 000 m; exact to well under a millimetre per 100 m near home.
* SERVO_OUTPUT_RAW: rotor i's thrust T_i in the core's rotor order -> PWM 1000 + 1000·T_i/T_max, clamped
  to 1000..2000; ACTUATOR_OUTPUT_STATUS carries the same PWM values as floats (as PX4's outputs do).
* ATTITUDE_TARGET is the command filter's Θ_c, Θ̇_c and the collective thrust over 4 T_max, as PX4 normalises.
* An empty ``bytes`` from a builder means "nothing to send now" (POSITION_TARGET_LOCAL_NED without a target).
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable
from types import ModuleType
from typing import NamedTuple

from numba.extending import register_jitable
from pymavlink.dialects.v20 import common as mavlink2

from fcu.autopilot.mode_types import Mode
from fcu.autopilot.snapshot import StepSnapshot
from fcu.core import frames
from fcu.mavlink import px4, wire
from fcu.mavlink.codec import Encoder, ProtocolVersionMessage

Vec3 = tuple[float, float, float]
_NAN = float("nan")
_NAN3 = (_NAN, _NAN, _NAN)
EARTH_RADIUS_M = frames.EARTH_RADIUS_M
_UINT16_MAX = 0xFFFF
_UINT32_MASK = 0xFFFFFFFF
_INT32_MAX = (1 << 31) - 1


class Surroundings(NamedTuple):
    """What a message needs beyond the vehicle's snapshot: home (the local origin) and the wall clock."""

    home_lat_deg: float
    home_lon_deg: float
    home_alt_m: float
    unix_time_s: float = 0.0  # for SYSTEM_TIME only


Builder = Callable[[Encoder, StepSnapshot, Surroundings], bytes]


# ------------------------------------------------------------------------- helpers

@register_jitable  # also compiled into fcu.mavlink.fleet_messages
def _int(value: float, lo: int, hi: int, unknown: int) -> int:
    """``value`` rounded and clamped into [lo, hi]; ``unknown`` for NaN."""
    if value != value:
        return unknown
    if value <= lo:
        return lo
    if value >= hi:
        return hi
    return int(round(value))


def _boot_ms(s: StepSnapshot) -> int:
    return _int(s.t * 1e3, 0, 1 << 62, 0) & _UINT32_MASK


def _usec(s: StepSnapshot) -> int:
    return _int(s.t * 1e6, 0, 1 << 62, 0)


@register_jitable  # also compiled into fcu.mavlink.fleet_messages
def _cdeg_heading(north: float, east: float) -> int:
    """Heading (direction of (north, east)) in centidegrees 0..35999."""
    return _int(math.degrees(math.atan2(east, north)) % 360.0 * 100.0, 0, 35999, _UINT16_MAX)


def _latlon_e7(north: float, west: float, h: Surroundings) -> tuple[int, int]:
    lat, lon = frames.nwu_to_global(north, west, h.home_lat_deg, h.home_lon_deg)
    return _int(lat * 1e7, -900000000, 900000000, 0), _int(lon * 1e7, -1800000000, 1800000000, 0)


@register_jitable  # also compiled into fcu.mavlink.fleet_messages
def _pwm(thrust: float, thrust_max: float) -> int:
    if not thrust_max > 0.0:
        return 1000
    return _int(1000.0 + 1000.0 * thrust / thrust_max, 1000, 2000, 1000)


def landed_state(s: StepSnapshot) -> int:
    """EXTENDED_SYS_STATE.landed_state as PX4 reports it: TAKEOFF/LANDING only while in the air."""
    status = s.status
    if status.landed:
        return mavlink2.MAV_LANDED_STATE_ON_GROUND
    if status.mode == Mode.TAKEOFF:
        return mavlink2.MAV_LANDED_STATE_TAKEOFF
    if status.mode == Mode.LAND:
        return mavlink2.MAV_LANDED_STATE_LANDING
    return mavlink2.MAV_LANDED_STATE_IN_AIR


_SENSORS = (
    mavlink2.MAV_SYS_STATUS_SENSOR_3D_GYRO
    | mavlink2.MAV_SYS_STATUS_SENSOR_3D_ACCEL
    | mavlink2.MAV_SYS_STATUS_SENSOR_3D_MAG
    | mavlink2.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE
    | mavlink2.MAV_SYS_STATUS_SENSOR_GPS
    | mavlink2.MAV_SYS_STATUS_SENSOR_ANGULAR_RATE_CONTROL
    | mavlink2.MAV_SYS_STATUS_SENSOR_ATTITUDE_STABILIZATION
    | mavlink2.MAV_SYS_STATUS_SENSOR_YAW_POSITION
    | mavlink2.MAV_SYS_STATUS_SENSOR_Z_ALTITUDE_CONTROL
    | mavlink2.MAV_SYS_STATUS_SENSOR_XY_POSITION_CONTROL
    | mavlink2.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS
    | mavlink2.MAV_SYS_STATUS_AHRS
    | mavlink2.MAV_SYS_STATUS_PREARM_CHECK
)
"""Present, enabled and healthy: a simulated vehicle's sensors never fail, so MAVSDK's health is all OK."""
_BATTERY_SENSOR = mavlink2.MAV_SYS_STATUS_SENSOR_BATTERY
_CHARGE_STATES = (mavlink2.MAV_BATTERY_CHARGE_STATE_OK, mavlink2.MAV_BATTERY_CHARGE_STATE_LOW,
                  mavlink2.MAV_BATTERY_CHARGE_STATE_CRITICAL, mavlink2.MAV_BATTERY_CHARGE_STATE_EMERGENCY)
_ESTIMATOR_OK = (  # a perfect state estimate: attitude, velocity, relative and absolute position all good
    mavlink2.ESTIMATOR_ATTITUDE | mavlink2.ESTIMATOR_VELOCITY_HORIZ | mavlink2.ESTIMATOR_VELOCITY_VERT
    | mavlink2.ESTIMATOR_POS_HORIZ_REL | mavlink2.ESTIMATOR_POS_HORIZ_ABS | mavlink2.ESTIMATOR_POS_VERT_ABS
    | mavlink2.ESTIMATOR_POS_VERT_AGL | mavlink2.ESTIMATOR_PRED_POS_HORIZ_REL | mavlink2.ESTIMATOR_PRED_POS_HORIZ_ABS
)

_PT_BITS = (  # POSITION_TARGET_TYPEMASK ignore bits, in Reference field order (NED values)
    mavlink2.POSITION_TARGET_TYPEMASK_X_IGNORE, mavlink2.POSITION_TARGET_TYPEMASK_Y_IGNORE,
    mavlink2.POSITION_TARGET_TYPEMASK_Z_IGNORE, mavlink2.POSITION_TARGET_TYPEMASK_VX_IGNORE,
    mavlink2.POSITION_TARGET_TYPEMASK_VY_IGNORE, mavlink2.POSITION_TARGET_TYPEMASK_VZ_IGNORE,
    mavlink2.POSITION_TARGET_TYPEMASK_AX_IGNORE, mavlink2.POSITION_TARGET_TYPEMASK_AY_IGNORE,
    mavlink2.POSITION_TARGET_TYPEMASK_AZ_IGNORE, mavlink2.POSITION_TARGET_TYPEMASK_YAW_IGNORE,
    mavlink2.POSITION_TARGET_TYPEMASK_YAW_RATE_IGNORE,
)


# ------------------------------------------------------------------------- streamed messages

_L_ACTUATOR_OUTPUT_STATUS = wire.layout("ACTUATOR_OUTPUT_STATUS")
_L_ALTITUDE = wire.layout("ALTITUDE")
_L_ATTITUDE = wire.layout("ATTITUDE")
_L_ATTITUDE_QUATERNION = wire.layout("ATTITUDE_QUATERNION")
_L_ATTITUDE_TARGET = wire.layout("ATTITUDE_TARGET")
_L_AUTOPILOT_VERSION = wire.layout("AUTOPILOT_VERSION")
_L_BATTERY_STATUS = wire.layout("BATTERY_STATUS")
_L_ESTIMATOR_STATUS = wire.layout("ESTIMATOR_STATUS")
_L_EXTENDED_SYS_STATE = wire.layout("EXTENDED_SYS_STATE")
_L_GLOBAL_POSITION_INT = wire.layout("GLOBAL_POSITION_INT")
_L_GPS_RAW_INT = wire.layout("GPS_RAW_INT")
_L_HEARTBEAT = wire.layout("HEARTBEAT")
_L_HOME_POSITION = wire.layout("HOME_POSITION")
_L_LOCAL_POSITION_NED = wire.layout("LOCAL_POSITION_NED")
_L_POSITION_TARGET_LOCAL_NED = wire.layout("POSITION_TARGET_LOCAL_NED")
_L_SERVO_OUTPUT_RAW = wire.layout("SERVO_OUTPUT_RAW")
_L_SYS_STATUS = wire.layout("SYS_STATUS")
_L_SYSTEM_TIME = wire.layout("SYSTEM_TIME")
_L_VFR_HUD = wire.layout("VFR_HUD")



def attitude(enc: Encoder, s: StepSnapshot, h: Surroundings) -> bytes:
    state = s.state
    roll, pitch, yaw = frames.flip_euler(*state.attitude)
    p, q, r = frames.flu_to_frd(*state.body_rates)
    return enc.frame(_L_ATTITUDE, (_boot_ms(s), roll, pitch, yaw, p, q, r))


def attitude_quaternion(enc: Encoder, s: StepSnapshot, h: Surroundings) -> bytes:
    state = s.state
    w, x, y, z = frames.flip_quaternion(*state.quaternion)
    p, q, r = frames.flu_to_frd(*state.body_rates)
    return enc.frame(_L_ATTITUDE_QUATERNION, (_boot_ms(s), w, x, y, z, p, q, r, (0.0,) * 4))


def local_position_ned(enc: Encoder, s: StepSnapshot, h: Surroundings) -> bytes:
    state = s.state
    x, y, z = frames.nwu_to_ned(*state.position)
    vx, vy, vz = frames.nwu_to_ned(*state.velocity)
    return enc.frame(_L_LOCAL_POSITION_NED, (_boot_ms(s), x, y, z, vx, vy, vz))


def _thrust_target(s: StepSnapshot) -> float:
    """The collective thrust the controller asks, over 4 T_max (0..1, as PX4 normalises); NaN: none."""
    controller = s.controller
    return _NAN if controller is None else controller.thrust / (4.0 * s.actuators.rotor_thrust_max_N)


def attitude_target(enc: Encoder, s: StepSnapshot, h: Surroundings) -> bytes:
    controller = s.controller
    thrust = _thrust_target(s)
    if controller is None:  # no controller engaged: every field ignored
        roll = pitch = yaw = _NAN
        rates = _NAN3
    else:
        theta, theta_dot, _ = controller.command_filter
        roll, pitch, yaw = theta
        rates = frames.euler_rates_to_body_rates(roll, pitch, *theta_dot)
    mask = 0
    if roll != roll or pitch != pitch or yaw != yaw:
        mask |= mavlink2.ATTITUDE_TARGET_TYPEMASK_ATTITUDE_IGNORE
        quat = [_NAN] * 4
    else:
        quat = list(frames.flip_quaternion(*frames.euler_to_quaternion(roll, pitch, yaw)))
    p, q, r = frames.flu_to_frd(*rates)
    for value, bit in ((p, mavlink2.ATTITUDE_TARGET_TYPEMASK_BODY_ROLL_RATE_IGNORE),
                       (q, mavlink2.ATTITUDE_TARGET_TYPEMASK_BODY_PITCH_RATE_IGNORE),
                       (r, mavlink2.ATTITUDE_TARGET_TYPEMASK_BODY_YAW_RATE_IGNORE),
                       (thrust, mavlink2.ATTITUDE_TARGET_TYPEMASK_THROTTLE_IGNORE)):
        if value != value:
            mask |= bit
    return enc.frame(_L_ATTITUDE_TARGET, (_boot_ms(s), mask, quat, p, q, r, thrust))


def position_target_local_ned(enc: Encoder, s: StepSnapshot, h: Surroundings) -> bytes:
    ref = s.reference
    if ref is None:
        return b""
    x, y, z = frames.nwu_to_ned(ref.px, ref.py, ref.pz)
    vx, vy, vz = frames.nwu_to_ned(ref.vx, ref.vy, ref.vz)
    ax, ay, az = frames.nwu_to_ned(ref.ax, ref.ay, ref.az)
    yaw = frames.wrap_pi(-ref.yaw) if ref.yaw == ref.yaw else _NAN
    values = (x, y, z, vx, vy, vz, ax, ay, az, yaw, -ref.yaw_rate)
    mask = 0
    for value, bit in zip(values, _PT_BITS):
        if value != value:
            mask |= bit
    return enc.frame(_L_POSITION_TARGET_LOCAL_NED, (
        _boot_ms(s), mavlink2.MAV_FRAME_LOCAL_NED, mask, *values))


def global_position_int(enc: Encoder, s: StepSnapshot, h: Surroundings) -> bytes:
    state = s.state
    north, west, up = state.position
    lat, lon = _latlon_e7(north, west, h)
    vn, ve, vd = frames.nwu_to_ned(*state.velocity)
    yaw_ned = -state.attitude[2]
    return enc.frame(_L_GLOBAL_POSITION_INT, (
        _boot_ms(s), lat, lon,
        _int((h.home_alt_m + up) * 1e3, -(1 << 31), (1 << 31) - 1, 0),
        _int(up * 1e3, -(1 << 31), (1 << 31) - 1, 0),
        _int(vn * 100.0, -32768, 32767, 0), _int(ve * 100.0, -32768, 32767, 0), _int(vd * 100.0, -32768, 32767, 0),
        _cdeg_heading(math.cos(yaw_ned), math.sin(yaw_ned)),
    ))


def gps_raw_int(enc: Encoder, s: StepSnapshot, h: Surroundings) -> bytes:
    state = s.state
    north, west, up = state.position
    lat, lon = _latlon_e7(north, west, h)
    vn, ve, _ = frames.nwu_to_ned(*state.velocity)
    speed = math.hypot(vn, ve)
    cog = _cdeg_heading(vn, ve) if speed > 0.1 else _UINT16_MAX
    alt_mm = _int((h.home_alt_m + up) * 1e3, -(1 << 31), (1 << 31) - 1, 0)
    return enc.frame(_L_GPS_RAW_INT, (
        _usec(s), mavlink2.GPS_FIX_TYPE_3D_FIX, lat, lon, alt_mm,
        100, 100,  # HDOP, VDOP 1.0
        _int(speed * 100.0, 0, _UINT16_MAX - 1, _UINT16_MAX), cog, 12,
        alt_mm, 300, 500, 200, 0, 0,  # alt_ellipsoid, h/v/vel accuracy (mm, mm, mm/s), hdg_acc, yaw unknown
    ))


def home_position(enc: Encoder, s: StepSnapshot, h: Surroundings) -> bytes:
    lat = _int(h.home_lat_deg * 1e7, -900000000, 900000000, 0)
    lon = _int(h.home_lon_deg * 1e7, -1800000000, 1800000000, 0)
    alt = _int(h.home_alt_m * 1e3, -(1 << 31), (1 << 31) - 1, 0)
    return enc.frame(_L_HOME_POSITION, (
        lat, lon, alt, 0.0, 0.0, 0.0, [1.0, 0.0, 0.0, 0.0], 0.0, 0.0, 0.0, _usec(s)))


def sys_status(enc: Encoder, s: StepSnapshot, h: Surroundings, health_only: int = 0) -> bytes:
    """``health_only``: bits reported healthy though neither present nor enabled (the personality's)."""
    b = s.battery
    if b is None:  # no battery: voltage, current, remaining unknown (as PX4 without one)
        present, healthy, battery = _SENSORS, _SENSORS, (_UINT16_MAX, -1, -1)
    else:
        present = _SENSORS | _BATTERY_SENSOR
        healthy = present if b.warning < 2 else _SENSORS  # unhealthy from the critical level on
        battery = (_int(b.voltage_v * 1e3, 0, _UINT16_MAX - 1, _UINT16_MAX), _int(b.current_a * 100.0, -1, 32767, -1),
                   _int(b.remaining * 100.0, 0, 100, -1))
    return enc.frame(_L_SYS_STATUS, (
        present, present, healthy | health_only, 0, *battery, 0, 0, 0, 0, 0, 0))  # load: not measured


def battery_status(enc: Encoder, s: StepSnapshot, h: Surroundings) -> bytes:
    """As PX4's BATTERY_STATUS.hpp without per-cell voltages: the pack voltage in voltages[0], mV."""
    b = s.battery
    if b is None:
        return b""
    voltages = [_int(b.voltage_v * 1e3, 0, _UINT16_MAX - 1, _UINT16_MAX)] + [_UINT16_MAX] * 9
    return enc.frame(_L_BATTERY_STATUS, (
        0, mavlink2.MAV_BATTERY_FUNCTION_ALL, mavlink2.MAV_BATTERY_TYPE_LIPO, 0x7FFF, voltages,
        _int(b.current_a * 100.0, -1, 32767, -1), _int(b.consumed_mah, 0, _INT32_MAX, -1),
        _int(b.energy_j / 100.0, 0, _INT32_MAX, -1), _int(b.remaining * 100.0, 0, 100, -1),
        _int(b.time_remaining_s, 0, _INT32_MAX, 0), _CHARGE_STATES[min(b.warning, 3)], [0] * 4, 0, 0))


def altitude(enc: Encoder, s: StepSnapshot, h: Surroundings) -> bytes:
    """Heights over the flat ground at home: AMSL, local and relative up, terrain = home, clearance = height."""
    up = s.state.position[2]
    amsl = h.home_alt_m + up
    return enc.frame(_L_ALTITUDE, (_usec(s), amsl, amsl, up, up, h.home_alt_m, up))


def vfr_hud(enc: Encoder, s: StepSnapshot, h: Surroundings) -> bytes:
    state = s.state
    vn, ve, vd = frames.nwu_to_ned(*state.velocity)
    speed = math.hypot(vn, ve)
    yaw_nwu = state.attitude[2]
    heading = _cdeg_heading(math.cos(-yaw_nwu), math.sin(-yaw_nwu))
    throttle = _int(_thrust_target(s) * 100.0, 0, 100, 0)
    return enc.frame(_L_VFR_HUD, (
        speed, speed, heading // 100 if heading != _UINT16_MAX else 0, throttle, h.home_alt_m + state.position[2], -vd))


def estimator_status(enc: Encoder, s: StepSnapshot, h: Surroundings) -> bytes:
    """The estimate is the simulated truth: every solution flag good, no innovation, GPS-like accuracies."""
    return enc.frame(_L_ESTIMATOR_STATUS, (
        _usec(s), _ESTIMATOR_OK, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.3, 0.5))


def extended_sys_state(enc: Encoder, s: StepSnapshot, h: Surroundings) -> bytes:
    return enc.frame(_L_EXTENDED_SYS_STATE, (mavlink2.MAV_VTOL_STATE_MC, landed_state(s)))


def _pwms(s: StepSnapshot) -> list[int]:
    actuators = s.actuators
    thrust_max = actuators.rotor_thrust_max_N
    return [_pwm(thrust, thrust_max) for thrust in actuators.rotor_thrusts]


def servo_output_raw(enc: Encoder, s: StepSnapshot, h: Surroundings) -> bytes:
    pwm = _pwms(s)
    pwm += [0] * (16 - len(pwm))
    return enc.frame(_L_SERVO_OUTPUT_RAW, (_usec(s) & _UINT32_MASK, 0, *pwm))


def actuator_output_status(enc: Encoder, s: StepSnapshot, h: Surroundings) -> bytes:
    outputs = [float(pwm) for pwm in _pwms(s)]
    count = len(outputs)
    return enc.frame(_L_ACTUATOR_OUTPUT_STATUS, (_usec(s), count, outputs + [0.0] * (32 - count)))


def system_time(enc: Encoder, s: StepSnapshot, h: Surroundings) -> bytes:
    unix_us = _int(h.unix_time_s * 1e6, 0, 1 << 63, 0)
    return enc.frame(_L_SYSTEM_TIME, (unix_us, _boot_ms(s)))


def protocol_version(enc: Encoder, s: StepSnapshot, h: Surroundings) -> bytes:
    """MAVLink 2 spoken (version 200, 100..200), as PX4 answers REQUEST_PROTOCOL_VERSION; no hashes known."""
    return enc.encode(ProtocolVersionMessage(200, 100, 200))


def make_builders(personality: ModuleType) -> dict[str, Builder]:
    """Every message the daemon can stream or send on request (MAV_CMD_REQUEST_MESSAGE), by name."""

    def heartbeat(enc: Encoder, s: StepSnapshot, h: Surroundings) -> bytes:
        status = s.status
        return enc.frame(_L_HEARTBEAT, (
            personality.VEHICLE_TYPE, personality.AUTOPILOT, personality.base_mode(status.mode, status.armed),
            personality.custom_mode(status.mode), personality.system_status(status.armed, status.failsafe), 3))

    def autopilot_version(enc: Encoder, s: StepSnapshot, h: Surroundings) -> bytes:
        uid = 0x4643_5500_0000_0000 | enc.sysid  # "FCU" + sysid: stable per instance
        return enc.frame(_L_AUTOPILOT_VERSION, (
            personality.CAPABILITIES, personality.FLIGHT_SW_VERSION, 0, 0, 0,
            [0] * 8, [0] * 8, [0] * 8, 0, 0, uid, [0] * 18))

    return {
        "HEARTBEAT": heartbeat,
        "PROTOCOL_VERSION": protocol_version,
        "ATTITUDE": attitude,
        "ATTITUDE_QUATERNION": attitude_quaternion,
        "LOCAL_POSITION_NED": local_position_ned,
        "ATTITUDE_TARGET": attitude_target,
        "POSITION_TARGET_LOCAL_NED": position_target_local_ned,
        "GLOBAL_POSITION_INT": global_position_int,
        "GPS_RAW_INT": gps_raw_int,
        "HOME_POSITION": home_position,
        "SYS_STATUS": functools.partial(sys_status, health_only=personality.SYS_STATUS_HEALTH_ONLY),
        "BATTERY_STATUS": battery_status,
        "ALTITUDE": altitude,
        "VFR_HUD": vfr_hud,
        "ESTIMATOR_STATUS": estimator_status,
        "EXTENDED_SYS_STATE": extended_sys_state,
        "SERVO_OUTPUT_RAW": servo_output_raw,
        "ACTUATOR_OUTPUT_STATUS": actuator_output_status,
        "SYSTEM_TIME": system_time,
        "AUTOPILOT_VERSION": autopilot_version,
    }


BUILDERS: dict[str, Builder] = make_builders(px4)
REQUEST_ONLY = frozenset({"AUTOPILOT_VERSION", "PROTOCOL_VERSION"})  # sent when asked, never streamed
