"""``fcu run``: the headless flight controller, of one vehicle or a fleet (``--vehicles N``).

The only module that knows clocks, sockets, zenoh and signals together.  It paces the fleet's
simulated clock against the wall clock (``--speed-factor``), one kernel call per step for every
vehicle, visits a vehicle's edges (:class:`~fcu.app.vehicles.VehicleEdges`: its MAVLink links and
zenoh keys) only in the steps in which they have something to do, reads the sockets that have
something to read once per step, and shuts down cleanly on SIGINT/SIGTERM.
"""

from __future__ import annotations

import gc
import logging
import signal
import sys
import time
from collections import Counter
from collections.abc import Sequence
from types import ModuleType
from typing import Any

import numpy as np

from fcu.app.cli_util import OneLineParser, fail
from fcu.app.pacing import Pacer
from fcu.app.vehicles import Sockets, VehicleEdges, link_delay, log_links, open_links, vehicle_configs
from fcu.app.wake_times import WakeTimes
from fcu.autopilot.fleet import Fleet
from fcu.autopilot.fleet_kernel import FLEET
from fcu.config import Config, ConfigError, load_config, with_override
from fcu.core.compiling import compile_kernel, kernel_cached
from fcu.mavlink import ardupilot, px4
from fcu.mavlink.fleet_telemetry import TELEMETRY, FleetTelemetry
from fcu.mavlink.link import LinkError
from fcu.mavlink.server import STREAM_COLUMNS, MavlinkServer
from fcu.mavlink.streams import StreamTable

log = logging.getLogger("fcu.run")
PROG = "fcu run"
PERSONALITIES: dict[str, ModuleType] = {"px4": px4, "ardupilot": ardupilot}
IO_EVERY_STEPS = 10  # within a catch-up batch (speed factor > 1), read the sockets every 10 steps
# A fleet's vehicles start their streams in 20 successive steps, and their zenoh grids are shifted likewise, so
# that their streams (50 Hz: 20 steps) are spread over the steps instead of all falling into one.
STAGGER_STEPS = 20
QUERY_TURNS = 50  # a fleet's zenoh queries are answered for 1/50 of its vehicles per loop turn
TIMING_EVERY_STEPS = 100  # a fleet's timing keys share one window of the pacer, renewed this often
_EPS_S = 1e-9
_NONE_DUE: dict[int, list[str]] = {}  # a visit in a step in which none of the vehicle's streams needs its builders


def build_parser() -> OneLineParser:
    p = OneLineParser(prog=PROG,
                      description="Run the simulated flight controller (MAVLink like PX4 or ArduCopter SITL).")
    p.add_argument("--config", help="YAML config (default: built-in defaults, rotor and tilt limits on)")
    p.add_argument("--instance", type=int, default=0, help="SITL instance i: sysid 1+i, ports +i (default 0)")
    p.add_argument("--vehicles", type=int, metavar="N",
                   help="fly N vehicles (default 1): vehicle j is instance i+j (sysid 1+i+j, ports +i+j)")
    p.add_argument("--spacing", type=float, metavar="M",
                   help="the vehicles' homes lie on a row east, M metres apart (default 2)")
    p.add_argument("--personality", choices=sorted(PERSONALITIES), default=None,
                   help="MAVLink personality: px4 (PX4 SITL's UDP links, default) or ardupilot (ArduCopter SITL's "
                        "TCP 5760+10i and UDP to 14550+10i)")
    p.add_argument("--speed-factor", type=float, help="simulated seconds per wall second (default 1)")
    p.add_argument("--gcs-udp", metavar="HOST:PORT", help="GCS link remote (default 127.0.0.1:14550)")
    p.add_argument("--api-udp", metavar="HOST:PORT",
                   help="API link remote (default 127.0.0.1:14540+i, 14549 from i = 10 on); vehicle j sends to PORT+j")
    p.add_argument("--gcs-local-port", type=int, metavar="P",
                   help="GCS link local port (default 18570+i, 0 = any); vehicle j binds P+j")
    p.add_argument("--api-local-port", type=int, metavar="P",
                   help="API link local port (default 14580+i, 0 = any); vehicle j binds P+j")
    p.add_argument("--tcp-port", type=int, metavar="P",
                   help="ardupilot: TCP port (default 5760+10i, 0 = any); vehicle j listens on P+j")
    p.add_argument("--link-delay-s", type=float, metavar="S",
                   help="transport delay each way (default: delay.input_delay_s)")
    p.add_argument("--predictor", action="store_true", default=None,
                   help="set controller.predictor: the loops act on the state predicted τ ahead")
    p.add_argument("--no-zenoh", action="store_true", help="run without the zenoh monitoring plane")
    p.add_argument("--zenoh-listen", action="append", metavar="ENDPOINT", help="zenoh listen endpoint (repeatable)")
    p.add_argument("--zenoh-connect", action="append", metavar="ENDPOINT", help="zenoh connect endpoint (repeatable)")
    p.add_argument("--status-interval", type=float, default=10.0, metavar="S", help="wall seconds between status lines")
    p.add_argument("--log-level", default="INFO", choices=["DEBUG", "INFO", "WARNING", "ERROR"])
    return p


def resolve_config(args: Any) -> Config:
    cfg = load_config(args.config)
    overrides = {
        "speed_factor": args.speed_factor,
        "mavlink.personality": args.personality,
        "mavlink.gcs.remote": args.gcs_udp,
        "mavlink.api.remote": args.api_udp,
        "mavlink.gcs.local_port": args.gcs_local_port,
        "mavlink.api.local_port": args.api_local_port,
        "mavlink.tcp_port": args.tcp_port,
        "mavlink.transport_delay_s": args.link_delay_s,
        "controller.predictor": args.predictor,
        "zenoh.listen": args.zenoh_listen,
        "zenoh.connect": args.zenoh_connect,
        "zenoh.enabled": False if args.no_zenoh else None,
        "vehicles": args.vehicles,
        "spacing_m": args.spacing,
    }
    for key, value in overrides.items():
        if value is not None:
            cfg = with_override(cfg, key, value)
    if args.instance < 0 or args.instance > 200:
        raise ConfigError("--instance: must be in 0..200")
    last = args.instance + cfg.vehicles
    if last > 255:
        raise ConfigError(f"vehicles: the last vehicle's sysid would be {last} (1 + instance + i must stay <= 255)")
    return cfg


class FleetTiming:
    """The pacer's summary of its recent steps, shared by a fleet's ``timing`` keys: taken once per
    ``every_steps``, not once per vehicle (the first would empty the window for all the others)."""

    def __init__(self, pacer: Pacer, every_steps: int) -> None:
        self.pacer = pacer
        self.wall_period = pacer.wall_period
        self.every_steps = every_steps
        self._at = -every_steps
        self._recent: dict[str, float] = {}

    def recent(self) -> dict[str, float]:
        if self.pacer.steps - self._at >= self.every_steps:
            self._at, self._recent = self.pacer.steps, self.pacer.recent()
        return self._recent


class Daemon:
    """The loop: step the fleet on schedule, visit the vehicles whose edges have something to do."""

    def __init__(self, cfg: Config, instance: int, *, status_interval: float = 10.0) -> None:
        self.cfg = cfg
        self.instance = instance
        self.status_interval = status_interval
        self.stop_requested = False
        personality = PERSONALITIES[cfg.mavlink.personality]
        configs = vehicle_configs(cfg)
        self.fleet = Fleet(configs, [personality.sysid_for_instance(instance + i) for i in range(len(configs))],
                           rules=personality.RULES)
        links: list[list[Any]] = []
        servers: list[MavlinkServer] = []
        try:
            for i, vcfg in enumerate(configs):
                links.append(open_links(vcfg, instance + i, self.fleet.dt))
            # every link's stream schedule is a row of one table, which one compiled call per step reads
            table = StreamTable(sum(len(each) for each in links), STREAM_COLUMNS)
            first_rows = np.cumsum([0] + [len(each) for each in links]).tolist()
            for i, (vcfg, ap) in enumerate(zip(configs, self.fleet.autopilots)):
                servers.append(MavlinkServer(vcfg, ap, instance=instance + i, personality=personality, links=links[i],
                                             unix_t=time.time(), streams_start_s=_stagger(i, self.fleet.dt),
                                             table=table, first_row=first_rows[i]))
        except LinkError:
            for each in links[len(servers):]:
                for link, _ in each:
                    link.close()
            for server in servers:
                server.close()
            raise
        log_links(servers, link_delay(cfg))
        self.telemetry = FleetTelemetry(table, servers, self.fleet, configs)
        self.vehicles = [VehicleEdges(ap, server) for ap, server in zip(self.fleet.autopilots, servers)]
        for i, v in enumerate(self.vehicles):
            v.autopilot.on_config_change = _follow_config(v.server, self.telemetry, i)
        self.sockets = Sockets(servers)
        # when each vehicle's edges next have something to do besides the streams (the fleet's telemetry
        # schedules those): on a step before the earliest, with nothing noted and no stream that needs the
        # builders, no vehicle is visited
        self._wakes = WakeTimes([server.next_due() for server in servers])
        self.session: Any = None
        self.outbox: Any = None
        if cfg.zenoh.enabled:
            self._open_zenoh(configs)

    def _open_zenoh(self, configs: list[Config]) -> None:
        """One session for the fleet, each vehicle's keys under its sysid."""
        from fcu.zenoh.outbox import Outbox
        from fcu.zenoh.publisher import ZenohBridge
        from fcu.zenoh.session import open_session

        self.session = open_session(self.cfg.zenoh, self.instance)
        if self.session is None:
            return
        self.outbox = Outbox()
        for i, (v, vcfg) in enumerate(zip(self.vehicles, configs)):
            v.bridge = ZenohBridge.open(vcfg, v.server, instance=self.instance + i, session=self.session,
                                        phase_s=_stagger(i, self.fleet.dt), outbox=self.outbox)
            if v.bridge is not None:
                v.server.on_event = v.bridge.event

    @property
    def autopilot(self) -> Any:
        """Vehicle 0 (the only one without ``--vehicles``)."""
        return self.fleet.autopilots[0]

    def run(self) -> None:
        fleet, vehicles = self.fleet, self.vehicles
        n, dt = fleet.n, fleet.dt
        bridged = [v for v in vehicles if v.bridge is not None]
        per_turn = -(-len(bridged) // QUERY_TURNS)
        turn = 0
        # Everything built so far lives as long as the loop: frozen, the collector no longer walks it
        # (~10^5 objects: a full collection took 30-170 ms here, as many late steps).
        gc.freeze()
        wall0 = time.monotonic()
        pacer = Pacer(dt, self.cfg.speed_factor, wall0)
        self.pacer = pacer
        timing = pacer if n == 1 else FleetTiming(pacer, TIMING_EVERY_STEPS)
        next_status = wall0 + self.status_interval
        sysids = f"sysid {vehicles[0].server.sysid}" if n == 1 else \
            f"{n} vehicles, sysids {vehicles[0].server.sysid}..{vehicles[-1].server.sysid}"
        log.info("flying: %s, %.0f Hz, speed factor %g", sysids, 1.0 / dt, self.cfg.speed_factor)
        try:
            while not self.stop_requested:
                wall = time.monotonic()
                due = pacer.due_steps(wall)
                if due:
                    # What arrived since the last step is read now, once: received during the wait it would
                    # bear the same simulated time, and every datagram of a flood would wake the loop.
                    self.read()
                for k in range(due):
                    start = time.perf_counter()
                    self.step(wall, timing)
                    pacer.record(wall, time.perf_counter() - start)
                    if k % IO_EVERY_STEPS == IO_EVERY_STEPS - 1 and k < due - 1:
                        self.read()
                    wall = time.monotonic()
                if bridged:
                    for _ in range(per_turn):
                        bridged[turn % len(bridged)].bridge.serve_queries()
                        turn += 1
                if wall >= next_status:
                    self._log_status(pacer)
                    next_status = wall + self.status_interval
                timeout = pacer.due_wall() - time.monotonic()
                if timeout > 0:
                    time.sleep(timeout)
        finally:
            self.close()

    def read(self) -> None:
        """Read every link with something to read into its delay line."""
        ready = self.sockets.ready()
        if not ready:
            return
        sim_t, wall, wakes = self.fleet.t, time.monotonic(), self._wakes
        for i, endpoints in ready.items():
            wakes.lower(i, self.vehicles[i].server.receive(sim_t, wall, endpoints))
            if self.sockets.dynamic[i]:
                self.sockets.update(i)

    def step(self, wall: float, timing: Any) -> None:
        """One step of the fleet, then the visits of the vehicles whose edges have something to do in it
        and the datagrams due out.  ``timing``: the pacer's figures, for the zenoh ``timing`` keys."""
        fleet, telemetry, wakes = self.fleet, self.telemetry, self._wakes
        fleet.step(wall)
        t = fleet.t + _EPS_S
        unix = time.time()
        streams = telemetry.step(wall, unix)
        if t >= wakes.earliest or fleet.noted or streams:
            visits = wakes.pop_due(t)
            if fleet.noted or streams:
                visits = sorted(set(visits).union(fleet.take_noted(), streams))
            vehicles = self.vehicles
            for i in visits:
                wakes.set(i, vehicles[i].visit(wall, unix, timing, streams.get(i, _NONE_DUE)))
                telemetry.visited(i)
        telemetry.flush()
        if self.outbox is not None:
            self.outbox.flush()

    def _log_status(self, pacer: Pacer) -> None:
        s = pacer.stats()
        timing = (f"period {s['period_s'] * 1e3:.3f} ms jitter p50 {s['jitter_p50_s'] * 1e3:.3f} "
                  f"p99 {s['jitter_p99_s'] * 1e3:.3f} ms overruns {s['overruns']} cpu {s['cpu_per_step_s'] * 1e6:.1f} "
                  f"us/step")
        t = self.fleet.t
        if self.fleet.n == 1:
            ap, server = self.autopilot, self.vehicles[0].server
            north, west, up = ap.position
            links = " ".join(f"{name} rx {c['rx_packets']} tx {c['tx_packets']} rej {c['rx_rejected']} "
                             f"drop {c['dropped_budget']}" for name, c in server.counters().items())
            log.info("t %.1f s | %s %s | NED (%.2f, %.2f, %.2f) | %s | %s", t, ap.mode,
                     "armed" if ap.modes.armed else "disarmed", north, 0.0 - west, 0.0 - up, timing, links)
            return
        aps = self.fleet.autopilots
        modes = Counter(str(ap.mode) for ap in aps)
        armed = sum(1 for ap in aps if ap.modes.armed)
        totals: dict[str, Counter] = {}
        for v in self.vehicles:
            for name, c in v.server.counters().items():
                totals.setdefault(name, Counter()).update(
                    {key: c[key] for key in ("rx_packets", "tx_packets", "rx_rejected", "dropped_budget")})
        links = " ".join(f"{name} rx {c['rx_packets']} tx {c['tx_packets']} rej {c['rx_rejected']} "
                         f"drop {c['dropped_budget']}" for name, c in totals.items())
        log.info("t %.1f s | %d vehicles: %s; %d armed | %s, max %.3f ms | %s", t, len(aps),
                 ", ".join(f"{mode} {count}" for mode, count in sorted(modes.items())), armed, timing,
                 s["jitter_max_s"] * 1e3, links)

    def close(self) -> None:
        if self.outbox is not None:  # what the loop published goes out before the keys are undeclared
            self.outbox.close()
            self.outbox = None
        for v in self.vehicles:
            if v.bridge is not None:
                v.server.on_event = None
                v.bridge.close()
                v.bridge = None
            v.server.close()
        if self.session is not None:
            self.session.close()
            self.session = None
        self.sockets.close()


def _stagger(i: int, dt: float) -> float:
    """When vehicle i's streams start (their phase) and its zenoh grid's phase: vehicle 0 at the start, the
    others one step apart, so that the streams of equal rates meet in as few steps as can be."""
    return (i % STAGGER_STEPS) * dt


def _follow_config(server: MavlinkServer, telemetry: FleetTelemetry, i: int) -> Any:
    """Vehicle i's on_config_change: its links follow the delay, jitter and loss parameters, its streams
    the vehicle."""
    def changed(cfg: Config) -> None:
        telemetry.configured(i, cfg)
        m = cfg.mavlink
        for endpoint in server.endpoints:
            endpoint.link.set_delay(link_delay(cfg), m.jitter_s, m.loss)
    return changed


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    logging.basicConfig(level=args.log_level, stream=sys.stderr,
                        format="%(asctime)s %(levelname)s %(name)s: %(message)s")
    # A cached kernel loads while the daemon opens its links and is ready before the loop starts, so that
    # nothing competes with the loop for the GIL once it runs.  Only the first run after an install
    # compiles the fleet's kernel (its only one; tens of seconds of CPU): in the background, while the
    # same kernel runs interpreted, so that the first HEARTBEAT still goes out at once.
    cached = kernel_cached(FLEET, TELEMETRY)
    compile_kernel(FLEET, TELEMETRY, wait=False)
    try:
        cfg = resolve_config(args)
        daemon = Daemon(cfg, args.instance, status_interval=args.status_interval)
    except (ConfigError, LinkError) as err:
        return fail(PROG, str(err))

    def request_stop(signum: int, frame: Any) -> None:
        daemon.stop_requested = True

    signal.signal(signal.SIGTERM, request_stop)
    signal.signal(signal.SIGINT, request_stop)
    if cached:
        compile_kernel(FLEET, TELEMETRY)
    daemon.run()
    log.info("stopped at t = %.3f s", daemon.fleet.t)
    return 0
