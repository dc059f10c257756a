"""The sections of the configuration that set up the edges: the MAVLink links (personality, ports, the
transport delay, jitter and loss, signing, the input budget) and the zenoh plane.  Validated like every
section (:mod:`fcu.config.sections`, which re-exports these)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

from fcu.config.loader import ConfigError, non_negative, parse_host_port, positive
from fcu.zenoh.schema import PERIODIC_KEYS


@dataclass(frozen=True)
class LinkConfig:
    """One MAVLink UDP link.  local_port null = PX4 SITL default for the instance, 0 = any free port."""

    local_port: int | None = None
    remote: str | None = None  # "HOST:PORT"; null = PX4 SITL default for the instance

    def __post_init__(self) -> None:
        if self.local_port is not None and not 0 <= self.local_port <= 65535:
            raise ConfigError("local_port: must be in 0..65535")
        if self.remote is not None:
            try:
                parse_host_port(self.remote)
            except ConfigError as err:
                raise ConfigError(f"remote: {err}") from None


@dataclass(frozen=True)
class MavlinkConfig:
    # px4: PX4 SITL's two UDP links; ardupilot: ArduCopter SITL's TCP SERIAL0 and a UDP GCS link.
    personality: Literal["px4", "ardupilot"] = "px4"
    gcs: LinkConfig = LinkConfig()
    api: LinkConfig = LinkConfig()  # px4 only
    tcp_port: int | None = None  # ardupilot only: null = 5760 + 10 * instance, 0 = any free port
    # Injected one-way transport delay on every link, both directions, in simulated time;
    # null = the input delay τ (delay.input_delay_s).
    transport_delay_s: float | None = None
    jitter_s: float = 0.0  # uniform extra delay in [0, jitter_s]
    loss: float = 0.0  # probability of dropping a datagram, each direction
    seed: int = 0
    peer_timeout_s: float = 5.0  # wall clock: peers heard within this get telemetry
    max_peers: int = 8
    # MAVLink 2 signing: a 32-byte key as 64 hex digits; null = unsigned links.  SETUP_SIGNING is
    # accepted signed with the current key, or unsigned on a link named in signing_trusted_links.
    signing_key_hex: str | None = None
    signing_trusted_links: tuple[str, ...] = ()
    # Datagrams each UDP link reads per plant step (unused credit is kept for 50 steps); the rest is
    # read and dropped, counted as dropped_budget, so that a flood costs the loop a bounded time.
    max_datagrams_per_step: int = 8
    # A step's streams on a UDP link go in datagrams of up to this many bytes, joined on message
    # boundaries as ArduPilot SITL's packetise sends them; 0: one message per datagram, as PX4's
    # mavlink module sends.  Answers (acks, parameters, STATUSTEXT) go one per datagram.
    datagram_bytes: int = 1400

    def __post_init__(self) -> None:
        if self.transport_delay_s is not None and self.transport_delay_s < 0:
            raise ConfigError("transport_delay_s: must be >= 0")
        non_negative(self, "jitter_s")
        if not 0.0 <= self.loss < 1.0:
            raise ConfigError("loss: must be in [0, 1)")
        positive(self, "peer_timeout_s")
        if self.max_peers < 1:
            raise ConfigError("max_peers: must be >= 1")
        if self.max_datagrams_per_step < 1:
            raise ConfigError("max_datagrams_per_step: must be >= 1")
        if not 0 <= self.datagram_bytes <= 65507:
            raise ConfigError("datagram_bytes: must be in 0..65507 (0: one message per datagram)")
        if self.signing_key_hex is not None:
            try:
                key = bytes.fromhex(self.signing_key_hex)
            except ValueError:
                key = b""
            if len(key) != 32:
                raise ConfigError("signing_key_hex: expected 64 hexadecimal digits (a 32-byte key)")
        if self.tcp_port is not None and not 0 <= self.tcp_port <= 65535:
            raise ConfigError("tcp_port: must be in 0..65535")
        for name in self.signing_trusted_links:
            if name not in ("gcs", "api", "tcp"):
                raise ConfigError(f"signing_trusted_links: unknown link {name!r} (expected gcs, api or tcp)")



@dataclass(frozen=True)
class ZenohConfig:
    enabled: bool = True
    listen: tuple[str, ...] = ()  # empty = tcp/127.0.0.1:(7447 + instance)
    connect: tuple[str, ...] = ()
    multicast_scouting: bool = False
    default_rate_hz: float = 100.0
    rates_hz: dict[str, float] = field(default_factory=dict)  # per key, e.g. {"control/position": 1000}

    def __post_init__(self) -> None:
        positive(self, "default_rate_hz")
        for key, rate in self.rates_hz.items():
            if key not in PERIODIC_KEYS:
                raise ConfigError(f"rates_hz.{key}: unknown key (allowed: {', '.join(PERIODIC_KEYS)})")
            if not (isinstance(rate, (int, float)) and rate > 0):
                raise ConfigError(f"rates_hz.{key}: must be a number > 0")
