"""The vehicles of one ``fcu run``: each one's configuration (its home, ports and seeds), its links, and
the visit the loop pays its edges (MAVLink server, zenoh bridge) when they have something to do.

Vehicle i of a fleet is SITL instance ``instance + i`` (sysid, default ports), as PX4's multi-instance
SITL: its home lies ``i * spacing_m`` east of the configured one, explicit local ports and the API
link's remote port are those of vehicle 0 + i (0 stays 0: any free port), and the GCS remote is
shared, so that one ground station sees the fleet.  Between visits the loop keeps, per vehicle, the
simulated time at which its edges next have something to do (:meth:`VehicleEdges.visit` returns
it), so a vehicle that nobody talks to costs nothing but its share of the kernel between its streams.
"""

from __future__ import annotations

import logging
import selectors
from collections.abc import Sequence
from typing import Any

from fcu.autopilot.autopilot import Autopilot
from fcu.config import Config, parse_host_port, with_override
from fcu.core.frames import nwu_to_global
from fcu.mavlink import ardupilot, px4
from fcu.mavlink.link import DelayedLink, LinkError, UdpLink
from fcu.mavlink.server import MavlinkServer
from fcu.mavlink.tcp_link import TcpServerLink

log = logging.getLogger("fcu.run")


def vehicle_configs(cfg: Config) -> list[Config]:
    """Every vehicle's configuration; vehicle 0's is ``cfg`` itself.  Vehicle i's disturbance and link
    seeds are ``cfg``'s + i, so that the vehicles do not fly one identical random sequence."""
    out = [cfg]
    m = cfg.mavlink
    for i in range(1, cfg.vehicles):
        _, lon = nwu_to_global(0.0, -i * cfg.spacing_m, cfg.home.lat_deg, cfg.home.lon_deg)
        v = with_override(cfg, "home.lon_deg", lon)
        v = with_override(v, "disturbance.seed", cfg.disturbance.seed + i)
        v = with_override(v, "mavlink.seed", m.seed + i)
        for key, port in (("mavlink.gcs.local_port", m.gcs.local_port), ("mavlink.api.local_port", m.api.local_port),
                          ("mavlink.tcp_port", m.tcp_port)):
            if port:  # None: the SITL default of the vehicle's instance; 0: any free port
                v = with_override(v, key, port + i)
        if m.api.remote is not None:
            host, port = parse_host_port(m.api.remote)
            v = with_override(v, "mavlink.api.remote", f"{host}:{port + i}")
        out.append(v)
    return out


def open_links(cfg: Config, instance: int, step_s: float) -> list[tuple[DelayedLink, dict[str, float]]]:
    """The links of the personality with its SITL defaults for ``instance`` where the config leaves them
    open, each with its default stream rates: px4 the GCS and API UDP links, ardupilot the TCP port and
    the UDP GCS link."""
    m = cfg.mavlink
    delay = link_delay(cfg)
    if m.personality == "ardupilot":
        udp = [("gcs", m.gcs, ardupilot.default_gcs_link(instance), ardupilot.GCS_STREAM_RATES_HZ)]
    else:
        udp = [("gcs", m.gcs, px4.default_gcs_link(instance), px4.GCS_STREAM_RATES_HZ),
               ("api", m.api, px4.default_api_link(instance), px4.API_STREAM_RATES_HZ)]
    links: list[tuple[DelayedLink, dict[str, float]]] = []
    try:
        if m.personality == "ardupilot":
            port = ardupilot.default_tcp_port(instance) if m.tcp_port is None else m.tcp_port
            links.append((TcpServerLink("tcp", "0.0.0.0", port, delay, m.jitter_s, m.loss, m.seed),
                          ardupilot.TCP_STREAM_RATES_HZ))
        for name, link_cfg, (local_port, remote), rates in udp:
            local = local_port if link_cfg.local_port is None else link_cfg.local_port
            target = remote if link_cfg.remote is None else parse_host_port(link_cfg.remote)
            links.append((UdpLink(name, "0.0.0.0", local, target, delay, m.jitter_s, m.loss, m.seed,
                                  m.peer_timeout_s, m.max_peers, m.max_datagrams_per_step, step_s,
                                  datagram_bytes=m.datagram_bytes), rates))
    except LinkError:
        for link, _ in links:
            link.close()
        raise
    return links


def link_delay(cfg: Config) -> float:
    m = cfg.mavlink
    return cfg.delay.input_delay_s if m.transport_delay_s is None else m.transport_delay_s


def describe_link(link: DelayedLink) -> str:
    if isinstance(link, TcpServerLink):
        return f"{link.name} link: listening on tcp port {link.local_address[1]}"
    return f"{link.name} link: local udp port {link.local_address[1]} -> {link.remote[0]}:{link.remote[1]}"


def log_links(servers: Sequence[MavlinkServer], delay_s: float) -> None:
    """One line per link of a lone vehicle; for a fleet, the first and last vehicle's."""
    shown = servers if len(servers) <= 2 else (servers[0], servers[-1])
    for server in shown:
        prefix = "" if len(servers) == 1 else f"sysid {server.sysid} "
        for e in server.endpoints:
            log.info("%s%s (transport delay %.1f ms each way)", prefix, describe_link(e.link), delay_s * 1e3)


class VehicleEdges:
    """One vehicle's MAVLink server and zenoh bridge (None: zenoh off), as the loop visits them."""

    __slots__ = ("autopilot", "server", "bridge")

    def __init__(self, autopilot: Autopilot, server: MavlinkServer, bridge: Any = None) -> None:
        self.autopilot = autopilot
        self.server = server
        self.bridge = bridge

    def visit(self, wall_t: float, unix_t: float, timing: Any, streams: dict[int, list[str]]) -> float:
        """After a step: what the vehicle said, the ``streams`` due that its builders make (by endpoint;
        the fleet's compiled telemetry has queued the others and sends every link's due datagrams after
        the visits), the messages whose transport delay has elapsed; the simulated time at which there is
        something to do again besides the streams."""
        server, bridge, autopilot = self.server, self.bridge, self.autopilot
        sim_t = autopilot.t
        # Most visits only hand over received messages: the snapshot is built when something reads it.
        snapshot = None
        if streams or bridge is not None or autopilot.has_events:
            snapshot = autopilot.snapshot
            server.say(snapshot.events, sim_t, wall_t)
            server.publish_streams(snapshot, wall_t, unix_t, streams)
            if bridge is not None:
                bridge.publish(snapshot, timing, wall_t)
        server.serve(sim_t, wall_t, unix_t)
        server.process(sim_t, wall_t)
        if snapshot is None and autopilot.snapshot_taken:
            # a handler read this step's snapshot, which took what had been said before it: say that now
            server.say(autopilot.snapshot.events, sim_t, wall_t)
        due = server.next_due()
        return due if bridge is None else min(due, bridge.next_due())


class Sockets:
    """Every socket of the fleet in one selector, each mapped to its vehicle and link: asking which are
    readable costs the same for one vehicle or a thousand, and names the links to read."""

    def __init__(self, servers: Sequence[MavlinkServer]) -> None:
        self._selector = selectors.DefaultSelector()
        self._fds: list[set[int]] = [set() for _ in servers]
        self.servers = servers
        self.dynamic = [any(isinstance(e.link, TcpServerLink) for e in s.endpoints) for s in servers]
        for i in range(len(servers)):
            self.update(i)

    def update(self, i: int) -> None:
        """Follow vehicle i's sockets (a TCP link gains and loses clients)."""
        # all again: a closed socket's number may already be a new socket's
        for fd in self._fds[i]:
            self._selector.unregister(fd)
        fds = {fd: j for j, e in enumerate(self.servers[i].endpoints) for fd in e.link.filenos()}
        self._fds[i] = set(fds)
        for fd, j in fds.items():
            self._selector.register(fd, selectors.EVENT_READ, (i, j))

    def ready(self) -> dict[int, set[int]]:
        """The vehicles with a readable socket now, each with its links (endpoint indices) to read."""
        ready: dict[int, set[int]] = {}
        for key, _ in self._selector.select(0):
            i, j = key.data
            ready.setdefault(i, set()).add(j)
        return ready

    def close(self) -> None:
        self._selector.close()
