"""A fleet's MAVLink streams in one compiled call per step: the schedule of every link as arrays, and the
frames of every due message packed from the core's arrays, CRCs and datagrams included.

At PX4's default rates a vehicle streams about 610 messages a second over its two links; built by
Python from its snapshot, each cost several microseconds of field building, packing and dispatch,
and the fleet's loop visited every vehicle at the rate of its fastest stream.  Here one kernel call
per step finds the due (link, message) pairs of the whole fleet (:class:`~fcu.mavlink.streams.StreamTable`,
which the links' :class:`~fcu.mavlink.streams.StreamScheduler` s are views of), packs the messages of
:mod:`fcu.mavlink.fleet_messages` into one byte buffer with each link's sequence numbers, and joins
each link's frames into datagrams of up to ``datagram_bytes`` as the link would; Python then only hands
each datagram to its link (its transport delay, its destinations, ``sendto``).  A link's due messages
go back to the vehicle's Python builders (:meth:`MavlinkServer.publish`) in a step in which one of them
is not compiled (HEARTBEAT, SYS_STATUS, ...: 0.5-5 Hz) or while the link signs.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import NamedTuple

import numba
import numpy as np

from fcu.autopilot.fleet import Fleet
from fcu.autopilot.snapshot import rotor_thrust_scale
from fcu.config import Config
from fcu.core.compiling import KernelSet, cache_key, ensure_compiled, register
from fcu.mavlink import fleet_messages as fm
from fcu.mavlink.outbound import _int
from fcu.mavlink.server import MavlinkServer
from fcu.mavlink.streams import StreamTable, row_due
from fcu.mavlink.wire_kernel import HEADER_BYTES, finish

_EPS_S = 1e-9


class Schedule(NamedTuple):
    """The table's arrays (see :class:`StreamTable`) and, per row (link), its vehicle, sysid, compid,
    whether it signs, and its datagram size (0: a frame per datagram); int64 but the float schedule."""

    interval: np.ndarray
    t0: np.ndarray
    k: np.ndarray
    next_s: np.ndarray
    earliest: np.ndarray
    seq: np.ndarray
    signed: np.ndarray
    vehicle: np.ndarray
    sysid: np.ndarray
    compid: np.ndarray
    datagram_bytes: np.ndarray


class Work(NamedTuple):
    """Per vehicle its home (lat, lon, alt) and rotor thrust scale; per column its compiled message
    code (-1: built by Python); the output buffer, the datagrams (row, start, end) and the Python-built
    (row, column) pairs of a step; a column scratch."""

    home: np.ndarray
    thrust_max: np.ndarray
    compiled: np.ndarray
    buf: np.ndarray
    datagrams: np.ndarray
    python: np.ndarray
    due: np.ndarray


class Kernels(NamedTuple):
    step: Callable


def _make_kernels() -> Kernels:
    sources = None  # set below, before the first compile

    def telemetry_step(s, v, a, w, t, unix_us):  # noqa: ANN001, ANN202
        """Every link's due streams at simulated time ``t``: (datagrams written, Python pairs listed)."""
        sources  # noqa: B018 - the closure variable that keys the compile cache
        datagrams = pairs = pos = 0
        earliest = math.inf
        for r in range(s.interval.shape[0]):
            n = row_due(s.interval, s.t0, s.k, s.next_s, r, t, w.due)
            earliest = min(earliest, s.next_s[r])
            if n == 0:
                continue
            python = s.signed[r] != 0
            for j in range(n):
                python = python or w.compiled[w.due[j]] < 0
            if python:
                for j in range(n):
                    w.python[pairs, 0], w.python[pairs, 1] = r, w.due[j]
                    pairs += 1
                continue
            i, seq, limit = s.vehicle[r], s.seq[r], s.datagram_bytes[r]
            start = pos  # of the datagram being filled
            for j in range(n):
                code = w.compiled[w.due[j]]
                size = fm.pack_payload(code, w.buf, pos + HEADER_BYTES, v, a, i, t, unix_us, w.home[i],
                                       w.thrust_max[i])
                if size == 0:
                    continue
                end = finish(w.buf, pos, size, fm.MSGID[code], fm.CRC_EXTRA[code], seq, s.sysid[r], s.compid[r])
                seq = (seq + 1) & 0xFF
                # as the link joins a step's frames: one that does not fit closes the datagram before it
                if pos > start and (limit == 0 or end - start > limit):
                    w.datagrams[datagrams, 0], w.datagrams[datagrams, 1], w.datagrams[datagrams, 2] = r, start, pos
                    datagrams += 1
                    start = pos
                pos = end
            if pos > start:
                w.datagrams[datagrams, 0], w.datagrams[datagrams, 1], w.datagrams[datagrams, 2] = r, start, pos
                datagrams += 1
            s.seq[r] = seq
        s.earliest[0] = earliest
        return datagrams, pairs

    sources = cache_key(telemetry_step)
    return Kernels(telemetry_step)


def _example() -> tuple[Schedule, Work]:
    table = StreamTable(1, ("ATTITUDE",))
    ints = np.zeros(1, dtype=np.int64)
    schedule = Schedule(table.interval, table.t0, table.k, table.next_s, table.earliest, table.seq, ints, ints, ints,
                        ints, ints)
    work = Work(np.zeros((1, 3)), np.zeros(1), ints, np.zeros(1, dtype=np.uint8), np.zeros((1, 3), dtype=np.int64),
                np.zeros((1, 2), dtype=np.int64), ints)
    return schedule, work


def _signatures() -> Kernels:
    from fcu.autopilot.fleet_kernel import autopilot_arrays
    from fcu.core.kernel import example_vehicles

    schedule, work = _example()
    return Kernels((numba.typeof(schedule), numba.typeof(example_vehicles()), numba.typeof(autopilot_arrays(1)),
                    numba.typeof(work), numba.float64, numba.int64))


TELEMETRY = register(KernelSet("telemetry", _make_kernels(), _signatures))


def telemetry_arrays(table: StreamTable, rows: Sequence[tuple[int, int, int, int]],
                     configs: Sequence[Config]) -> tuple[Schedule, Work]:
    """The kernel's arrays for ``table`` whose row r is a link of vehicle ``rows[r][0]`` (with its sysid,
    compid, datagram size); vehicle i configured by ``configs[i]``."""
    n, columns = len(rows), len(table.columns)
    if n != table.interval.shape[0]:
        raise ValueError(f"the stream table has {table.interval.shape[0]} rows for {n} links")
    vehicle, sysid, compid, datagram_bytes = (np.array(column, dtype=np.int64) for column in zip(*rows))
    schedule = Schedule(table.interval, table.t0, table.k, table.next_s, table.earliest, table.seq, table.signed,
                        vehicle, sysid, compid, datagram_bytes)
    code = {name: c for c, name in enumerate(fm.COMPILED)}
    compiled = np.array([code.get(name, -1) for name in table.columns], dtype=np.int64)
    home = np.array([(c.home.lat_deg, c.home.lon_deg, c.home.alt_m) for c in configs])
    thrust_max = np.array([rotor_thrust_scale(c.vehicle) for c in configs])
    frames = n * len(fm.COMPILED)
    work = Work(home, thrust_max, compiled, np.zeros(frames * fm.MAX_FRAME, dtype=np.uint8),
                np.zeros((frames, 3), dtype=np.int64), np.zeros((n * columns, 2), dtype=np.int64),
                np.zeros(columns, dtype=np.int64))
    return schedule, work


def pack_streams(schedule: Schedule, work: Work, fleet: Fleet, unix_t: float) -> tuple[int, int]:
    """One kernel call after a step of ``fleet``: (datagrams in ``work.datagrams``, pairs in ``work.python``)."""
    return TELEMETRY.kernels.step(schedule, fleet.core.vehicles, fleet.arrays, work, fleet.t,
                                  _int(unix_t * 1e6, 0, 1 << 63, 0))


class FleetTelemetry:
    """The streams of every link of ``servers`` (vehicle i's server is ``servers[i]``, configured by
    ``configs[i]``), whose schedulers are rows of ``table`` in the servers' order."""

    def __init__(self, table: StreamTable, servers: Sequence[MavlinkServer], fleet: Fleet,
                 configs: Sequence[Config]) -> None:
        ensure_compiled(TELEMETRY)
        self.fleet = fleet
        self.links = [(i, e.link) for i, server in enumerate(servers) for e in server.endpoints]
        self.columns = table.columns
        self.schedule, self.work = telemetry_arrays(
            table, [(i, servers[i].sysid, servers[i].compid, link.datagram_bytes) for i, link in self.links], configs)
        self.endpoint_index = [j for server in servers for j in range(len(server.endpoints))]
        self.rows_of: list[list[int]] = [[] for _ in servers]
        for r, (i, _) in enumerate(self.links):
            self.rows_of[i].append(r)
        self.out_due = np.full(len(self.links), math.inf)  # when each link next has a datagram to send
        self._earliest_out = math.inf  # of those: before it, a step's flush looks at no array
        # Until numba has compiled the kernel (the first run after an install), it runs interpreted and only
        # schedules: every due message goes to its builder, as cheap as before, not to the interpreted packer.
        self._scheduling_only = self.work._replace(compiled=np.full(len(table.columns), -1, dtype=np.int64))

    def configured(self, i: int, cfg: Config) -> None:
        """Vehicle i's configuration changed: its rotors' thrust scale may have."""
        self.work.thrust_max[i] = rotor_thrust_scale(cfg.vehicle)

    def step(self, wall_t: float, unix_t: float) -> dict[int, dict[int, list[str]]]:
        """After a fleet step: the compiled streams handed to their links; the rest, by vehicle and
        endpoint, for the vehicles' builders (the vehicles to visit now)."""
        t = self.fleet.t
        if t + _EPS_S < self.schedule.earliest[0]:
            return {}  # no row is due: the kernel would look at each and return
        w = self.work if TELEMETRY.ready else self._scheduling_only
        datagrams, pairs = pack_streams(self.schedule, w, self.fleet, unix_t)
        if datagrams:
            rows = w.datagrams[:datagrams].tolist()
            data = w.buf[:rows[-1][2]].tobytes()
            r0, out = rows[0][0], []
            for r, start, end in rows:
                if r != r0:
                    self._send(r0, out, t, wall_t)
                    r0, out = r, []
                out.append(data[start:end])
            self._send(r0, out, t, wall_t)
        due: dict[int, dict[int, list[str]]] = {}
        if pairs:
            columns, links, endpoint = self.columns, self.links, self.endpoint_index
            for r, m in w.python[:pairs].tolist():
                i = links[r][0]
                due.setdefault(i, {}).setdefault(endpoint[r], []).append(columns[m])
        return due

    def _send(self, r: int, datagrams: list[bytes], t: float, wall_t: float) -> None:
        link = self.links[r][1]
        link.send_all(datagrams, t, wall_t)
        self.out_due[r] = release = link.next_out()
        self._earliest_out = min(self._earliest_out, release)

    def visited(self, i: int) -> None:
        """Vehicle i's edges ran (they may have queued replies): when its links next send."""
        links, out_due = self.links, self.out_due
        for r in self.rows_of[i]:
            out_due[r] = release = links[r][1].next_out()
            self._earliest_out = min(self._earliest_out, release)

    def flush(self) -> None:
        """Send every link's datagrams whose transport delay has elapsed, without visiting the vehicles."""
        t = self.fleet.t
        if t + _EPS_S < self._earliest_out:
            return
        links, out_due = self.links, self.out_due
        for r in (out_due <= t + _EPS_S).nonzero()[0].tolist():
            link = links[r][1]
            link.flush(t)
            out_due[r] = link.next_out()
        self._earliest_out = float(out_due.min())
