"""What each axis of the reference filter heads for: a goal from an offboard sample, and that goal kept
within the limits.

A goal is (kind, position, velocity, acceleration), core frame NWU, SI units.  A *position* goal is a
trajectory point with its own velocity and acceleration; a *velocity* goal ignores the position (it
integrates); an *acceleration* goal holds the velocity it runs toward once the limits are known (before that,
0) and the acceleration it runs at.  A sample is extrapolated with its velocity and acceleration for
EXTRAPOLATION_LIMIT_S after it arrived; then a moving position sample becomes a stop, a velocity sample keeps
its velocity, an acceleration sample the velocity reached.  Plain Python that numba compiles into the fleet's
step kernel with :mod:`fcu.autopilot.reference_filter`.
"""

from __future__ import annotations

import math

from numba.extending import register_jitable

EXTRAPOLATION_LIMIT_S = 0.5  # PX4 asks for setpoints at > 2 Hz
LOCK_POSITION_M = 1e-6  # closer than this to the goal the axis simply follows it
LOCK_VELOCITY_M_S = 1e-5
LOCK_ACCEL_M_S2 = 1e-4

POSITION, VELOCITY, ACCELERATION = 0, 1, 2
Goal = tuple[int, float, float, float]
STOP: Goal = (VELOCITY, 0.0, 0.0, 0.0)


@register_jitable
def sample_goals(t, at, age):  # noqa: ANN001, ANN201 - kernel
    """The goals of the sample in ``t[at:at + 11]``, ``age`` seconds after it arrived (extrapolated for
    EXTRAPOLATION_LIMIT_S)."""
    frozen = age > EXTRAPOLATION_LIMIT_S
    tau = EXTRAPOLATION_LIMIT_S if frozen else age
    return (_axis_goal(t[at], t[at + 3], t[at + 6], tau, frozen),
            _axis_goal(t[at + 1], t[at + 4], t[at + 7], tau, frozen),
            _axis_goal(t[at + 2], t[at + 5], t[at + 8], tau, frozen))


@register_jitable
def _axis_goal(p, v, a, tau, frozen):  # noqa: ANN001, ANN202
    """One axis of a sample (NaN = unset) as a goal ``tau`` seconds after it arrived."""
    v0 = 0.0 if v != v else v
    a0 = 0.0 if a != a else a
    if p == p:
        if frozen and (v0 != 0.0 or a0 != 0.0):
            return STOP  # a trajectory sample gone stale: stop smoothly rather than turn back to it
        return POSITION, p + tau * (v0 + 0.5 * a0 * tau), v0 + a0 * tau, a0
    if v == v:
        return VELOCITY, 0.0, v0 + a0 * tau, 0.0 if frozen else a0
    if a == a:  # once frozen, keep the velocity reached
        return ACCELERATION, 0.0, 0.0, 0.0 if frozen else a0
    return STOP


@register_jitable
def limit_horizontal(gx, gy, vx_now, vy_now, v_max, a_max):  # noqa: ANN001, ANN201 - kernel
    """Keep the horizontal goal velocity and acceleration within their norms (extrapolation can leave them)."""
    if gx[0] == ACCELERATION or gy[0] == ACCELERATION:
        ax = gx[3] if gx[0] == ACCELERATION else 0.0
        ay = gy[3] if gy[0] == ACCELERATION else 0.0
        norm = math.hypot(ax, ay)
        gx = _toward_velocity_limit(gx, ax, norm, vx_now, v_max)
        gy = _toward_velocity_limit(gy, ay, norm, vy_now, v_max)
    speed = math.hypot(gx[2], gy[2])
    if speed > v_max:
        k = v_max / speed
        gx, gy = (gx[0], gx[1], gx[2] * k, 0.0), (gy[0], gy[1], gy[2] * k, 0.0)
    accel = math.hypot(gx[3], gy[3])
    if accel > a_max:
        k = a_max / accel
        gx, gy = (gx[0], gx[1], gx[2], gx[3] * k), (gy[0], gy[1], gy[2], gy[3] * k)
    return gx, gy


@register_jitable
def limit_vertical(gz, vz, v_up, v_down, a_max):  # noqa: ANN001, ANN201 - kernel
    kind, pg, vg, ag = _toward_velocity_limit(gz, gz[3], abs(gz[3]), vz, v_up if gz[3] > 0.0 else v_down)
    if not -v_down <= vg <= v_up:
        vg, ag = max(-v_down, min(v_up, vg)), 0.0
    return kind, pg, vg, max(-a_max, min(a_max, ag))


@register_jitable
def _toward_velocity_limit(goal, accel, norm, v_now, v_max):  # noqa: ANN001, ANN202
    """An acceleration-only axis runs at its acceleration toward the velocity limit along the acceleration's
    direction (``norm``: the acceleration's magnitude over the axes it shares a limit with)."""
    if goal[0] != ACCELERATION:
        return goal
    if norm <= LOCK_ACCEL_M_S2:
        return VELOCITY, 0.0, v_now, 0.0
    return ACCELERATION, 0.0, v_max * accel / norm, accel
