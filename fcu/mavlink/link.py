"""UDP links like PX4 SITL's, with an injected transport delay, jitter and loss in both directions.

:class:`DatagramDelay` is the pure part: a bounded queue that releases each datagram ``delay +
U(0, jitter)`` **simulated** seconds after it was pushed (so 20 ms is 20 ms of simulated time at any
speed factor), or drops it with probability ``loss``.  With jitter, datagrams may overtake each other,
as they may on a real network.

:class:`UdpLink` owns one non-blocking socket.  It sends first, to its configured remote (PX4 SITL
streams to 127.0.0.1:14550 before hearing from anyone), and also to every *peer*: an address the daemon
reports through :meth:`UdpLink.note_peer` after a datagram from it parsed into at least one valid
MAVLink message (so a sender of garbage, or of spoofed source addresses, earns no telemetry).  Peers
count wall-clock time: one not heard for ``peer_timeout_s`` stops getting telemetry.  The peer set is
bounded: while ``max_peers`` live peers exist a newcomer is refused (counted in ``peers_refused``), so
strangers can neither displace the configured remote nor evict a client that is still talking.

Input is bounded too: a link takes at most ``max_datagrams_per_step`` datagrams per plant step into its
delay line (credit left unused is kept for ``CREDIT_STEPS`` steps, so a burst after a quiet spell
passes); beyond that it reads and drops them, counted in ``dropped_budget``, so that a flood costs
the loop a bounded time instead of slowing it, and the socket does not stay readable.
"""

from __future__ import annotations

import abc
import errno
import heapq
import itertools
import math
import random
import socket
from typing import Any

Address = tuple[str, int]

_EPS_S = 1e-9
CREDIT_STEPS = 50  # unused input credit kept, in steps' worth: a burst after a quiet spell passes
DRAIN_PER_RECEIVE = 4096  # datagrams over budget read and dropped per call; the rest waits for the next


class LinkError(Exception):
    """A link cannot be set up; ``str(err)`` is one line, e.g. 'gcs link: UDP port 18570 already in use'."""


class DatagramDelay:
    """Delay line for datagrams on simulated time; bounded, seeded, pure."""

    def __init__(self, delay_s: float, jitter_s: float = 0.0, loss: float = 0.0, seed: Any = 0,
                 capacity: int = 20000) -> None:
        self.delay_s = delay_s
        self.jitter_s = jitter_s
        self.loss = loss
        self.capacity = capacity
        self.dropped_loss = 0
        self.dropped_overflow = 0
        self._rng = random.Random(seed)
        self._heap: list[tuple[float, int, bytes, Address]] = []
        self._order = itertools.count()  # ties keep push order

    def __len__(self) -> int:
        return len(self._heap)

    def push(self, now: float, payload: bytes, addr: Address) -> bool:
        """Queue ``payload`` for ``addr`` at simulated time ``now``; False if it was lost or the queue is full."""
        if self.loss > 0.0 and self._rng.random() < self.loss:
            self.dropped_loss += 1
            return False
        if len(self._heap) >= self.capacity:
            self.dropped_overflow += 1
            return False
        release = now + self.delay_s
        if self.jitter_s > 0.0:
            release += self._rng.uniform(0.0, self.jitter_s)
        heapq.heappush(self._heap, (release, next(self._order), payload, addr))
        return True

    def push_all(self, now: float, payloads: list[bytes], addr: Address) -> None:
        """:meth:`push` each of ``payloads`` for ``addr``, on a line without loss or jitter."""
        if len(self._heap) + len(payloads) > self.capacity:
            for payload in payloads:
                self.push(now, payload, addr)
            return
        release = now + self.delay_s
        heap, order = self._heap, self._order
        for payload in payloads:
            heapq.heappush(heap, (release, next(order), payload, addr))

    def next_release(self) -> float:
        """When the earliest queued datagram is due (inf: none is queued)."""
        return self._heap[0][0] - _EPS_S if self._heap else math.inf

    def pop_due(self, now: float) -> list[tuple[bytes, Address]]:
        """The datagrams whose release time has come, in release order."""
        heap = self._heap
        out = []
        while heap and heap[0][0] <= now + _EPS_S:
            _, _, payload, addr = heapq.heappop(heap)
            out.append((payload, addr))
        return out


class DelayedLink(abc.ABC):
    """What every link shares: the transport delay both ways, the counters, their telemetry."""

    def __init__(self, name: str, delay_s: float, jitter_s: float, loss: float, seed: int,
                 queue_capacity: int) -> None:
        self.name = name
        self.rx_packets = self.rx_bytes = self.rx_rejected = self.recv_errors = 0
        self.tx_packets = self.tx_bytes = self.send_errors = 0
        self.peers_refused = 0
        self.dropped_budget = 0
        self.last_send_error = ""
        # A step's streams go in datagrams of up to this many bytes, joined on message boundaries as
        # ArduPilot SITL's packetise sends them (0: one message per datagram).
        self.datagram_bytes = 0
        # Seeded per link and direction (str seeds are hashed deterministically by random.Random).
        self._in = DatagramDelay(delay_s, jitter_s, loss, f"{seed}/{name}/in", queue_capacity)
        self._out = DatagramDelay(delay_s, jitter_s, loss, f"{seed}/{name}/out", queue_capacity)

    @property
    def delay_s(self) -> float:
        return self._in.delay_s

    def set_delay(self, delay_s: float, jitter_s: float | None = None, loss: float | None = None) -> None:
        """New transport delay (and optionally jitter, loss) for datagrams queued from now on, both directions."""
        for line in (self._in, self._out):
            line.delay_s = delay_s
            if jitter_s is not None:
                line.jitter_s = jitter_s
            if loss is not None:
                line.loss = loss

    @property
    def dropped_loss(self) -> int:
        return self._in.dropped_loss + self._out.dropped_loss

    @property
    def dropped_overflow(self) -> int:
        return self._in.dropped_overflow + self._out.dropped_overflow

    def next_in(self) -> float:
        """When a received datagram's transport delay next elapses (inf: none is queued)."""
        return self._in.next_release()

    def next_out(self) -> float:
        """When the link next has something to send (inf: nothing queued)."""
        return self._out.next_release()

    @abc.abstractmethod
    def destinations(self, wall_now: float) -> list[Address]:
        """Where telemetry goes now."""

    def send_all(self, frames: list[bytes], sim_now: float, wall_now: float) -> None:
        """Queue ``frames`` (a step's streams) for every destination, in datagrams of up to
        ``datagram_bytes`` (0: one frame each); loss and jitter act on each datagram."""
        destinations = self.destinations(wall_now)
        if not frames or not destinations:
            return
        frames = _joined(frames, self.datagram_bytes)
        line = self._out
        if line.loss > 0.0 or line.jitter_s > 0.0:  # each frame its own draws, in the order sends make them
            for data in frames:
                for addr in destinations:
                    line.push(sim_now, data, addr)
            return
        for addr in destinations:
            line.push_all(sim_now, frames, addr)

    @abc.abstractmethod
    def peer_count(self) -> int:
        """How many clients the link currently sends telemetry to besides its configured remote."""

    def counters(self) -> dict[str, float | int | str]:
        return {
            "rx_packets": self.rx_packets,
            "rx_bytes": self.rx_bytes,
            "rx_rejected": self.rx_rejected,
            "recv_errors": self.recv_errors,
            "tx_packets": self.tx_packets,
            "tx_bytes": self.tx_bytes,
            "send_errors": self.send_errors,
            "dropped_loss": self.dropped_loss,
            "dropped_overflow": self.dropped_overflow,
            "dropped_budget": self.dropped_budget,
            "queued_in": len(self._in),
            "queued_out": len(self._out),
            "peers": self.peer_count(),
            "peers_refused": self.peers_refused,
            "delay_s": self.delay_s,
            "jitter_s": self._in.jitter_s,
            "loss": self._in.loss,
        }


class UdpLink(DelayedLink):
    """One MAVLink UDP link (GCS or API).  Times: ``sim_now`` simulated s (delays), ``wall_now`` wall s (peers)."""

    def __init__(
        self,
        name: str,
        bind_host: str,
        local_port: int,
        remote: Address | None,
        delay_s: float = 0.0,
        jitter_s: float = 0.0,
        loss: float = 0.0,
        seed: int = 0,
        peer_timeout_s: float = 5.0,
        max_peers: int = 8,
        max_datagrams_per_step: int = 8,
        step_s: float = 1e-3,
        queue_capacity: int = 20000,
        receive_buffer_bytes: int = 1 << 20,
        datagram_bytes: int = 0,
    ) -> None:
        super().__init__(name, delay_s, jitter_s, loss, seed, queue_capacity)
        self.datagram_bytes = datagram_bytes
        self.peer_timeout_s = peer_timeout_s
        self.max_peers = max_peers
        self.max_datagrams_per_step = max_datagrams_per_step
        self.step_s = step_s
        self._credit = max_datagrams_per_step * CREDIT_STEPS
        self._credit_step = 0
        self._scratch = bytearray(65535)
        self._peers: dict[Address, float] = {}
        self.remote = _resolve(name, remote) if remote is not None else None
        self._sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            self._sock.setblocking(False)
            # The default (~200 KiB, ~200 small datagrams) overflows in 20 ms of a 10 kHz setpoint flood, so a
            # short stall of the loop would lose the commands in it; the kernel caps this at net.core.rmem_max.
            self._sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, receive_buffer_bytes)
            self._sock.bind((bind_host, local_port))
        except OSError as err:
            self._sock.close()
            if err.errno == errno.EADDRINUSE:
                raise LinkError(f"{name} link: UDP port {local_port} already in use") from None
            raise LinkError(f"{name} link: cannot bind UDP {bind_host}:{local_port} ({err.strerror})") from None

    # ------------------------------------------------------------------ socket
    @property
    def local_address(self) -> Address:
        return self._sock.getsockname()[:2]

    def fileno(self) -> int:
        return self._sock.fileno()

    def filenos(self) -> list[int]:
        """What the loop waits on (one socket; a TCP link has several)."""
        return [self._sock.fileno()]

    def close(self) -> None:
        self._sock.close()

    def receive(self, sim_now: float, wall_now: float) -> int:
        """Take what the step's input budget allows into the inbound delay, read and drop the rest (up
        to ``DRAIN_PER_RECEIVE``); the number taken."""
        step = int(sim_now / self.step_s + 0.5)
        if step > self._credit_step:
            budget = self.max_datagrams_per_step
            self._credit = min(self._credit + (step - self._credit_step) * budget, budget * CREDIT_STEPS)
            self._credit_step = step
        count = 0
        sock = self._sock
        while count < self._credit:
            try:
                data, addr = sock.recvfrom(65535)
            except BlockingIOError:
                break
            except OSError:  # e.g. ECONNREFUSED reported for an earlier send; nothing to read
                self.recv_errors += 1
                break
            count += 1
            self.rx_packets += 1
            self.rx_bytes += len(data)
            self._in.push(sim_now, data, addr[:2])
        self._credit -= count
        if self._credit == 0:
            self._drop_excess()
        return count

    def _drop_excess(self) -> None:
        sock, scratch = self._sock, self._scratch
        for _ in range(DRAIN_PER_RECEIVE):
            try:
                sock.recv_into(scratch)
            except BlockingIOError:
                return
            except OSError:
                self.recv_errors += 1
                return
            self.dropped_budget += 1

    def inbound(self, sim_now: float) -> list[tuple[bytes, Address]]:
        """Received datagrams whose transport delay has elapsed at ``sim_now``."""
        return self._in.pop_due(sim_now)

    # ------------------------------------------------------------------ peers
    def note_peer(self, addr: Address, wall_now: float) -> bool:
        """Record that a valid MAVLink message came from ``addr``; False if the peer set is full."""
        addr = addr[:2]
        if addr == self.remote:
            return True
        peers = self._peers
        if addr not in peers and len(peers) >= self.max_peers:
            self._prune(wall_now)
            if len(peers) >= self.max_peers:
                self.peers_refused += 1
                return False
        peers[addr] = wall_now
        return True

    def destinations(self, wall_now: float) -> list[Address]:
        """The configured remote, then every peer heard within ``peer_timeout_s`` wall seconds."""
        out = [self.remote] if self.remote is not None else []
        horizon = wall_now - self.peer_timeout_s
        out.extend(addr for addr, heard in self._peers.items() if heard >= horizon)
        return out

    def _prune(self, wall_now: float) -> None:
        horizon = wall_now - self.peer_timeout_s
        for addr in [a for a, heard in self._peers.items() if heard < horizon]:
            del self._peers[addr]

    # ------------------------------------------------------------------ sending
    def send(self, data: bytes, sim_now: float, wall_now: float) -> None:
        """Queue ``data`` for every destination (telemetry, broadcasts)."""
        for addr in self.destinations(wall_now):
            self._out.push(sim_now, data, addr)

    def send_to(self, data: bytes, addr: Address, sim_now: float) -> None:
        """Queue ``data`` for one address (a reply, an ACK)."""
        self._out.push(sim_now, data, addr[:2])

    def flush(self, sim_now: float) -> int:
        """Send what is due at ``sim_now``; errors are counted, never raised.  The number sent."""
        sent = 0
        sock = self._sock
        for data, addr in self._out.pop_due(sim_now):
            try:
                sock.sendto(data, addr)
            except OSError as err:  # EAGAIN with a full buffer, ECONNREFUSED when nobody listens, ...
                self.send_errors += 1
                self.last_send_error = f"{addr[0]}:{addr[1]}: {err.strerror or err}"
                continue
            sent += 1
            self.tx_packets += 1
            self.tx_bytes += len(data)
        return sent

    def peer_count(self) -> int:
        return len(self._peers)


def _joined(frames: list[bytes], limit: int) -> list[bytes]:
    """``frames`` in order, successive ones joined into datagrams while they fit in ``limit`` bytes (a
    frame longer than that goes alone); ``limit`` 0 joins none."""
    if limit == 0 or len(frames) < 2:
        return frames
    out: list[bytes] = []
    run: list[bytes] = []
    size = 0
    for frame in frames:
        if run and size + len(frame) > limit:
            out.append(b"".join(run))
            run, size = [], 0
        run.append(frame)
        size += len(frame)
    out.append(b"".join(run))
    return out


def _resolve(name: str, remote: Address) -> Address:
    host, port = remote
    try:
        return socket.gethostbyname(host), int(port)
    except (OSError, UnicodeError) as err:
        raise LinkError(f"{name} link: cannot resolve remote host {host!r} ({err})") from None
