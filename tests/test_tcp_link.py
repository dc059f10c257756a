"""The TCP server link: frame-boundary chunking, several clients, transport delay, no blocking."""

from __future__ import annotations

import select
import socket
import time

import pytest
from pymavlink.dialects.v20 import common as m

from fcu.mavlink.codec import Encoder, Parser
from fcu.mavlink.link import LinkError
from fcu.mavlink.tcp_link import MAX_FRAME, TcpServerLink, complete_prefix


def frame(seq: int = 0) -> bytes:
    return Encoder(255, 190).encode(m.MAVLink_heartbeat_message(6, 8, 0, seq, 4, 3))


def test_complete_prefix_cuts_at_frame_boundaries():
    one, two = frame(1), frame(2)
    assert complete_prefix(one + two) == len(one) + len(two)
    assert complete_prefix(one + two[:5]) == len(one)
    assert complete_prefix(b"\x00\x01" + one) == 2 + len(one)  # stray bytes go to the parser
    assert complete_prefix(two[:1]) == 0
    assert len(frame()) < MAX_FRAME


def pump(link: TcpServerLink, sim_t: float, until, timeout: float = 3.0):
    """Read the link whenever one of its sockets (the listener, a client) is readable, until ``until()``."""
    end = time.monotonic() + timeout
    while True:
        link.receive(sim_t, time.monotonic())
        got = until()
        if got:
            return got
        remaining = end - time.monotonic()
        if remaining <= 0:
            raise AssertionError("timed out")
        select.select(link.filenos(), [], [], remaining)


@pytest.mark.e2e
def test_two_clients_get_telemetry_replies_go_to_one_and_input_waits_for_the_delay():
    link = TcpServerLink("tcp", "127.0.0.1", 0, delay_s=0.02)
    port = link.local_address[1]
    a, b = socket.create_connection(("127.0.0.1", port)), socket.create_connection(("127.0.0.1", port))
    try:
        pump(link, 0.0, lambda: len(link.clients) == 2)
        hb = frame(7)
        a.sendall(hb[:4])  # a frame split across two writes arrives whole
        pump(link, 1.0, lambda: link.counters()["rx_bytes"] == 4)  # the first part read alone
        a.sendall(hb[4:])
        pump(link, 1.0, lambda: link.counters()["queued_in"] == 1)
        assert link.inbound(1.019) == []
        ((data, addr),) = link.inbound(1.02)
        (msg,) = Parser().feed(data)
        assert msg.get_type() == "HEARTBEAT" and msg.custom_mode == 7
        link.send(b"telemetry", 2.0, 0.0)
        link.send_to(b"reply", addr, 2.0)
        link.flush(2.0)
        assert link.counters()["queued_out"] == 3  # still in the delay line
        link.flush(2.02)
        a.settimeout(2.0)
        b.settimeout(2.0)
        assert _read(a, len(b"telemetryreply")) == b"telemetryreply"
        assert _read(b, len(b"telemetry")) == b"telemetry"
    finally:
        a.close()
        b.close()
        link.close()


@pytest.mark.e2e
def test_a_client_that_leaves_is_forgotten_and_the_limit_refuses_more():
    link = TcpServerLink("tcp", "127.0.0.1", 0, max_clients=1)
    port = link.local_address[1]
    a = socket.create_connection(("127.0.0.1", port))
    pump(link, 0.0, lambda: len(link.clients) == 1)
    b = socket.create_connection(("127.0.0.1", port))
    pump(link, 0.0, lambda: link.peers_refused == 1)
    a.close()
    pump(link, 0.0, lambda: not link.clients)
    b.close()
    link.close()


@pytest.mark.e2e
def test_a_client_that_never_reads_costs_a_bounded_buffer_and_no_time():
    link = TcpServerLink("tcp", "127.0.0.1", 0, send_buffer_bytes=64 * 1024)
    sock = socket.create_connection(("127.0.0.1", link.local_address[1]))
    try:
        pump(link, 0.0, lambda: link.clients)
        payload = b"x" * 1000
        for _ in range(5000):  # 5 MB to a client that reads nothing: a blocking write would hang here
            link.send(payload, 0.0, 0.0)
            link.flush(0.0)
        assert link.dropped_backlog > 0
        assert link.counters()["tx_packets"] * len(payload) <= 64 * 1024 + link.counters()["tx_bytes"]
    finally:
        sock.close()
        link.close()


@pytest.mark.e2e
def test_port_in_use_is_one_line():
    link = TcpServerLink("tcp", "127.0.0.1", 0)
    try:
        with pytest.raises(LinkError, match=r"^tcp link: TCP port \d+ already in use$"):
            TcpServerLink("tcp", "127.0.0.1", link.local_address[1])
    finally:
        link.close()


def _read(sock: socket.socket, n: int) -> bytes:
    out = b""
    while len(out) < n:
        chunk = sock.recv(n - len(out))
        if not chunk:
            break
        out += chunk
    return out
