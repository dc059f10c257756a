"""The streamed messages whose fields follow from the flight core's arrays alone, computed in compiled code.

Each is :mod:`fcu.mavlink.outbound`'s builder of the same name over a vehicle's rows of the fleet's
arrays instead of its snapshot: the same frame conversions (NWU/FLU -> NED/FRD), roundings, clamps
and "unknown" values, so the same bytes (``tests/test_mavlink_wire.py`` compares them).  The
messages that need the mode logic's Python state (HEARTBEAT, SYS_STATUS, EXTENDED_SYS_STATE,
BATTERY_STATUS, MISSION_CURRENT) are not here: they stream at 0.5-5 Hz and keep their builders.
"""

from __future__ import annotations

import math

from numba.extending import register_jitable
from pymavlink.dialects.v20 import common as mavlink2

from fcu.autopilot.fleet_kernel import F_SOURCE, IDLE
from fcu.autopilot.reference_filter import OUTPUT
from fcu.core import frames
from fcu.core.control.cascade import FILTER, MISC, THRUST
from fcu.core.kernel import ENGAGED, ROTORS
from fcu.core.plant import EULER, MODEL, PITCH, QW, QX, QY, QZ, ROLL, VX, VY, VZ, YAW, X, Y, Z, body_rates
from fcu.mavlink import outbound
from fcu.mavlink.wire_kernel import clear, message_class, offsets, payload_bytes, put_f32, put_uint

COMPILED = ("ATTITUDE", "ATTITUDE_QUATERNION", "LOCAL_POSITION_NED", "GLOBAL_POSITION_INT",
            "POSITION_TARGET_LOCAL_NED", "ATTITUDE_TARGET", "SERVO_OUTPUT_RAW", "GPS_RAW_INT", "ALTITUDE",
            "VFR_HUD", "ESTIMATOR_STATUS", "HOME_POSITION", "SYSTEM_TIME")
(C_ATTITUDE, C_ATTITUDE_QUATERNION, C_LOCAL_POSITION_NED, C_GLOBAL_POSITION_INT, C_POSITION_TARGET,
 C_ATTITUDE_TARGET, C_SERVO_OUTPUT_RAW, C_GPS_RAW_INT, C_ALTITUDE, C_VFR_HUD, C_ESTIMATOR_STATUS,
 C_HOME_POSITION, C_SYSTEM_TIME) = range(len(COMPILED))
MSGID = tuple(message_class(name).id for name in COMPILED)
CRC_EXTRA = tuple(message_class(name).crc_extra for name in COMPILED)
SIZE = tuple(payload_bytes(name) for name in COMPILED)
MAX_FRAME = 12 + max(SIZE)

_NAN = math.nan
_UINT16_MAX = 0xFFFF
_INT32_MIN, _INT32_MAX = -(1 << 31), (1 << 31) - 1
_int, _cdeg_heading, _pwm = outbound._int, outbound._cdeg_heading, outbound._pwm
_ESTIMATOR_OK = outbound._ESTIMATOR_OK
_ATT_IGNORE = mavlink2.ATTITUDE_TARGET_TYPEMASK_ATTITUDE_IGNORE
_RATE_IGNORE = (mavlink2.ATTITUDE_TARGET_TYPEMASK_BODY_ROLL_RATE_IGNORE,
                mavlink2.ATTITUDE_TARGET_TYPEMASK_BODY_PITCH_RATE_IGNORE,
                mavlink2.ATTITUDE_TARGET_TYPEMASK_BODY_YAW_RATE_IGNORE)
_THROTTLE_IGNORE = mavlink2.ATTITUDE_TARGET_TYPEMASK_THROTTLE_IGNORE
_PT_BITS = outbound._PT_BITS
_FRAME_LOCAL_NED = mavlink2.MAV_FRAME_LOCAL_NED
_FIX_3D = mavlink2.GPS_FIX_TYPE_3D_FIX
_REF = OUTPUT.start  # the reference filter's output: px, py, pz, vx, vy, vz, ax, ay, az, yaw, yaw_rate

_wrap_pi = register_jitable(frames.wrap_pi)
_quaternion_to_euler = register_jitable(frames.quaternion_to_euler)
_euler_to_quaternion = register_jitable(frames.euler_to_quaternion)
_euler_rates_to_body_rates = register_jitable(frames.euler_rates_to_body_rates)
_nwu_to_global = register_jitable(frames.nwu_to_global)

# payload offsets, named after the fields
AT_T, AT_ROLL, AT_P = offsets("ATTITUDE", "time_boot_ms", "roll", "rollspeed")
AQ_T, AQ_Q, AQ_P = offsets("ATTITUDE_QUATERNION", "time_boot_ms", "q1", "rollspeed")
LP_T, LP_X, LP_VX = offsets("LOCAL_POSITION_NED", "time_boot_ms", "x", "vx")
GP_T, GP_LAT, GP_LON, GP_ALT, GP_REL, GP_VX, GP_HDG = offsets(
    "GLOBAL_POSITION_INT", "time_boot_ms", "lat", "lon", "alt", "relative_alt", "vx", "hdg")
PT_T, PT_MASK, PT_FRAME, PT_X = offsets("POSITION_TARGET_LOCAL_NED", "time_boot_ms", "type_mask",
                                        "coordinate_frame", "x")
TG_T, TG_MASK, TG_Q, TG_P, TG_THRUST = offsets("ATTITUDE_TARGET", "time_boot_ms", "type_mask", "q",
                                               "body_roll_rate", "thrust")
SV_T, SV_1 = offsets("SERVO_OUTPUT_RAW", "time_usec", "servo1_raw")
GR_T, GR_FIX, GR_LAT, GR_LON, GR_ALT, GR_EPH, GR_EPV, GR_VEL, GR_COG, GR_SATS, GR_ELL, GR_HACC, GR_VACC, GR_VELACC = \
    offsets("GPS_RAW_INT", "time_usec", "fix_type", "lat", "lon", "alt", "eph", "epv", "vel", "cog",
            "satellites_visible", "alt_ellipsoid", "h_acc", "v_acc", "vel_acc")
AL_T, AL_MONO = offsets("ALTITUDE", "time_usec", "altitude_monotonic")  # then amsl, local, relative, terrain, bottom
VF_AIR, VF_GROUND, VF_HEADING, VF_THROTTLE, VF_ALT, VF_CLIMB = offsets(
    "VFR_HUD", "airspeed", "groundspeed", "heading", "throttle", "alt", "climb")
ES_T, ES_FLAGS, ES_HACC, ES_VACC = offsets("ESTIMATOR_STATUS", "time_usec", "flags", "pos_horiz_accuracy",
                                           "pos_vert_accuracy")
HP_LAT, HP_LON, HP_ALT, HP_Q, HP_T = offsets("HOME_POSITION", "latitude", "longitude", "altitude", "q", "time_usec")
ST_UNIX, ST_BOOT = offsets("SYSTEM_TIME", "time_unix_usec", "time_boot_ms")


@register_jitable
def _latlon_e7(north, west, home):  # noqa: ANN001, ANN202
    lat, lon = _nwu_to_global(north, west, home[0], home[1])
    return _int(lat * 1e7, -900000000, 900000000, 0), _int(lon * 1e7, -1800000000, 1800000000, 0)


@register_jitable
def _attitude(s, c):  # noqa: ANN001, ANN202
    """plant.euler() of either model: ZYX angles, NWU/FLU."""
    if c[MODEL] == EULER:
        return s[ROLL], s[PITCH], s[YAW]
    roll, pitch, yaw = _quaternion_to_euler(s[QW], s[QX], s[QY], s[QZ])
    # CPython's atan2 answers a NaN with the positive NaN, libm's keeps the sign it was given: as CPython
    return (_NAN if roll != roll else roll), pitch, (_NAN if yaw != yaw else yaw)


@register_jitable
def _quaternion(s, c):  # noqa: ANN001, ANN202
    if c[MODEL] == EULER:
        return _euler_to_quaternion(s[ROLL], s[PITCH], s[YAW])
    return s[QW], s[QX], s[QY], s[QZ]


@register_jitable
def _thrust_target(v, i, thrust_max):  # noqa: ANN001, ANN202
    if v.status[i, ENGAGED] == 0:
        return _NAN
    return v.registers[i, MISC, THRUST] / (4.0 * thrust_max)


@register_jitable
def _speed(s):  # noqa: ANN001, ANN202
    return math.hypot(s[VX], -s[VY])


@register_jitable
def pack_payload(code, buf, p, v, a, i, t, unix_us, home, thrust_max):  # noqa: ANN001, ANN201 - kernel
    """Write message ``code``'s payload of vehicle i (core arrays ``v``, autopilot arrays ``a``) at
    ``buf[p:]`` after simulated time ``t``; its size, or 0 when there is nothing to send (no target)."""
    s, c = v.state[i], v.constants[i]
    size = SIZE[code]
    clear(buf, p, size)
    boot_ms = _int(t * 1e3, 0, 1 << 62, 0) & 0xFFFFFFFF
    usec = _int(t * 1e6, 0, 1 << 62, 0)
    if code == C_ATTITUDE:
        roll, pitch, yaw = _attitude(s, c)
        wx, wy, wz = body_rates(s, c)
        put_uint(buf, p + AT_T, boot_ms, 4)
        for k, value in enumerate((roll, -pitch, _wrap_pi(-yaw), wx, -wy, -wz)):
            put_f32(buf, p + AT_ROLL + 4 * k, value)
    elif code == C_ATTITUDE_QUATERNION:
        qw, qx, qy, qz = _quaternion(s, c)
        wx, wy, wz = body_rates(s, c)
        put_uint(buf, p + AQ_T, boot_ms, 4)
        for k, value in enumerate((qw, qx, -qy, -qz)):
            put_f32(buf, p + AQ_Q + 4 * k, value)
        for k, value in enumerate((wx, -wy, -wz)):
            put_f32(buf, p + AQ_P + 4 * k, value)
    elif code == C_LOCAL_POSITION_NED:
        put_uint(buf, p + LP_T, boot_ms, 4)
        for k, value in enumerate((s[X], -s[Y], -s[Z], s[VX], -s[VY], -s[VZ])):
            put_f32(buf, p + LP_X + 4 * k, value)
    elif code == C_GLOBAL_POSITION_INT:
        lat, lon = _latlon_e7(s[X], s[Y], home)
        yaw_ned = -_attitude(s, c)[2]
        put_uint(buf, p + GP_T, boot_ms, 4)
        put_uint(buf, p + GP_LAT, lat, 4)
        put_uint(buf, p + GP_LON, lon, 4)
        put_uint(buf, p + GP_ALT, _int((home[2] + s[Z]) * 1e3, _INT32_MIN, _INT32_MAX, 0), 4)
        put_uint(buf, p + GP_REL, _int(s[Z] * 1e3, _INT32_MIN, _INT32_MAX, 0), 4)
        for k, value in enumerate((s[VX], -s[VY], -s[VZ])):
            put_uint(buf, p + GP_VX + 2 * k, _int(value * 100.0, -32768, 32767, 0), 2)
        put_uint(buf, p + GP_HDG, _cdeg_heading(math.cos(yaw_ned), math.sin(yaw_ned)), 2)
    elif code == C_POSITION_TARGET:
        if a.commands[i, F_SOURCE] == IDLE:
            return 0
        r = a.filters[i]
        yaw = _wrap_pi(-r[_REF + 9]) if r[_REF + 9] == r[_REF + 9] else _NAN
        values = (r[_REF], -r[_REF + 1], -r[_REF + 2], r[_REF + 3], -r[_REF + 4], -r[_REF + 5],
                  r[_REF + 6], -r[_REF + 7], -r[_REF + 8], yaw, -r[_REF + 10])
        mask = 0
        for k, value in enumerate(values):
            put_f32(buf, p + PT_X + 4 * k, value)
            if value != value:
                mask |= _PT_BITS[k]
        put_uint(buf, p + PT_T, boot_ms, 4)
        put_uint(buf, p + PT_MASK, mask, 2)
        put_uint(buf, p + PT_FRAME, _FRAME_LOCAL_NED, 1)
    elif code == C_ATTITUDE_TARGET:
        thrust = _thrust_target(v, i, thrust_max)
        roll = pitch = yaw = rx = ry = rz = _NAN
        if v.status[i, ENGAGED] != 0:
            theta, theta_dot = v.registers[i, FILTER], v.registers[i, FILTER + 1]
            roll, pitch, yaw = theta[0], theta[1], theta[2]
            rx, ry, rz = _euler_rates_to_body_rates(roll, pitch, theta_dot[0], theta_dot[1], theta_dot[2])
        mask = 0
        if roll != roll or pitch != pitch or yaw != yaw:
            mask |= _ATT_IGNORE
            qw = qx = qy = qz = _NAN  # not flipped: no sign on an unknown
        else:
            qw, qx, qy, qz = _euler_to_quaternion(roll, pitch, yaw)
            qy, qz = -qy, -qz
        for k, value in enumerate((qw, qx, qy, qz)):
            put_f32(buf, p + TG_Q + 4 * k, value)
        for k, value in enumerate((rx, -ry, -rz)):
            put_f32(buf, p + TG_P + 4 * k, value)
            if value != value:
                mask |= _RATE_IGNORE[k]
        if thrust != thrust:
            mask |= _THROTTLE_IGNORE
        put_f32(buf, p + TG_THRUST, thrust)
        put_uint(buf, p + TG_T, boot_ms, 4)
        put_uint(buf, p + TG_MASK, mask, 1)
    elif code == C_SERVO_OUTPUT_RAW:
        put_uint(buf, p + SV_T, usec & 0xFFFFFFFF, 4)
        for k in range(4):
            put_uint(buf, p + SV_1 + 2 * k, _pwm(v.outputs[i, ROTORS + k], thrust_max), 2)
    elif code == C_GPS_RAW_INT:
        lat, lon = _latlon_e7(s[X], s[Y], home)
        speed = _speed(s)
        alt_mm = _int((home[2] + s[Z]) * 1e3, _INT32_MIN, _INT32_MAX, 0)
        put_uint(buf, p + GR_T, usec, 8)
        put_uint(buf, p + GR_FIX, _FIX_3D, 1)
        put_uint(buf, p + GR_LAT, lat, 4)
        put_uint(buf, p + GR_LON, lon, 4)
        put_uint(buf, p + GR_ALT, alt_mm, 4)
        put_uint(buf, p + GR_EPH, 100, 2)
        put_uint(buf, p + GR_EPV, 100, 2)
        put_uint(buf, p + GR_VEL, _int(speed * 100.0, 0, _UINT16_MAX - 1, _UINT16_MAX), 2)
        put_uint(buf, p + GR_COG, _cdeg_heading(s[VX], -s[VY]) if speed > 0.1 else _UINT16_MAX, 2)
        put_uint(buf, p + GR_SATS, 12, 1)
        put_uint(buf, p + GR_ELL, alt_mm, 4)
        put_uint(buf, p + GR_HACC, 300, 4)
        put_uint(buf, p + GR_VACC, 500, 4)
        put_uint(buf, p + GR_VELACC, 200, 4)
    elif code == C_ALTITUDE:
        amsl = home[2] + s[Z]
        put_uint(buf, p + AL_T, usec, 8)
        for k, value in enumerate((amsl, amsl, s[Z], s[Z], home[2], s[Z])):
            put_f32(buf, p + AL_MONO + 4 * k, value)
    elif code == C_VFR_HUD:
        speed = _speed(s)
        yaw_nwu = _attitude(s, c)[2]
        heading = _cdeg_heading(math.cos(-yaw_nwu), math.sin(-yaw_nwu))
        put_f32(buf, p + VF_AIR, speed)
        put_f32(buf, p + VF_GROUND, speed)
        put_uint(buf, p + VF_HEADING, heading // 100 if heading != _UINT16_MAX else 0, 2)
        put_uint(buf, p + VF_THROTTLE, _int(_thrust_target(v, i, thrust_max) * 100.0, 0, 100, 0), 2)
        put_f32(buf, p + VF_ALT, home[2] + s[Z])
        put_f32(buf, p + VF_CLIMB, s[VZ])
    elif code == C_ESTIMATOR_STATUS:
        put_uint(buf, p + ES_T, usec, 8)
        put_uint(buf, p + ES_FLAGS, _ESTIMATOR_OK, 2)
        put_f32(buf, p + ES_HACC, 0.3)
        put_f32(buf, p + ES_VACC, 0.5)
    elif code == C_HOME_POSITION:
        put_uint(buf, p + HP_LAT, _int(home[0] * 1e7, -900000000, 900000000, 0), 4)
        put_uint(buf, p + HP_LON, _int(home[1] * 1e7, -1800000000, 1800000000, 0), 4)
        put_uint(buf, p + HP_ALT, _int(home[2] * 1e3, _INT32_MIN, _INT32_MAX, 0), 4)
        put_f32(buf, p + HP_Q, 1.0)
        put_uint(buf, p + HP_T, usec, 8)
    else:  # C_SYSTEM_TIME
        put_uint(buf, p + ST_UNIX, unix_us, 8)
        put_uint(buf, p + ST_BOOT, boot_ms, 4)
    return size
