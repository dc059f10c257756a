"""What a step of ``fcu run``'s loop costs when datagrams arrive: CPU µs per step, in process, by kind.

    .venv/bin/python bench/bench_step_traffic.py [--per-step 1 4] [--steps 3000] [--rounds 3]

The daemon's own loop body (:meth:`fcu.app.run.Daemon.read` and :meth:`~fcu.app.run.Daemon.step`, zenoh
off) runs here unpaced, one vehicle holding in OFFBOARD at 2 m, while four flood clients
(``tests/support/hostile.py``) put ``--per-step`` datagrams into its two links before each step: valid
setpoints (the hover point), COMMAND_LONGs (each acknowledged) or garbage (``bench_datagram``'s seeded
random bytes).  The transport delay (20 ms) holds each for 20 steps, so every step reads, and handles,
``--per-step`` datagrams.

Printed per kind: the loop's CPU per step (``time.process_time``: this process's CPU, so another job on the
machine slows the figure only through the caches, not by taking turns), the best of ``--rounds`` runs of
``--steps`` steps, and the cost of one datagram above the idle step.  Only the loop's read and step are
timed, not the clients' sends.  ``bench_datagram`` measures the same from outside, paced at 1x; this one needs no quiet
core, and each step costs what the loop's step costs.
"""

from __future__ import annotations

import argparse
import os
import socket
import sys
import time
from collections.abc import Callable, Sequence
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # tests.support

from bench_datagram import garbage

from fcu.app.run import Daemon, build_parser, resolve_config
from fcu.autopilot.mode_types import Mode
from tests.support.hostile import FLOOD_CLIENTS, FloodClient

KINDS = ("idle", "setpoint", "command", "garbage")


class Bench:
    """``fcu run``'s daemon in this process, its loop stepped by hand, and the clients that feed it."""

    def __init__(self) -> None:
        self.sinks = [socket.socket(socket.AF_INET, socket.SOCK_DGRAM) for _ in range(2)]
        for sink in self.sinks:  # the links' configured remotes: bound, so that no send is refused
            sink.bind(("127.0.0.1", 0))
            sink.setblocking(False)
        gcs, api = (f"127.0.0.1:{sink.getsockname()[1]}" for sink in self.sinks)
        args = build_parser().parse_args(["--no-zenoh", "--gcs-local-port", "0", "--api-local-port", "0",
                                          "--gcs-udp", gcs, "--api-udp", api])
        self.daemon = Daemon(resolve_config(args), 0)
        ports = [e.link.local_address[1] for e in self.daemon.vehicles[0].server.endpoints]
        self.clients = [FloodClient(200 + i, ports[i % 2]) for i in range(FLOOD_CLIENTS)]
        self.junk = garbage(4096)
        self.sent = 0

    def steps(self, count: int, send: Callable[[int], None] | None, per_step: int) -> float:
        """CPU seconds of ``count`` steps, ``per_step`` datagrams sent before each."""
        d = self.daemon
        cpu = 0.0
        for _ in range(count):
            if send is not None:
                for _ in range(per_step):
                    send(self.sent)
                    self.sent += 1
            start = time.process_time()
            d.read()
            d.step(time.monotonic(), None)
            cpu += time.process_time() - start
            if d.fleet.core.steps % 50 == 0:
                self.drain()
        return cpu

    def drain(self) -> None:
        for client in self.clients:
            client.drain()
        for sink in self.sinks:
            try:
                while sink.recv(65535):
                    pass
            except BlockingIOError:
                pass

    def sender(self, kind: str) -> Callable[[int], None] | None:
        clients = self.clients
        if kind == "setpoint":
            return lambda i: clients[i % FLOOD_CLIENTS].send_setpoint()
        if kind == "command":
            return lambda i: clients[i % FLOOD_CLIENTS].send_command()
        if kind == "garbage":
            def send(i: int) -> None:
                c = clients[i % FLOOD_CLIENTS]
                c.sock.sendto(self.junk[i % len(self.junk)], c.dest)
            return send
        return None

    def take_off(self) -> None:
        """Setpoints for 1 s, then arm and OFFBOARD (the flood client's first two commands), then 6 s
        of setpoints to climb to the hover point."""
        hover = self.sender("setpoint")
        self.steps(1000, None, 0)
        for _ in range(1000 // 20):
            self.steps(20, hover, 1)
        for c in self.clients[:1]:
            c.send_command()
            c.send_command()
        for _ in range(6000 // 20):
            self.steps(20, hover, 1)
        ap = self.daemon.autopilot
        if ap.mode != Mode.OFFBOARD or not ap.modes.armed:
            raise RuntimeError(f"the vehicle did not take off: {ap.mode}, armed {ap.modes.armed}")

    def close(self) -> None:
        for c in self.clients:
            c.close()
        for sink in self.sinks:
            sink.close()
        self.daemon.close()


def main(argv: Sequence[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="bench_step_traffic", description=__doc__.split("\n\n")[0])
    p.add_argument("--per-step", type=int, nargs="+", default=[1, 4], help="datagrams per step (default 1 4)")
    p.add_argument("--steps", type=int, default=3000, help="steps per run (default 3000)")
    p.add_argument("--rounds", type=int, default=3, help="runs per kind and rate; the best is printed (default 3)")
    args = p.parse_args(argv)
    print(f"load average before: {' '.join(f'{x:.2f}' for x in os.getloadavg())}", flush=True)
    bench = Bench()
    try:
        bench.take_off()
        results: dict[tuple[str, int], float] = {}
        for _ in range(args.rounds):  # the kinds interleaved, so that a busy spell spreads over all of them
            for per_step in args.per_step:
                for kind in KINDS:
                    cpu = bench.steps(args.steps, bench.sender(kind), per_step) / args.steps
                    key = (kind, per_step)
                    results[key] = min(results.get(key, cpu), cpu)
                    bench.steps(50, None, 0)  # what is still in the delay lines
        acks = sum(c.acks for c in bench.clients)
    finally:
        bench.close()
    print(f"{'kind':<9} {'per step':>8} {'µs/step':>8} {'µs/datagram above idle':>23}")
    for per_step in args.per_step:
        idle = results[("idle", per_step)]
        for kind in KINDS:
            cost = results[(kind, per_step)]
            extra = "" if kind == "idle" else f"{(cost - idle) / per_step * 1e6:.1f}"
            print(f"{kind:<9} {per_step:>8} {cost * 1e6:>8.1f} {extra:>23}")
    print(f"COMMAND_ACKs received: {acks}; load average after: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
