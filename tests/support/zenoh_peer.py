"""A zenoh peer of the test's own (peer mode, multicast scouting off, loopback endpoints only), configured
here rather than by the code under test, and a tap that keeps every sample of one vehicle's keys."""

from __future__ import annotations

import json
import math
import threading
import time
from collections import defaultdict, deque
from collections.abc import Callable
from typing import Any, NamedTuple

import zenoh

from tests.support.mavclient import FCU_SYSID, MavClient


def peer_config(*, connect: tuple[str, ...] = (), listen: tuple[str, ...] = ()) -> zenoh.Config:
    conf = zenoh.Config()
    conf.insert_json5("mode", json.dumps("peer"))
    conf.insert_json5("connect/endpoints", json.dumps(list(connect)))
    conf.insert_json5("listen/endpoints", json.dumps(list(listen)))
    conf.insert_json5("scouting/multicast/enabled", "false")
    return conf


class Sample(NamedTuple):
    wall: float  # monotonic receive time
    encoding: str
    doc: dict[str, Any]


class ZenohTap:
    """A peer session subscribed to ``fcu/<sysid>/**`` keeping every sample by key (``state``, ...).

    The zenoh callback only appends the raw bytes (callbacks must not block); JSON is parsed in the test's
    thread by :meth:`drain`.  Waits pump a MAVLink client so its setpoint stream and heartbeat go on."""

    def __init__(self, connect: tuple[str, ...] = (), listen: tuple[str, ...] = (),
                 diagnose: Callable[[], str] = lambda: "", *, sysid: int = FCU_SYSID) -> None:
        self.session = zenoh.open(peer_config(connect=connect, listen=listen))
        self.diagnose = diagnose
        self._raw: deque[tuple[float, str, str, bytes]] = deque()
        self._arrived = threading.Event()  # set by the callback: a wait wakes when a sample comes
        self.samples: dict[str, list[Sample]] = defaultdict(list)
        self._prefix = f"fcu/{sysid}/"
        self._subscriber = self.session.declare_subscriber(f"{self._prefix}**", self._on_sample)

    def _on_sample(self, sample: zenoh.Sample) -> None:
        self._raw.append((time.monotonic(), str(sample.key_expr), str(sample.encoding), sample.payload.to_bytes()))
        self._arrived.set()

    def drain(self, pump: MavClient | None = None) -> dict[str, list[Sample]]:
        """Parse what arrived; ``pump``'s setpoint stream and heartbeat go on every 200 samples meanwhile
        (parsing seconds of a 1 kHz key takes long enough for the FCU to call its offboard link lost)."""
        parsed = 0
        while self._raw:
            wall, key, encoding, payload = self._raw.popleft()
            self.samples[key.removeprefix(self._prefix)].append(Sample(wall, encoding, json.loads(payload)))
            parsed += 1
            if pump is not None and parsed % 200 == 0:
                pump.pump()
        return self.samples

    def forget(self) -> None:
        """Drop every sample received so far: what follows starts afresh."""
        self.drain()
        self.samples.clear()

    def latest_t(self, key: str = "state", pump: MavClient | None = None) -> float:
        self.drain(pump)
        return self.samples[key][-1].doc["t"] if self.samples[key] else -math.inf

    def wait(self, condition: Callable[[ZenohTap], bool], *, timeout: float, what: str,
             pump: MavClient | None = None) -> None:
        deadline = time.monotonic() + timeout
        while True:
            self._arrived.clear()
            self.drain(pump)
            if condition(self):
                return
            if time.monotonic() > deadline:
                counts = {k: len(v) for k, v in self.samples.items()}
                raise AssertionError(f"zenoh: no {what} within {timeout} s; samples so far {counts}\n{self.diagnose()}")
            if pump is not None:
                for _ in pump.messages(0.02):
                    pass
            else:
                self._arrived.wait(min(0.1, max(0.0, deadline - time.monotonic())))

    def wait_sim(self, sim_seconds: float, *, pump: MavClient | None, key: str = "state",
                 timeout: float = 20.0) -> None:
        """Let ``sim_seconds`` pass on the clock of ``key``'s samples (from its first sample if none yet)."""
        self.wait(lambda tap: tap.samples[key], timeout=5.0, what=f"{key} sample", pump=pump)
        target = self.latest_t(key) + sim_seconds
        self.wait(lambda tap: tap.latest_t(key) >= target, timeout=timeout,
                  what=f"{key} sample at t >= {target:.3f} s", pump=pump)

    def close(self) -> None:
        self._subscriber.undeclare()
        self.session.close()

