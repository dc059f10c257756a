"""YAML configuration, validated into frozen dataclasses.

Every section has defaults, so an empty file is a valid configuration (the daemon's defaults:
the paper's vehicle and gains with rotor and tilt limits on).  The loader is strict: an unknown
key, a value of the wrong type or out of range is a :class:`ConfigError` whose message names the
dotted key path, e.g. ``controller.iftsmc.position.k1: expected a number, got 'four'``.

Units are in the key names (``_s``, ``_m``, ``_hz``, ``_deg`` ...).  Vectors are per axis of the
core frame (the paper's z-up world, NWU; body FLU), see ``fcu.core.frames``.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
from dataclasses import dataclass
from typing import Any, Literal

from fcu.config.controller import (  # noqa: F401 - the controller's sections, re-exported with the rest
    CommandFilterConfig,
    ControllerConfig,
    ControllerModelConfig,
    IftsmcGains,
    IftsmcLoopGains,
    SmcGains,
    SmcLoopGains,
    Vec3,
)
from fcu.config.edges import LinkConfig, MavlinkConfig, ZenohConfig  # noqa: F401 - re-exported with the rest
from fcu.config.loader import ConfigError, non_negative, positive

MAX_VEHICLES = 255  # of one fcu run: vehicle i is sysid 1 + instance + i, a byte

# --------------------------------------------------------------------------- sections


@dataclass(frozen=True)
class VehicleConfig:
    """The airframe (paper §3).  Rotor thrust T_i = k_t·ω_i²; inertia about body x, y, z."""

    mass_kg: float = 1.7
    inertia_kg_m2: Vec3 = (4.8e-3, 4.9e-3, 9.8e-3)
    thrust_coeff: float = 1.0  # k_t
    yaw_coeff: float = 1.0  # k_w
    arm_length_m: float = 0.2  # l_t
    drag_N_s_per_m: Vec3 = (5.67e-4, 5.67e-4, 5.67e-4)  # K_x, K_y, K_z
    rotational_friction_N_m_s_per_rad: Vec3 = (5.67e-4, 5.67e-4, 5.67e-4)  # K_phi, K_theta, K_psi
    gravity_m_s2: float = 9.81
    # rigid_body: quaternion attitude, body rates, w x Jw.  euler: the paper's eq. (4).
    model: Literal["rigid_body", "euler"] = "rigid_body"
    # Per-rotor thrust limits k_t·ω² in N; null = unlimited (the paper).
    rotor_thrust_min_N: float | None = 0.0
    rotor_thrust_max_N: float | None = 8.5

    def __post_init__(self) -> None:
        positive(self, "mass_kg", "thrust_coeff", "yaw_coeff", "arm_length_m", "gravity_m_s2")
        if min(self.inertia_kg_m2) <= 0:
            raise ConfigError("inertia_kg_m2: every component must be > 0")
        lo, hi = self.rotor_thrust_min_N, self.rotor_thrust_max_N
        if lo is not None and hi is not None and hi <= lo:
            raise ConfigError("rotor_thrust_max_N: must be greater than rotor_thrust_min_N")


@dataclass(frozen=True)
class WindConfig:
    """The air's velocity, world NWU: a mean wind plus Dryden turbulence (MIL-F-8785C, low altitude).

    The vehicle feels the airspeed v − w: through its translational drag K (``vehicle.drag_N_s_per_m``)
    and through a body drag ½ρ·drag_area·‖v − w‖(v − w).  With a K as small as the paper's
    (5.67e-4 N·s/m: a 10 m/s wind pushes with 6 mN) only the body drag makes the wind felt;
    drag_area_m2 is the body's C_d·A (about 0.05 m² for a 1.7 kg quadrotor), 0 = none, and it
    acts on the airspeed with or without wind.  The turbulence's intensities follow the wind speed at
    6 m (20 ft), speed_at_6m_m_s (null = the mean wind's horizontal speed), and its scale lengths the
    altitude it is evaluated at; it is seeded by the disturbance's seed.
    """

    mean_m_s: Vec3 = (0.0, 0.0, 0.0)
    turbulence: Literal["none", "dryden"] = "none"
    speed_at_6m_m_s: float | None = None
    altitude_m: float = 2.0  # where the turbulence is evaluated (the paper's trajectory flies at 1-3 m)
    drag_area_m2: float = 0.0
    air_density_kg_m3: float = 1.225

    def __post_init__(self) -> None:
        positive(self, "altitude_m", "air_density_kg_m3")
        non_negative(self, "drag_area_m2")
        if self.speed_at_6m_m_s is not None and self.speed_at_6m_m_s < 0:
            raise ConfigError(f"speed_at_6m_m_s: must be >= 0, got {self.speed_at_6m_m_s}")


@dataclass(frozen=True)
class DisturbanceConfig:
    """Bounded disturbances of the paper, redrawn every plant step (zero-order hold), and the wind.

    literal: scale·Σ_{i=1..terms} U(0,1) (MATLAB ``scale*sum(rand(10,1))``, mean scale·terms/2);
    zero_mean_uniform: scale·Σ (U(0,1) − ½); gaussian: scale·Σ N(0,1); none: zero.
    bias_m_s2 is added to every axis of d_p, so that a sweep can move the mean apart from the
    spread (the scale).
    """

    model: Literal["literal", "zero_mean_uniform", "gaussian", "none"] = "literal"
    position_scale_m_s2: float = 0.1
    attitude_scale_rad_s2: float = 0.02
    terms: int = 10
    seed: int = 0
    bias_m_s2: float = 0.0
    wind: WindConfig = WindConfig()

    def __post_init__(self) -> None:
        non_negative(self, "position_scale_m_s2", "attitude_scale_rad_s2")
        if self.terms < 1:
            raise ConfigError("terms: must be >= 1")


@dataclass(frozen=True)
class DelayConfig:
    """Input delay on the four inputs U (paper eq. 6); before t = 0 the input is hover thrust."""

    input_delay_s: float = 0.020
    model: Literal["transport", "pade"] = "transport"

    def __post_init__(self) -> None:
        non_negative(self, "input_delay_s")
        if self.model == "pade" and self.input_delay_s == 0.0:
            raise ConfigError("input_delay_s: the pade model needs a delay > 0")


@dataclass(frozen=True)
class RatesConfig:
    plant_hz: float = 1000.0
    control_hz: float = 1000.0

    def __post_init__(self) -> None:
        positive(self, "plant_hz", "control_hz")
        ratio = self.plant_hz / self.control_hz
        if abs(ratio - round(ratio)) > 1e-9 or round(ratio) < 1:
            raise ConfigError("control_hz: plant_hz must be an integer multiple of control_hz")


@dataclass(frozen=True)
class TrajectoryConfig:
    """A reference trajectory in the core frame (NWU, z up).  Unused fields are ignored by a type."""

    type: Literal["paper", "hover", "step", "circle", "figure8"] = "paper"
    center_m: Vec3 = (0.0, 0.0, 2.0)  # hover point / circle and figure-8 centre
    radius_m: float = 1.0  # circle radius, figure-8 half-width
    angular_rate_rad_s: float = 0.5  # circle / figure-8 angular frequency
    step_m: Vec3 = (1.0, 0.0, 0.0)  # step: offset applied at step_time_s
    step_time_s: float = 1.0
    yaw_rad: float = 0.0

    def __post_init__(self) -> None:
        positive(self, "radius_m", "angular_rate_rad_s")
        non_negative(self, "step_time_s")


@dataclass(frozen=True)
class ScenarioConfig:
    """What ``fcu sim`` flies."""

    trajectory: TrajectoryConfig = TrajectoryConfig()
    duration_s: float = 20.0
    # ref: at rest, level, at p_ref(0); origin: at rest at the origin (harder, EQUATIONS A15).
    initial_state: Literal["ref", "origin"] = "ref"

    def __post_init__(self) -> None:
        positive(self, "duration_s")


@dataclass(frozen=True)
class LimitsConfig:
    """Reference-filter limits for offboard and auto modes, after PX4's MPC_* parameters."""

    xy_vel_max_m_s: float = 12.0  # MPC_XY_VEL_MAX
    z_vel_max_up_m_s: float = 3.0  # MPC_Z_VEL_MAX_UP
    z_vel_max_down_m_s: float = 1.5  # MPC_Z_VEL_MAX_DN
    xy_acc_max_m_s2: float = 5.0  # MPC_ACC_HOR_MAX
    z_acc_max_m_s2: float = 4.0  # MPC_ACC_UP_MAX
    jerk_max_m_s3: float = 8.0  # MPC_JERK_MAX
    yaw_rate_max_deg_s: float = 45.0  # MPC_YAWRAUTO_MAX: how fast the reference filter turns the heading
    land_speed_m_s: float = 0.7  # MPC_LAND_SPEED
    xy_cruise_m_s: float = 5.0  # MPC_XY_CRUISE: horizontal speed of auto modes (reposition, return)
    fence_radius_m: float = 200.0  # horizontal distance from home a setpoint may ask for
    fence_alt_max_m: float = 120.0

    def __post_init__(self) -> None:
        positive(self, *(f.name for f in dataclasses.fields(self)))


@dataclass(frozen=True)
class FailsafeConfig:
    """Timeouts; the offboard-loss ones count wall-clock time (PX4 PR 12010)."""

    offboard_loss_timeout_s: float = 1.0  # COM_OF_LOSS_T, wall clock
    offboard_loss_land_delay_s: float = 5.0  # hold this long (wall clock) after loss, then land
    auto_disarm_s: float = 10.0  # COM_DISARM_PRFLT: armed on the ground without takeoff, simulated time
    land_disarm_s: float = 2.0  # COM_DISARM_LAND: after touchdown, simulated time
    takeoff_alt_m: float = 2.5  # MIS_TAKEOFF_ALT
    guided_timeout_s: float = 3.0  # GUID_TIMEOUT (ardupilot): velocity and acceleration targets expire, wall clock

    def __post_init__(self) -> None:
        positive(self, *(f.name for f in dataclasses.fields(self)))


@dataclass(frozen=True)
class ReturnConfig:
    """Return mode as PX4 v1.15's navigator flies it (multicopter defaults, rc.mc_defaults)."""

    return_alt_m: float = 30.0  # RTL_RETURN_ALT, above home
    descend_alt_m: float = 10.0  # RTL_DESCEND_ALT: descend above home to this, then land
    cone_angle_deg: float = 45.0  # RTL_CONE_ANG: half-angle of the return cone; 0 = always return_alt_m
    min_dist_m: float = 10.0  # RTL_MIN_DIST: within this of home the cone applies
    acceptance_radius_m: float = 2.0  # NAV_ACC_RAD

    def __post_init__(self) -> None:
        positive(self, "return_alt_m", "descend_alt_m", "min_dist_m", "acceptance_radius_m")
        if not 0.0 <= self.cone_angle_deg <= 90.0:
            raise ConfigError("cone_angle_deg: must be in [0, 90]")


@dataclass(frozen=True)
class BatteryConfig:
    """The simulated pack, PX4 SITL's defaults for cells and voltages (BAT1_*, battery_simulator) and its
    warning thresholds and failsafe (BAT_*_THR, COM_LOW_BAT_ACT).  It is drained by the electrical power
    of the rotors: the ideal induced power T^1.5 / sqrt(2 rho A) of each, over the figure of merit and
    the motor efficiency, plus the avionics."""

    capacity_mah: float = 5000.0  # BAT1_CAPACITY
    cells: int = 4  # BAT1_N_CELLS (PX4 SITL: 4)
    cell_full_v: float = 4.05  # BAT1_V_CHARGED
    cell_empty_v: float = 3.6  # BAT1_V_EMPTY
    internal_resistance_ohm: float = 0.005  # BAT1_R_INTERNAL, per cell
    min_remaining: float = 0.0  # SIM_BAT_MIN_PCT / 100: the simulated pack never drains below this
    low_threshold: float = 0.15  # BAT_LOW_THR
    critical_threshold: float = 0.07  # BAT_CRIT_THR
    emergency_threshold: float = 0.05  # BAT_EMERGEN_THR
    # COM_LOW_BAT_ACT: 0 warning only, 2 land at critical, 3 return at critical and land at emergency
    low_battery_action: int = 0
    rotor_diameter_m: float = 0.254  # a 10-inch propeller
    figure_of_merit: float = 0.7
    motor_efficiency: float = 0.8
    avionics_power_w: float = 5.0
    air_density_kg_m3: float = 1.225

    def __post_init__(self) -> None:
        positive(self, "capacity_mah", "cell_full_v", "cell_empty_v", "rotor_diameter_m", "figure_of_merit",
                 "motor_efficiency", "air_density_kg_m3")
        non_negative(self, "internal_resistance_ohm", "avionics_power_w")
        if self.cells < 1:
            raise ConfigError("cells: must be >= 1")
        if self.cell_empty_v >= self.cell_full_v:
            raise ConfigError("cell_empty_v: must be below cell_full_v")
        if not 0.0 <= self.min_remaining < 1.0:
            raise ConfigError("min_remaining: must be in [0, 1)")
        if not 0.0 < self.emergency_threshold < self.critical_threshold < self.low_threshold < 1.0:
            raise ConfigError("low_threshold: need 0 < emergency_threshold < critical_threshold < low_threshold < 1")
        if self.low_battery_action not in (0, 2, 3):
            raise ConfigError("low_battery_action: must be 0 (warning), 2 (land) or 3 (return, then land)")
        if not 0.0 < self.figure_of_merit <= 1.0 or not 0.0 < self.motor_efficiency <= 1.0:
            raise ConfigError("figure_of_merit: figure_of_merit and motor_efficiency must be in (0, 1]")


@dataclass(frozen=True)
class HomeConfig:
    lat_deg: float = 47.397742  # PX4 SITL's default home (Zurich)
    lon_deg: float = 8.545594
    alt_m: float = 488.0

    def __post_init__(self) -> None:
        if not -90.0 <= self.lat_deg <= 90.0:
            raise ConfigError("lat_deg: must be in [-90, 90]")
        if not -180.0 <= self.lon_deg <= 180.0:
            raise ConfigError("lon_deg: must be in [-180, 180]")


@dataclass(frozen=True)
class Config:
    vehicle: VehicleConfig = VehicleConfig()
    controller: ControllerConfig = ControllerConfig()
    disturbance: DisturbanceConfig = DisturbanceConfig()
    delay: DelayConfig = DelayConfig()
    rates: RatesConfig = RatesConfig()
    scenario: ScenarioConfig = ScenarioConfig()
    mavlink: MavlinkConfig = MavlinkConfig()
    limits: LimitsConfig = LimitsConfig()
    failsafe: FailsafeConfig = FailsafeConfig()
    rtl: ReturnConfig = ReturnConfig()
    battery: BatteryConfig = BatteryConfig()
    home: HomeConfig = HomeConfig()
    zenoh: ZenohConfig = ZenohConfig()
    speed_factor: float = 1.0
    # fcu run: how many vehicles one process flies, on a row east of home this far apart
    vehicles: int = 1
    spacing_m: float = 2.0

    def __post_init__(self) -> None:
        positive(self, "speed_factor")
        non_negative(self, "spacing_m")
        if not 1 <= self.vehicles <= MAX_VEHICLES:
            raise ConfigError(f"vehicles: must be in 1..{MAX_VEHICLES}")

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    def digest(self) -> str:
        """SHA-256 of the resolved configuration (canonical JSON), first 16 hex digits."""
        text = json.dumps(self.to_dict(), sort_keys=True, default=list)
        return hashlib.sha256(text.encode()).hexdigest()[:16]
