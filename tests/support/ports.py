"""Free loopback ports, for daemons and clients that must not collide with each other or with anything else.

A port probed here is handed to a daemon that binds it a second or two later, once Python has started.  A
port in the kernel's ephemeral range could be given meanwhile to any socket bound to port 0 (a pymavlink
client, zenoh, MAVSDK, in this worker or another), so the ports come from below that range instead, from a
span that holds none of the PX4 and ArduPilot SITL defaults, and each pytest-xdist worker probes only its
own share of it: two workers never probe the same port.
"""

from __future__ import annotations

import os
import random
import socket
from pathlib import Path

_SPAN = (20000, 32768)  # above the SITL defaults (5760+, 14540+, 18570+), below Linux's ephemeral range
_EPHEMERAL = Path("/proc/sys/net/ipv4/ip_local_port_range")
_MIN_SHARE = 1000  # ports per worker: far more than a worker holds at once


def _span(workers: int) -> tuple[int, int]:
    """The ports to probe: ``_SPAN`` below the ephemeral range, or, where that range starts too low to
    leave ``_MIN_SHARE`` a worker there, the ports above it."""
    lo, hi = _SPAN
    if not _EPHEMERAL.exists():
        return lo, hi
    first, last = (int(v) for v in _EPHEMERAL.read_text().split())
    if min(hi, first) - lo >= _MIN_SHARE * workers:
        return lo, min(hi, first)
    if 65536 - (last + 1) >= _MIN_SHARE * workers:
        return last + 1, 65536
    raise RuntimeError(f"no {_MIN_SHARE} ports per test worker outside the ephemeral range {first}-{last} "
                       f"({_EPHEMERAL}): narrow it, or run fewer workers")


def _share() -> range:
    """This process's part of the span: worker k of n (``PYTEST_XDIST_WORKER`` gwk) gets the k-th n-th."""
    worker = os.environ.get("PYTEST_XDIST_WORKER", "gw0")[2:]
    k = int(worker) if worker.isdigit() else 0
    n = max(int(os.environ.get("PYTEST_XDIST_WORKER_COUNT", "1")), k + 1)
    lo, hi = _span(n)
    size = (hi - lo) // n
    return range(lo + k * size, lo + (k + 1) * size)


_PORTS = _share()
_RNG = random.Random(20261217 + _PORTS.start)  # seeded: a worker's ports follow the same sequence every run


def _bound(kind: int, host: str, port: int) -> socket.socket | None:
    s = socket.socket(socket.AF_INET, kind)
    try:
        s.bind((host, port))
    except OSError:
        s.close()
        return None
    return s


def free_ports(n: int, kind: int = socket.SOCK_DGRAM, host: str = "127.0.0.1", tries: int = 2000) -> list[int]:
    """``n`` distinct ports of socket type ``kind`` that were free a moment ago (held together while probing,
    so none repeats)."""
    held: list[socket.socket] = []
    try:
        for _ in range(tries):
            s = _bound(kind, host, _RNG.choice(_PORTS))
            if s is not None:
                held.append(s)
                if len(held) == n:
                    return [s.getsockname()[1] for s in held]
        raise RuntimeError(f"no {n} free ports in {tries} tries within {_PORTS.start}-{_PORTS.stop - 1}")
    finally:
        for s in held:
            s.close()


def free_udp_port(host: str = "127.0.0.1") -> int:
    return free_ports(1, socket.SOCK_DGRAM, host)[0]


def free_tcp_port(host: str = "127.0.0.1") -> int:
    return free_ports(1, socket.SOCK_STREAM, host)[0]


def free_port_block(n: int, kind: int = socket.SOCK_DGRAM, host: str = "127.0.0.1", tries: int = 2000) -> int:
    """The first of ``n`` consecutive ports of socket type ``kind`` that were free a moment ago (a fleet's
    vehicle i sends to the first + i)."""
    for _ in range(tries):
        base = _RNG.randrange(_PORTS.start, _PORTS.stop - n + 1)
        held: list[socket.socket] = []
        try:
            for port in range(base, base + n):
                s = _bound(kind, host, port)
                if s is None:
                    break
                held.append(s)
            else:
                return base
        finally:
            for s in held:
                s.close()
    raise RuntimeError(f"no {n} consecutive free ports in {tries} tries within {_PORTS.start}-{_PORTS.stop - 1}")
