"""The MAVLink endpoint of ``fcu run``: its links, inbound dispatch, streams, acks, STATUSTEXT.

It knows sockets and MAVLink, not physics: every decision about the vehicle is the
:class:`~fcu.autopilot.Autopilot`'s, which it calls and whose answers it puts on the wire.  The
personality (``px4``, ``ardupilot``) says how the wire looks; commands, parameters and missions are
served by ``command_service``, ``param_service`` and ``mission_service``.  Times: ``sim_t`` simulated
seconds (message times, stream intervals, link delays), ``wall_t`` monotonic wall seconds (peer
timeouts, STATUSTEXT rate limits).
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from types import ModuleType
from typing import Any, NamedTuple

from pymavlink.dialects.v20 import common as mavlink2

from fcu.autopilot.autopilot import Autopilot
from fcu.autopilot.snapshot import StepSnapshot
from fcu.config import Config
from fcu.mavlink import ardupilot, ardupilot_commands, outbound, px4, px4_commands, replies
from fcu.mavlink.codec import Encoder, Parser, message_id
from fcu.mavlink.command_service import CommandService
from fcu.mavlink.link import DelayedLink
from fcu.mavlink.mission_service import MESSAGES as MISSION_MESSAGES
from fcu.mavlink.mission_service import MissionService
from fcu.mavlink.param_service import ParamService
from fcu.mavlink.signing import disable_signing, enable_signing, signing_counters
from fcu.mavlink.streams import StreamScheduler, StreamTable

log = logging.getLogger(__name__)

R = mavlink2  # MAV_RESULT_* and MAV_CMD_* constants
_BEHAVIOUR = {px4: px4_commands, ardupilot: ardupilot_commands}
# Every message a link can stream, as the columns of its schedule: PX4's default streams in their order first.
STREAMABLE = frozenset(outbound.BUILDERS) - outbound.REQUEST_ONLY | {"MISSION_CURRENT"}
STREAM_COLUMNS = tuple(dict.fromkeys([*px4.GCS_STREAM_RATES_HZ, *px4.API_STREAM_RATES_HZ, *sorted(STREAMABLE)]))


@dataclass
class LinkEndpoint:
    """One link with its own parser, stream schedule and encoder (MAVLink sequence numbers are per link)."""

    link: DelayedLink
    streams: StreamScheduler
    enc: Encoder
    parser: Parser = field(default_factory=Parser)


class Request(NamedTuple):
    """Where a message came from, so the answer goes back to the sender (one per message: a tuple is
    the cheapest immutable record)."""

    endpoint: LinkEndpoint
    addr: Any
    sysid: int
    compid: int


class MavlinkServer:
    """Every link of one vehicle.  ``links`` pairs each link with its default stream rates; their
    schedules are rows ``first_row`` on of ``table`` (a fleet's, see :mod:`fcu.mavlink.fleet_telemetry`;
    None: a table of its own)."""

    def __init__(self, cfg: Config, autopilot: Autopilot, *, instance: int, personality: ModuleType,
                 links: list[tuple[DelayedLink, dict[str, float]]], unix_t: float = 0.0,
                 streams_start_s: float = -math.inf, table: StreamTable | None = None, first_row: int = 0) -> None:
        self.autopilot = autopilot
        self.on_event: Callable[[float, int, str], None] | None = None  # (sim_t, severity, text): zenoh's events
        self.personality = personality
        self.sysid = personality.sysid_for_instance(instance)
        self.compid = personality.COMPID
        self.builders = dict(outbound.make_builders(personality))
        self.builders["MISSION_CURRENT"] = lambda enc, s, h: enc.encode(self.missions.current_message())
        table = StreamTable(len(links), STREAM_COLUMNS) if table is None else table
        self.endpoints = [LinkEndpoint(link, StreamScheduler(rates, STREAMABLE, start_s=streams_start_s, table=table,
                                                             row=first_row + j),
                                       Encoder(self.sysid, self.compid, table.seq, first_row + j))
                          for j, (link, rates) in enumerate(links)]
        self.commands = CommandService(self, _BEHAVIOUR[personality])
        self.param_service = ParamService(self, cfg, autopilot, personality)
        self.params = self.param_service.params
        self.missions = MissionService(self, autopilot, home_is_item_0=personality is ardupilot,
                                       mission_state=personality.MISSION_STATE_REPORTED,
                                       reached_repeats=personality.MISSION_REACHED_REPEATS)
        self._home = (cfg.home.lat_deg, cfg.home.lon_deg, cfg.home.alt_m)
        self._unix_t = 0.0
        self._handlers = {
            "HEARTBEAT": self._on_heartbeat,
            "SET_POSITION_TARGET_LOCAL_NED": self.commands.on_position_target,
            "SET_POSITION_TARGET_GLOBAL_INT": self.commands.on_position_target,
            "COMMAND_LONG": self.commands.on_command,
            "COMMAND_INT": self.commands.on_command,
            "SET_MODE": self.commands.on_set_mode,
            "PARAM_REQUEST_LIST": self.param_service.on_param,
            "PARAM_REQUEST_READ": self.param_service.on_param,
            "PARAM_SET": self.param_service.on_param,
            "REQUEST_DATA_STREAM": self.param_service.on_request_data_stream,
            "FILE_TRANSFER_PROTOCOL": self._on_ftp,
            "TIMESYNC": self._on_timesync,
            "PING": self._on_ping,
            "SETUP_SIGNING": self._on_setup_signing,
            **{kind: self.missions.on_mission for kind in MISSION_MESSAGES},
        }
        wanted = frozenset(message_id(name) for name in self._handlers)
        for e in self.endpoints:  # the rest is checked and counted, not decoded
            e.parser.wanted = wanted
        self.trusted_links = frozenset(cfg.mavlink.signing_trusted_links)
        self.signing = False
        if cfg.mavlink.signing_key_hex is not None:
            self.set_signing_key(bytes.fromhex(cfg.mavlink.signing_key_hex), unix_t)

    def set_signing_key(self, key: bytes, unix_t: float) -> None:
        """Sign every link with ``key``; an all-zero key switches signing off (ArduPilot's convention)."""
        self.signing = any(key)
        for link_id, e in enumerate(self.endpoints):
            e.streams.table.signed[e.streams.row] = self.signing
            if self.signing:
                enable_signing(e.parser.mav, e.enc.mav, key, link_id=link_id,
                               trusted=e.link.name in self.trusted_links, unix_s=unix_t)
            else:
                disable_signing(e.parser.mav, e.enc.mav)

    # ------------------------------------------------------------------ the loop's calls

    def receive(self, sim_t: float, wall_t: float, endpoints: Iterable[int]) -> float:
        """Drain the sockets of ``endpoints`` (indices) into their links' delay lines; when the earliest
        datagram received on them is due (inf: none), which is all that reading changes of :meth:`next_due`."""
        earliest = math.inf
        for j in endpoints:
            link = self.endpoints[j].link
            link.receive(sim_t, wall_t)
            earliest = min(earliest, link.next_in())
        return earliest

    def process(self, sim_t: float, wall_t: float) -> None:
        """Handle every message whose transport delay has elapsed."""
        for e in self.endpoints:
            due = e.link.inbound(sim_t)
            if due:
                parser = e.parser
                for data, addr in due:
                    for msg in parser.feed(data):
                        self._dispatch(msg, e, addr, sim_t, wall_t)
                e.link.rx_rejected = parser.rejected

    def publish_streams(self, snapshot: StepSnapshot, wall_t: float, unix_t: float,
                        due: dict[int, list[str]] | None = None) -> None:
        """Queue the streams that are due after the step of ``snapshot``.  ``due``: the streams to build, by
        endpoint index, where a fleet's schedule has found them (None: ask each link's scheduler)."""
        self._unix_t = unix_t
        sim_t = snapshot.t
        surroundings = None
        builders = self.builders
        built: dict[str, bytes] = {}  # a message due on several links is built once, restamped for the others
        for j, e in enumerate(self.endpoints):
            names = e.streams.due(sim_t) if due is None else due.get(j)
            if names:
                surroundings = surroundings or self.surroundings()
                enc = e.enc
                frames = []
                for name in names:
                    frame = built.get(name)
                    if frame:
                        frame = enc.restamp(frame)
                    if frame is None:
                        frame = built[name] = builders[name](enc, snapshot, surroundings)
                    if frame:
                        frames.append(frame)
                e.link.send_all(frames, sim_t, wall_t)

    def serve(self, sim_t: float, wall_t: float, unix_t: float) -> None:
        """The parameter bursts and mission events due now."""
        self._unix_t = unix_t
        self.param_service.send_due(sim_t)
        self.missions.publish(sim_t, wall_t)

    def next_due(self) -> float:
        """The simulated time at which the links next have something to do besides the streams (which a
        fleet's telemetry schedules, sending what is due out): a received datagram to hand over, a repeated
        MISSION_ITEM_REACHED; -inf (at once) while a parameter list or a mission upload is under way."""
        if self.param_service.listing or self.missions.uploading:
            return -math.inf
        due = self.missions.next_due()
        for e in self.endpoints:
            t = e.link.next_in()
            if t < due:
                due = t
        return due

    def close(self) -> None:
        for e in self.endpoints:
            e.link.close()

    def statustext(self, severity: int, text: str, sim_t: float, wall_t: float) -> None:
        """Broadcast one of the vehicle's events (rate limited by its stream) as STATUSTEXT on every link."""
        log.info("statustext %d: %s", self.sysid, text)
        for e in self.endpoints:
            for frame in replies.statustext(e.enc, severity, text):
                e.link.send(frame, sim_t, wall_t)

    def counters(self) -> dict[str, dict[str, Any]]:
        out = {}
        for e in self.endpoints:
            out[e.link.name] = c = e.link.counters()
            if self.signing:
                c.update(signing_counters(e.parser.mav))
        return out


    def surroundings(self) -> outbound.Surroundings:
        """What a message needs beyond the vehicle's snapshot: home and the wall clock."""
        return outbound.Surroundings(*self._home, self._unix_t)

    # ------------------------------------------------------------------ for the services

    def reply(self, req: Request, data: bytes, sim_t: float) -> None:
        req.endpoint.link.send_to(data, req.addr, sim_t)

    def broadcast(self, msg: Any, sim_t: float, wall_t: float) -> None:
        """One message to every peer of every link."""
        for e in self.endpoints:
            e.link.send(e.enc.encode(msg), sim_t, wall_t)

    def ack(self, req: Request, command: int, result: int, sim_t: float) -> None:
        self.reply(req, replies.command_ack(req.endpoint.enc, command, result, req.sysid, req.compid), sim_t)

    def reject(self, reason: str, sim_t: float, wall_t: float) -> None:
        """Say a refusal on the vehicle's event stream, which STATUSTEXT and zenoh both carry."""
        self.autopilot.announce(R.MAV_SEVERITY_WARNING, reason, wall_t)

    def report(self, result: int, reason: str, sim_t: float, wall_t: float) -> None:
        """Say why a command was refused, before its COMMAND_ACK goes (as PX4 and ArduPilot do).  A refusal
        of the autopilot's own is in its stream already, with its severity, and the stream says a text
        once: the same text again here adds nothing."""
        if result != R.MAV_RESULT_ACCEPTED and reason:
            self.reject(reason, sim_t, wall_t)
        self.say(self.autopilot.take_events(), sim_t, wall_t)

    def say(self, events: Iterable[tuple[int, str]], sim_t: float, wall_t: float) -> None:
        """The vehicle's events, as STATUSTEXT on every link and to ``on_event``: one stream, two outputs."""
        for severity, text in events:
            self.statustext(severity, text, sim_t, wall_t)
            if self.on_event is not None:
                self.on_event(sim_t, severity, text)

    def for_us(self, target_system: int, target_component: int) -> bool:
        return target_system in (0, self.sysid) and target_component in (0, self.compid)

    # ------------------------------------------------------------------ dispatch

    def _dispatch(self, msg: Any, e: LinkEndpoint, addr: Any, sim_t: float, wall_t: float) -> None:
        if msg.get_srcSystem() == self.sysid and msg.get_srcComponent() == self.compid:
            return  # our own traffic reflected back: both autopilots ignore it
        handler = self._handlers.get(msg.get_type())
        if handler is None:
            return
        e.link.note_peer(addr, wall_t)
        handler(msg, Request(e, addr, msg.get_srcSystem(), msg.get_srcComponent()), sim_t, wall_t)

    def _on_heartbeat(self, msg: Any, req: Request, sim_t: float, wall_t: float) -> None:
        """Nothing to do: being heard (``_dispatch`` notes the peer) is what a client's heartbeat is for."""

    def _on_ftp(self, msg: Any, req: Request, sim_t: float, wall_t: float) -> None:
        """No MAVFTP here: a NAK at once, so a ground station falls back to the parameter protocol."""
        if msg.target_system in (0, self.sysid):
            self.reply(req, replies.ftp_nak(req.endpoint.enc, bytes(msg.payload), req.sysid, req.compid), sim_t)

    def _on_timesync(self, msg: Any, req: Request, sim_t: float, wall_t: float) -> None:
        if msg.tc1 == 0:
            self.reply(req, replies.timesync_reply(req.endpoint.enc, msg.ts1, round(sim_t * 1e9)), sim_t)

    def _on_ping(self, msg: Any, req: Request, sim_t: float, wall_t: float) -> None:
        if msg.target_system == 0 and msg.target_component == 0:
            self.reply(req, replies.ping_reply(req.endpoint.enc, msg.time_usec, msg.seq, req.sysid, req.compid), sim_t)

    def _on_setup_signing(self, msg: Any, req: Request, sim_t: float, wall_t: float) -> None:
        if msg.target_system not in (0, self.sysid):
            return
        if not (getattr(msg, "_signed", False) or req.endpoint.link.name in self.trusted_links):
            self.reject("Signing: SETUP_SIGNING refused (untrusted link)", sim_t, wall_t)
            return
        self.set_signing_key(bytes(msg.secret_key), self._unix_t)
        self.autopilot.announce(R.MAV_SEVERITY_NOTICE, "Signing on" if self.signing else "Signing off", wall_t)
