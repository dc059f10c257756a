"""Reference filter: offboard targets and auto-mode goals -> one smooth Reference per control step.

Core frame NWU (z up), SI units.  Pure and deterministic.  The filter of a vehicle is a row of floats
(:data:`FILTER`; its first slots are the :class:`Reference` it puts out) and its limits another
(:data:`LIMITS`); the functions that step it are plain Python that numba compiles into the fleet's
step kernel (:mod:`fcu.autopilot.fleet_kernel`), and :class:`ReferenceFilter` drives them on one
vehicle's rows.

Each axis moves its reference (position, velocity, acceleration) toward a goal: a *position* goal (a
trajectory point with its own velocity and acceleration) or a *velocity* goal (the position integrates;
:mod:`~fcu.autopilot.axis_goals` makes the goals and keeps them within the limits).  It
picks a jerk per step: a gentle critically damped linear law (three poles at -TRACKING_BANDWIDTH_RAD_S,
:mod:`~fcu.autopilot.jerk_laws`), kept between two look-ahead bounds.  Above: the best braking (jerk <=
MPC_JERK_MAX, |a| <= MPC_ACC_HOR_MAX / MPC_ACC_UP_MAX) must still stop at the goal, and the speed once the
acceleration is unwound must stay within MPC_XY_VEL_MAX / MPC_Z_VEL_MAX_UP/DN.  Below: while closing in, the
reference must not brake so hard that it stops short and turns back.  So a position step is close to
time-optimal, jerk-limited and free of overshoot.  Horizontal limits are shared between x and y along what each
still has to do: a diagonal move is a straight line within the speed and acceleration norms.

An axis on its goal follows it exactly (goals have zero jerk between samples).  A new offboard sample's
*innovation* (what it changes against the previous sample carried to now) is taken over directly where
the jerk limit could have produced it since the previous sample (|da| <= J T, |dv| <= J T^2/2,
|dp| <= J T^3/6, T <= SNAP_WINDOW_S), derivative by derivative from the top.  So a stream within the limits
(e.g. a smooth trajectory sent at 50 Hz with position, velocity and acceleration) passes unchanged,
extrapolated between samples with its velocity and acceleration; larger changes are shaped.  After
EXTRAPOLATION_LIMIT_S without a new sample a moving position sample brings the reference to a smooth
stop, a velocity sample keeps its velocity, an acceleration sample the velocity reached.

Missing derivatives are zero; an acceleration-only axis accelerates until the velocity limit; an axis with
nothing set stops.  Yaw turns the shortest way at <= yaw_rate_max_deg_s (MPC_YAWRAUTO_MAX); a yaw rate
alone integrates the yaw.  The output yaw is wrapped to [-pi, pi): the attitude loop must wrap its error.
"""

from __future__ import annotations

import math

import numpy as np
from numba.extending import register_jitable

from fcu.autopilot.axis_goals import (
    ACCELERATION,
    EXTRAPOLATION_LIMIT_S,
    LOCK_ACCEL_M_S2,
    LOCK_POSITION_M,
    LOCK_VELOCITY_M_S,
    POSITION,
    STOP,
    VELOCITY,
    limit_horizontal,
    limit_vertical,
    sample_goals,
)
from fcu.autopilot.jerk_laws import position_jerk, velocity_jerk
from fcu.autopilot.setpoint import OffboardTarget
from fcu.config import LimitsConfig
from fcu.core.control.sliding import wrap_pi
from fcu.core.layout import Layout
from fcu.core.reference import Reference

SNAP_WINDOW_S = 0.1
LAND_PRESS_M = 0.1  # the land reference ends this far below the ground, so touchdown is firm
RTL_ARRIVAL_RADIUS_M = 0.05
RTL_CLIMB_TOLERANCE_M = 0.1

# The filter's state: the reference it puts out (the fields of Reference, in order), the offboard
# sample it follows (the fields of OffboardTarget, NaN = unset), that sample's serial number (-1:
# none, an auto mode runs) and its age (s since first seen).
FILTER = Layout("reference filter state", position=3, velocity=3, acceleration=3, yaw=1, yaw_rate=1,
                sample=11, sample_serial=1, age=1)
P, V, A, YAW, YAW_RATE = FILTER.position, FILTER.velocity, FILTER.acceleration, FILTER.yaw, FILTER.yaw_rate
SAMPLE, SERIAL, AGE = FILTER.sample, FILTER.sample_serial, FILTER.age
OUTPUT = slice(P, YAW_RATE + 1)  # the Reference's slots
S_PX, S_PY, S_PZ, S_VX, S_VY, S_VZ, S_AX, S_AY, S_AZ, S_YAW, S_YAW_RATE = FILTER.slots("sample")
# The limits (LimitsConfig): m/s, m/s², m/s³; the yaw rate in rad/s.
LIMITS = Layout("reference filter limits", xy_vel=1, xy_acc=1, z_vel_up=1, z_vel_down=1, z_acc=1, jerk=1,
                land_speed=1, yaw_rate=1)
XY_VEL, XY_ACC, Z_UP, Z_DOWN, Z_ACC = LIMITS.xy_vel, LIMITS.xy_acc, LIMITS.z_vel_up, LIMITS.z_vel_down, LIMITS.z_acc
JERK, LAND_SPEED, YAW_RATE_MAX = LIMITS.jerk, LIMITS.land_speed, LIMITS.yaw_rate

_EPS = 1e-12
_MIN_SHARE = 0.05  # an axis with nothing left to do keeps this share of the horizontal limits
_INV_SQRT2 = 1.0 / math.sqrt(2.0)

def limit_values(limits: LimitsConfig) -> list[float]:
    """The :data:`LIMITS` row of ``limits``."""
    return [limits.xy_vel_max_m_s, limits.xy_acc_max_m_s2, limits.z_vel_max_up_m_s, limits.z_vel_max_down_m_s,
            limits.z_acc_max_m_s2, limits.jerk_max_m_s3, limits.land_speed_m_s, math.radians(limits.yaw_rate_max_deg_s)]


# ---------------------------------------------------------------------- the steps (kernel)

@register_jitable
def filter_reset(st, px, py, pz, vx, vy, vz, yaw):  # noqa: ANN001, ANN201 - kernel
    """Start from this state (NWU), at rest in acceleration, following no sample."""
    st[P], st[P + 1], st[P + 2] = px, py, pz
    st[V], st[V + 1], st[V + 2] = vx, vy, vz
    st[A] = st[A + 1] = st[A + 2] = 0.0
    st[YAW], st[YAW_RATE] = wrap_pi(yaw), 0.0
    st[SERIAL], st[AGE] = -1.0, 0.0


@register_jitable
def filter_offboard(st, lim, target, serial, dt):  # noqa: ANN001, ANN201 - kernel
    """Advance ``dt`` toward an offboard target (11 floats, OffboardTarget's fields).  ``serial``
    numbers the samples: one not seen before is a new sample, taken to describe the trajectory at
    the moment it is first seen."""
    if serial == st[SERIAL]:
        _step_axes(st, lim, sample_goals(st, SAMPLE, st[AGE]), lim[Z_DOWN], dt, math.nan)
        _step_yaw(st, lim, st[S_YAW], st[S_YAW_RATE], st[AGE], dt)
        st[AGE] += dt
        return
    if st[SERIAL] < 0.0:  # coming from rest or an auto mode: carry on at constant acceleration
        for i in range(3):
            v, a = st[V + i], st[A + i]
            st[P + i], st[V + i] = st[P + i] + dt * (v + 0.5 * a * dt), v + a * dt
        _adopt(st, lim, target, False, (STOP, STOP, STOP), dt)
    else:  # the step the previous sample asked for, then what the new one changes
        age = st[AGE]
        _step_axes(st, lim, sample_goals(st, SAMPLE, age), lim[Z_DOWN], dt, math.nan)
        _adopt(st, lim, target, True, sample_goals(st, SAMPLE, age + dt), age + dt)
    st[SERIAL] = serial
    _step_yaw(st, lim, st[S_YAW], st[S_YAW_RATE], 0.0, dt)


@register_jitable
def filter_hold(st, lim, dt):  # noqa: ANN001, ANN201 - kernel
    """Stop smoothly wherever the brakes bring the reference, and stay there (HOLD, POSCTL)."""
    _auto(st, lim, STOP, STOP, STOP, lim[Z_DOWN], dt, math.nan, math.nan)


@register_jitable
def filter_takeoff(st, lim, altitude_m, dt):  # noqa: ANN001, ANN201 - kernel
    """Climb vertically to ``altitude_m`` (NWU z) at the vertical limits, holding x and y."""
    _auto(st, lim, STOP, STOP, (POSITION, altitude_m, 0.0, 0.0), lim[Z_DOWN], dt, math.nan, math.nan)


@register_jitable
def filter_land(st, lim, ground_z_m, dt):  # noqa: ANN001, ANN201 - kernel
    """Descend at the land speed (MPC_LAND_SPEED) to LAND_PRESS_M below the ground, holding x and y."""
    _auto(st, lim, STOP, STOP, _landing(ground_z_m), lim[LAND_SPEED], dt, math.nan, math.nan)


@register_jitable
def filter_goto(st, lim, x, y, z, yaw, xy_speed_m_s, dt):  # noqa: ANN001, ANN201 - kernel
    """Fly to (x, y, z) NWU at <= ``xy_speed_m_s`` horizontally, turn to ``yaw`` (NaN: keep), hold."""
    _auto(st, lim, (POSITION, x, 0.0, 0.0), (POSITION, y, 0.0, 0.0), (POSITION, z, 0.0, 0.0), lim[Z_DOWN], dt,
          xy_speed_m_s, yaw)


@register_jitable
def filter_rtl(st, lim, home_x, home_y, return_alt_m, loiter_alt_m, xy_speed_m_s, ground_z_m, dt):  # noqa: ANN001, ANN201
    """Return to launch as PX4's RtlDirect: climb to ``return_alt_m`` if lower, fly home at that height
    at ``xy_speed_m_s``, descend to ``loiter_alt_m``, land.  The phase follows from the reference
    itself, so the caller keeps no RTL state."""
    gx, gy = (POSITION, home_x, 0.0, 0.0), (POSITION, home_y, 0.0, 0.0)
    if math.hypot(st[P] - home_x, st[P + 1] - home_y) <= RTL_ARRIVAL_RADIUS_M:
        if st[P + 2] > loiter_alt_m + RTL_CLIMB_TOLERANCE_M:
            _auto(st, lim, gx, gy, (POSITION, loiter_alt_m, 0.0, 0.0), lim[Z_DOWN], dt, math.nan, math.nan)
        else:
            _auto(st, lim, gx, gy, _landing(ground_z_m), lim[LAND_SPEED], dt, math.nan, math.nan)
    elif st[P + 2] < return_alt_m - RTL_CLIMB_TOLERANCE_M:
        _auto(st, lim, STOP, STOP, (POSITION, return_alt_m, 0.0, 0.0), lim[Z_DOWN], dt, math.nan, math.nan)
    else:
        _auto(st, lim, gx, gy, (POSITION, return_alt_m, 0.0, 0.0), lim[Z_DOWN], dt, xy_speed_m_s, math.nan)


@register_jitable
def _auto(st, lim, gx, gy, gz, z_down, dt, xy_speed_m_s, yaw):  # noqa: ANN001, ANN202
    """An auto mode's goals; ``xy_speed_m_s`` NaN = the horizontal speed limit, ``yaw`` NaN = keep."""
    st[SERIAL] = -1.0
    _step_axes(st, lim, (gx, gy, gz), z_down, dt, xy_speed_m_s)
    _step_yaw(st, lim, yaw, math.nan, 0.0, dt)


@register_jitable
def _landing(ground_z_m):  # noqa: ANN001, ANN202
    return POSITION, ground_z_m - LAND_PRESS_M, 0.0, 0.0


@register_jitable
def _adopt(st, lim, target, has_previous, previous, since_last):  # noqa: ANN001, ANN202
    """A new sample.  Its innovation is what it changes against the previous sample carried to now
    (against the reference itself when there is none to compare with).  Per axis, from the acceleration
    down, the reference takes each part of the innovation that the jerk limit could have produced in
    ``since_last`` seconds: a stream within the limits is followed as sent, and an offset the reference
    still has from it keeps being shaped away.  A larger change is shaped toward from here."""
    for k in range(11):
        st[SAMPLE + k] = target[k]
    window = min(since_last, SNAP_WINDOW_S)
    jerk = lim[JERK]
    tol_a = jerk * window + LOCK_ACCEL_M_S2
    tol_v = 0.5 * jerk * window * window + LOCK_VELOCITY_M_S
    tol_p = jerk * window ** 3 / 6.0 + LOCK_POSITION_M
    goals = sample_goals(st, SAMPLE, 0.0)
    for i in range(3):
        kind, pg, vg, ag = goals[i]
        if kind == ACCELERATION:
            continue
        if has_previous and previous[i][0] == kind:
            _, bp, bv, ba = previous[i]
        else:
            bp, bv, ba = st[P + i], st[V + i], st[A + i]
        if abs(ag - ba) <= tol_a:
            st[A + i] += ag - ba
            if abs(vg - bv) <= tol_v:
                st[V + i] += vg - bv
                if kind == POSITION and abs(pg - bp) <= tol_p:
                    st[P + i] += pg - bp
    st[AGE] = 0.0


@register_jitable
def _step_axes(st, lim, goals, z_down, dt, xy_speed_m_s):  # noqa: ANN001, ANN202
    v = lim[XY_VEL] if xy_speed_m_s != xy_speed_m_s else min(xy_speed_m_s, lim[XY_VEL])
    gx, gy = limit_horizontal(goals[0], goals[1], st[V], st[V + 1], v, lim[XY_ACC])
    gz = limit_vertical(goals[2], st[V + 2], lim[Z_UP], z_down, lim[Z_ACC])
    sx, sy = _horizontal_shares(st, lim, gx, gy, v)
    a, j = lim[XY_ACC], lim[JERK]
    _step_axis(st, 0, gx, v * sx, v * sx, a * sx, j * sx, dt)
    _step_axis(st, 1, gy, v * sy, v * sy, a * sy, j * sy, dt)
    _step_axis(st, 2, gz, lim[Z_UP], z_down, lim[Z_ACC], j, dt)


@register_jitable
def _horizontal_shares(st, lim, gx, gy, v_max):  # noqa: ANN001, ANN202
    """How the horizontal limits split between x and y: in proportion to what each axis still has to do,
    in metres: its position error (position goals) plus how far its velocity and acceleration errors
    carry it at the limits.  For a straight move from rest this is the direction of the move."""
    per_velocity = v_max / lim[XY_ACC]
    per_accel = v_max / lim[JERK]
    dx = ((abs(st[P] - gx[1]) if gx[0] == POSITION else 0.0) + abs(st[V] - gx[2]) * per_velocity
          + abs(st[A] - gx[3]) * per_accel)
    dy = ((abs(st[P + 1] - gy[1]) if gy[0] == POSITION else 0.0) + abs(st[V + 1] - gy[2]) * per_velocity
          + abs(st[A + 1] - gy[3]) * per_accel)
    norm = math.hypot(dx, dy)
    if norm < _EPS:
        return _INV_SQRT2, _INV_SQRT2
    sx, sy = max(dx / norm, _MIN_SHARE), max(dy / norm, _MIN_SHARE)
    scale = math.hypot(sx, sy)
    return sx / scale, sy / scale


@register_jitable
def _step_yaw(st, lim, yaw, yaw_rate, age, dt):  # noqa: ANN001, ANN202
    rate_max = lim[YAW_RATE_MAX]
    frozen = age > EXTRAPOLATION_LIMIT_S
    tau = EXTRAPOLATION_LIMIT_S if frozen else age
    has_rate = yaw_rate == yaw_rate
    if yaw == yaw:
        feed = 0.0 if frozen or not has_rate else yaw_rate
        goal = yaw + (yaw_rate * tau if has_rate else 0.0)
        rate = feed + wrap_pi(goal - st[YAW]) / dt
    else:
        rate = yaw_rate if has_rate else 0.0
    rate = max(-rate_max, min(rate_max, rate))
    st[YAW] = wrap_pi(st[YAW] + rate * dt)
    st[YAW_RATE] = rate


@register_jitable
def _step_axis(st, i, goal, v_up, v_down, acc, jerk, dt):  # noqa: ANN001, ANN202
    """Advance axis ``i`` of the reference by ``dt`` toward ``goal`` (limits already shared out)."""
    kind, pg, vg, ag = goal
    if kind == ACCELERATION:  # a velocity goal reached at no more than the commanded acceleration
        kind, acc, ag = VELOCITY, min(acc, abs(ag)), 0.0
    ev, ea = st[V + i] - vg, st[A + i] - ag
    e = st[P + i] - pg if kind == POSITION else 0.0
    if abs(ev) <= LOCK_VELOCITY_M_S and abs(ea) <= LOCK_ACCEL_M_S2 and abs(e) <= LOCK_POSITION_M:
        # On the goal: follow it exactly.  Its jerk is zero between samples.
        step = dt * (vg + 0.5 * ag * dt)
        st[P + i] = pg + step if kind == POSITION else st[P + i] + step
        st[V + i], st[A + i] = vg + ag * dt, ag
        return
    # A goal within the overall limits stays reachable even where an axis has only a share of them.
    v_up, v_down, acc = max(v_up, abs(vg)), max(v_down, abs(vg)), max(acc, abs(ag))
    if kind == POSITION:
        s = 1.0 if e < 0.0 or (e == 0.0 and ev < 0.0) else -1.0
        v_fwd = (v_up if s > 0.0 else v_down) - s * vg
        j = s * position_jerk(-abs(e), s * ev, s * ea, v_fwd, acc - s * ag, max(acc + s * ag, _EPS), jerk, dt)
    else:
        s = 1.0 if ev < 0.0 or (ev == 0.0 and ea < 0.0) else -1.0
        j = s * velocity_jerk(-abs(ev), s * ea, acc - s * ag, max(acc + s * ag, _EPS), jerk, dt)
    a0, v0 = st[A + i], st[V + i]
    st[P + i] += dt * (v0 + dt * (0.5 * a0 + dt * j / 6.0))
    st[V + i] = v0 + dt * (a0 + 0.5 * j * dt)
    st[A + i] = a0 + j * dt


# ---------------------------------------------------------------------- one vehicle's filter

class ReferenceFilter:
    """Shapes offboard targets and auto-mode goals into a :class:`Reference` the controller can
    track.  ``state``/``limit_row`` are the vehicle's rows of a fleet (else it owns its arrays)."""

    def __init__(self, limits: LimitsConfig, dt: float, state: np.ndarray | None = None,
                 limit_row: np.ndarray | None = None) -> None:
        self.state = np.zeros(FILTER.size) if state is None else state
        self.limit_row = np.zeros(LIMITS.size) if limit_row is None else limit_row
        self.limits = limits
        self.dt = dt
        self._target: OffboardTarget | None = None
        self._serial = 0
        self.reset((0.0, 0.0, 0.0))

    @property
    def limits(self) -> LimitsConfig:
        return self._limits

    @limits.setter
    def limits(self, limits: LimitsConfig) -> None:
        """May be replaced at any time (a changed parameter)."""
        self._limits = limits
        self.limit_row[:] = limit_values(limits)

    @property
    def reference(self) -> Reference:
        """The reference put out by the last step."""
        return Reference(*self.state[OUTPUT].tolist())

    def reset(self, position: tuple[float, float, float], velocity: tuple[float, float, float] = (0.0, 0.0, 0.0),
              yaw: float = 0.0) -> Reference:
        """Start from this state (NWU), at rest in acceleration, e.g. while the vehicle is idle on the ground."""
        filter_reset(self.state, *(float(c) for c in position), *(float(c) for c in velocity), float(yaw))
        return self.reference

    def update(self, target: OffboardTarget, dt: float | None = None) -> Reference:
        """Advance ``dt`` toward an offboard target and return the reference now.

        Pass the same object every step until a new setpoint is parsed: a new object is a new sample,
        taken to describe the trajectory at the moment it is first seen.
        """
        if target is not self._target:
            self._target, self._serial = target, self._serial + 1
        filter_offboard(self.state, self.limit_row, tuple(float(x) for x in target), float(self._serial),
                        self.dt if dt is None else dt)
        return self.reference

    def hold(self, dt: float | None = None) -> Reference:
        """Stop smoothly wherever the brakes bring the reference, and stay there (HOLD, POSCTL)."""
        filter_hold(self.state, self.limit_row, self.dt if dt is None else dt)
        return self.reference

    def takeoff(self, altitude_m: float, dt: float | None = None) -> Reference:
        """Climb vertically to ``altitude_m`` (NWU z) at the vertical limits, holding x and y."""
        filter_takeoff(self.state, self.limit_row, float(altitude_m), self.dt if dt is None else dt)
        return self.reference

    def land(self, dt: float | None = None, ground_z_m: float = 0.0) -> Reference:
        """Descend at land_speed_m_s (MPC_LAND_SPEED) to LAND_PRESS_M below the ground, holding x and y."""
        filter_land(self.state, self.limit_row, float(ground_z_m), self.dt if dt is None else dt)
        return self.reference

    def goto(self, position: tuple[float, float, float], yaw: float, xy_speed_m_s: float,
             dt: float | None = None) -> Reference:
        """Fly to ``position`` (NWU) at <= ``xy_speed_m_s`` horizontally, turn to ``yaw`` (NaN: keep), hold."""
        x, y, z = (float(c) for c in position)
        filter_goto(self.state, self.limit_row, x, y, z, float(yaw), float(xy_speed_m_s), self.dt if dt is None else dt)
        return self.reference

    def rtl(self, home_xy: tuple[float, float], return_alt_m: float, loiter_alt_m: float, xy_speed_m_s: float,
            dt: float | None = None, ground_z_m: float = 0.0) -> Reference:
        """Return to launch as PX4's RtlDirect: climb to ``return_alt_m`` if lower, fly to ``home_xy`` at
        that height at ``xy_speed_m_s``, descend to ``loiter_alt_m``, land."""
        filter_rtl(self.state, self.limit_row, float(home_xy[0]), float(home_xy[1]), float(return_alt_m),
                   float(loiter_alt_m), float(xy_speed_m_s), float(ground_z_m), self.dt if dt is None else dt)
        return self.reference
