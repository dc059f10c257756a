"""A TCP server link, as ArduCopter SITL's SERIAL0 (``tcp:5760``): several clients, never blocking.

The byte stream of each client is cut into chunks that end on a MAVLink frame boundary (from the
frame header's length), so the codec's per-datagram :class:`~fcu.mavlink.codec.Parser` sees whole
frames; the bytes of an unfinished frame wait for the next read.  Chunks then go through the same
:class:`~fcu.mavlink.link.DatagramDelay` as a UDP link, both ways, on simulated time.

Nothing here waits: the listening socket and every client socket are non-blocking; each
:meth:`receive` reads a bounded number of bytes per client; what a client does not read stays in its
own bounded send buffer (whole messages are dropped and counted once it is full, so a stalled client
costs memory up to ``send_buffer_bytes`` and never time).  A client that closes or fails is forgotten.
Clients are peers by being connected: telemetry goes to every one.
"""

from __future__ import annotations

import errno
import math
import socket

from fcu.mavlink.link import Address, DelayedLink, LinkError

_V1, _V2 = 0xFE, 0xFD
_SIGNED = 0x01
MAX_FRAME = 280  # MAVLink 2 signed, 255-byte payload


def complete_prefix(buf: bytes | bytearray) -> int:
    """How many leading bytes of ``buf`` are whole frames (and stray bytes between them): the rest is the
    start of a frame still arriving."""
    pos, end = 0, len(buf)
    while pos < end:
        marker = buf[pos]
        if marker == _V2:
            if end - pos < 3:
                return pos
            length = 12 + buf[pos + 1] + (13 if buf[pos + 2] & _SIGNED else 0)
        elif marker == _V1:
            if end - pos < 2:
                return pos
            length = 8 + buf[pos + 1]
        else:
            pos += 1
            continue
        if end - pos < length:
            return pos
        pos += length
    return pos


class _Client:
    __slots__ = ("sock", "addr", "rx", "tx")

    def __init__(self, sock: socket.socket, addr: Address) -> None:
        self.sock, self.addr = sock, addr
        self.rx = bytearray()
        self.tx = bytearray()


class TcpServerLink(DelayedLink):
    """One listening TCP port and its clients, with the interface of :class:`~fcu.mavlink.link.UdpLink`."""

    def __init__(self, name: str, bind_host: str, port: int, delay_s: float = 0.0, jitter_s: float = 0.0,
                 loss: float = 0.0, seed: int = 0, max_clients: int = 8, read_bytes: int = 65536,
                 send_buffer_bytes: int = 1 << 20, queue_capacity: int = 20000) -> None:
        super().__init__(name, delay_s, jitter_s, loss, seed, queue_capacity)
        self.remote: Address | None = None
        self.max_clients = max_clients
        self.read_bytes = read_bytes
        self.send_buffer_bytes = send_buffer_bytes
        self.dropped_backlog = 0
        self._clients: dict[Address, _Client] = {}
        self._sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        try:
            self._sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
            self._sock.setblocking(False)
            self._sock.bind((bind_host, port))
            self._sock.listen(max_clients)
        except OSError as err:
            self._sock.close()
            if err.errno == errno.EADDRINUSE:
                raise LinkError(f"{name} link: TCP port {port} already in use") from None
            raise LinkError(f"{name} link: cannot listen on TCP {bind_host}:{port} ({err.strerror})") from None

    # ------------------------------------------------------------------ sockets
    @property
    def local_address(self) -> Address:
        return self._sock.getsockname()[:2]

    @property
    def clients(self) -> list[Address]:
        return list(self._clients)

    def fileno(self) -> int:
        return self._sock.fileno()

    def filenos(self) -> list[int]:
        """The listening socket and every client: what the loop waits on."""
        return [self._sock.fileno()] + [c.sock.fileno() for c in self._clients.values()]

    def close(self) -> None:
        for client in self._clients.values():
            client.sock.close()
        self._clients.clear()
        self._sock.close()

    def receive(self, sim_now: float, wall_now: float) -> int:
        """Accept new clients and read what each sent into the inbound delay; the number of chunks queued."""
        self._accept()
        count = 0
        for client in list(self._clients.values()):
            try:
                data = client.sock.recv(self.read_bytes)
            except (BlockingIOError, InterruptedError):
                continue
            except OSError:
                self.recv_errors += 1
                self._drop(client)
                continue
            if not data:
                self._drop(client)
                continue
            self.rx_bytes += len(data)
            client.rx += data
            cut = complete_prefix(client.rx)
            if cut:
                self.rx_packets += 1
                count += 1
                self._in.push(sim_now, bytes(client.rx[:cut]), client.addr)
                del client.rx[:cut]
        return count

    def _accept(self) -> None:
        for _ in range(self.max_clients + 1):
            try:
                sock, addr = self._sock.accept()
            except (BlockingIOError, InterruptedError):
                return
            except OSError:
                self.recv_errors += 1
                return
            if len(self._clients) >= self.max_clients:
                self.peers_refused += 1
                sock.close()
                continue
            sock.setblocking(False)
            sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
            self._clients[addr[:2]] = _Client(sock, addr[:2])

    def _drop(self, client: _Client) -> None:
        client.sock.close()
        self._clients.pop(client.addr, None)

    def inbound(self, sim_now: float) -> list[tuple[bytes, Address]]:
        return self._in.pop_due(sim_now)

    def note_peer(self, addr: Address, wall_now: float) -> bool:
        return addr in self._clients

    def destinations(self, wall_now: float) -> list[Address]:
        return list(self._clients)

    # ------------------------------------------------------------------ sending
    def send(self, data: bytes, sim_now: float, wall_now: float) -> None:
        for addr in self._clients:
            self._out.push(sim_now, data, addr)

    def send_to(self, data: bytes, addr: Address, sim_now: float) -> None:
        self._out.push(sim_now, data, addr[:2])

    def flush(self, sim_now: float) -> int:
        """Move what is due into the clients' buffers and write what each socket takes now."""
        sent = 0
        for data, addr in self._out.pop_due(sim_now):
            client = self._clients.get(addr)
            if client is None:
                continue  # it left while the message was in flight
            if len(client.tx) + len(data) > self.send_buffer_bytes:
                self.dropped_backlog += 1
                continue
            client.tx += data
            sent += 1
            self.tx_packets += 1
        for client in list(self._clients.values()):
            if client.tx:
                self._write(client)
        return sent

    def _write(self, client: _Client) -> None:
        try:
            n = client.sock.send(client.tx)
        except (BlockingIOError, InterruptedError):
            return
        except OSError as err:
            self.send_errors += 1
            self.last_send_error = f"{client.addr[0]}:{client.addr[1]}: {err.strerror or err}"
            self._drop(client)
            return
        self.tx_bytes += n
        del client.tx[:n]

    def next_out(self) -> float:
        """As a UDP link's, and now while a client's socket has not taken all that is due to it."""
        if any(client.tx for client in self._clients.values()):
            return -math.inf
        return super().next_out()

    # ------------------------------------------------------------------ telemetry
    @property
    def dropped_overflow(self) -> int:
        return self._in.dropped_overflow + self._out.dropped_overflow + self.dropped_backlog

    def peer_count(self) -> int:
        return len(self._clients)
