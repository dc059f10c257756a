"""One MAVLink session with a PX4-style FCU, as ``gcs fly`` drives it.

:class:`Session` keeps the link's latest telemetry, checks commands against their COMMAND_ACK and
keeps an optional setpoint stream running through every wait.  :class:`SimClock` estimates the
FCU's simulated clock from the telemetry's time_boot_ms, so setpoints can be stamped and timed on
it at any speed factor.  The core frame is NWU (the paper frame); the wire is NED.  Timeouts here
are wall-clock seconds.
"""

from __future__ import annotations

import itertools
import logging
import time
from collections import deque
from collections.abc import Callable
from typing import Any

from fcu.core.frames import wrap_pi
from fcu.core.reference import Reference
from gcs_tools.recording import FlightRecorder, ZenohRecorder
from gcs_tools.tlog import TlogWriter

log = logging.getLogger(__name__)

Setpoint = tuple[float, float, float, float, float, float, float, float, float, float, float]


class FlightError(Exception):
    """A step of the flight failed; ``str()`` is one line naming the step."""


def setpoint_ned(ref: Reference) -> Setpoint:
    """A core-frame (NWU) reference as SET_POSITION_TARGET_LOCAL_NED's x..afz, yaw, yaw_rate (NED)."""
    return (ref.px, -ref.py, -ref.pz, ref.vx, -ref.vy, -ref.vz, ref.ax, -ref.ay, -ref.az,
            wrap_pi(-ref.yaw), -ref.yaw_rate)


class SimClock:
    """The FCU's simulated clock, estimated from telemetry stamps and their wall-clock arrival.

    The speed factor is fitted over the last ``window_s`` of wall time.  Arrival latency only ever
    delays a stamp, so the least-delayed of the last ``anchors`` stamps (the largest
    sim - speed·wall) anchors the clock; that removes most of the receive jitter.  The estimate runs
    at most about two stamp intervals past the newest stamp: when stamps stop or slow down, the FCU
    has most likely stalled (an overloaded machine), and running ahead would send it the future.  Stamps are
    taken when the FCU sends, so the estimate trails the FCU by the downlink delay; the setpoint
    lead makes up for it.  Pure: times are passed in.
    """

    def __init__(self, window_s: float = 4.0, anchors: int = 50) -> None:
        self._samples: deque[tuple[float, float]] = deque()
        self._window_s = window_s
        self._anchors = anchors
        self.speed = 1.0  # simulated s per wall s

    def observe(self, sim_s: float, wall_s: float) -> None:
        if self._samples and sim_s <= self._samples[-1][0]:
            return  # a stamp seen already (several messages per tick) or a reordered datagram
        self._samples.append((sim_s, wall_s))
        while len(self._samples) > 2 and wall_s - self._samples[0][1] > self._window_s:
            self._samples.popleft()
        sim0, wall0 = self._samples[0]
        if wall_s - wall0 > 0.2:
            self.speed = (sim_s - sim0) / (wall_s - wall0)

    def now(self, wall_s: float) -> float:
        samples = self._samples
        if not samples:
            return 0.0
        speed = self.speed
        sim_last, wall_last = samples[-1]
        interval = (wall_last - samples[0][1]) / (len(samples) - 1) if len(samples) > 1 else 0.05
        recent = itertools.islice(reversed(samples), self._anchors)
        anchored = speed * wall_s + max(sim - speed * wall for sim, wall in recent)
        ahead_s = min(wall_s - wall_last + interval, 2.0 * interval + 0.005)
        return min(anchored, sim_last + speed * ahead_s)



class Session:
    """One MAVLink link to the FCU: its latest telemetry, the simulated clock, commands checked
    against their COMMAND_ACK, and an optional setpoint stream kept running through every wait."""

    def __init__(self, conn: Any, mavutil: Any, recorder: FlightRecorder, tlog: TlogWriter) -> None:
        self.conn, self.mavutil, self.m = conn, mavutil, mavutil.mavlink
        self.recorder, self.tlog = recorder, tlog
        self.zenoh: ZenohRecorder | None = None
        self.clock = SimClock()
        self.target: tuple[int, int] | None = None
        self.heartbeat: Any = None
        self.position: Any = None
        self.statustexts: deque[str] = deque(maxlen=16)  # what the FCU said during the current step
        self.stream: Callable[[], tuple[Setpoint, int]] | None = None
        self._stream_period_s = 0.02
        self._next_stream_s = 0.0
        self._next_heartbeat_s = 0.0
        self._acks: dict[int, int] = {}
        self._timesync: dict[int, tuple[float, int, int] | None] = {}  # ts1 -> (round trip s, tc1 ns, arrival ns)

    @property
    def mode(self) -> str:
        hb = self.heartbeat
        return "NONE" if hb is None else self.mavutil.mode_string_v10(hb)

    @property
    def armed(self) -> bool:
        return bool(self.heartbeat and self.heartbeat.base_mode & self.m.MAV_MODE_FLAG_SAFETY_ARMED)

    def altitude_m(self) -> float:
        return -self.position.z if self.position is not None else 0.0

    def set_phase(self, name: str) -> None:
        """Start a step of the flight: it labels the recording and scopes what the FCU said."""
        self.recorder.phase = name
        self.statustexts.clear()

    def start_stream(self, make_setpoint: Callable[[], tuple[Setpoint, int]], rate_hz: float) -> None:
        self.stream, self._stream_period_s, self._next_stream_s = make_setpoint, 1.0 / rate_hz, 0.0

    def pump(self, timeout_s: float) -> None:
        """Wait up to ``timeout_s`` (less if a setpoint is due) for data, handle all of it, send what is due."""
        wait = timeout_s
        if self.stream is not None:
            wait = min(wait, max(0.0, self._next_stream_s - time.monotonic()))
        self.conn.select(wait)
        try:
            while (msg := self.conn.recv_msg()) is not None:
                self.handle(msg)
        except OSError as err:
            raise FlightError(f"link: {err}") from None
        self._tick()

    def pump_for(self, duration_s: float) -> None:
        end = time.monotonic() + duration_s
        while (left := end - time.monotonic()) > 0:
            self.pump(left)

    def wait_for(self, step: str, condition: Callable[[], bool], timeout_s: float) -> None:
        end = time.monotonic() + timeout_s
        while not (self.position is not None and self.heartbeat is not None and condition()):
            if time.monotonic() > end:
                raise FlightError(f"{step}: not done within {timeout_s:g} s (mode {self.mode}{self.fcu_said()})")
            self.pump(0.05)

    def command(self, step: str, name: str, *params: float) -> None:
        """COMMAND_LONG ``name`` (e.g. MAV_CMD_NAV_LAND), up to 3 tries; FlightError unless ACCEPTED."""
        cmd = getattr(self.m, name)
        p = (list(params) + [0.0] * 7)[:7]
        for attempt in range(3):
            self._acks.pop(cmd, None)
            self.conn.mav.command_long_send(self.target[0], self.target[1], cmd, attempt, *p)
            end = time.monotonic() + 1.0
            while time.monotonic() < end:
                self.pump(0.05)
                result = self._acks.pop(cmd, None)
                if result == self.m.MAV_RESULT_ACCEPTED:
                    return
                if result == self.m.MAV_RESULT_IN_PROGRESS:
                    end = time.monotonic() + 1.0
                elif result is not None:
                    names = self.m.enums["MAV_RESULT"]
                    label = names[result].name.removeprefix("MAV_RESULT_") if result in names else str(result)
                    raise FlightError(f"{step} rejected: {label}{self.fcu_said()}")
        raise FlightError(f"{step}: no COMMAND_ACK to {name} after 3 tries")

    def set_mode(self, name: str) -> None:
        """DO_SET_MODE to a mode by pymavlink's name (PX4: OFFBOARD, LOITER, ...; ArduCopter: GUIDED, LAND,
        ...), confirmed by HEARTBEAT."""
        hb = self.heartbeat
        if hb.autopilot == self.m.MAV_AUTOPILOT_PX4:
            base, main, sub = self.mavutil.px4_map[name]
        else:  # ArduPilot: the custom mode is the vehicle type's mode number
            base, sub = self.m.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 0
            main = self.mavutil.mode_mapping_byname(hb.type)[name]
        self.command(name, "MAV_CMD_DO_SET_MODE", base, main, sub)
        self.wait_for(name, lambda: self.mode == name, 3.0)

    def request_rate(self, message: str, rate_hz: float) -> None:
        msg_id = getattr(self.m, f"MAVLINK_MSG_ID_{message}")
        self.command(f"{message} at {rate_hz:g} Hz", "MAV_CMD_SET_MESSAGE_INTERVAL", msg_id, 1e6 / rate_hz)

    def measure_round_trip(self, probes: int = 10) -> float | None:
        """Link round trip in simulated s: the shortest of ``probes`` TIMESYNC exchanges (scheduling
        only ever adds to one) times the FCU's rate over the exchanges, from the FCU's clock in their
        replies (tc1, simulated ns): a busy machine changes that rate from one second to the next, so
        an older estimate would scale this round trip by another second's rate.  None if the FCU
        answers none."""
        replies = []  # (wall round trip s, tc1 simulated ns, arrival wall ns)
        for _ in range(probes):
            ts1 = time.monotonic_ns()
            self._timesync[ts1] = None
            self.conn.mav.timesync_send(0, ts1)
            end = time.monotonic() + 0.5
            while self._timesync[ts1] is None and time.monotonic() < end:
                self.pump(0.02)
            if self._timesync[ts1] is not None:
                replies.append(self._timesync[ts1])
        self._timesync.clear()
        if not replies:
            return None
        (_, sim0, wall0), (_, sim1, wall1) = replies[0], replies[-1]
        rate = (sim1 - sim0) / (wall1 - wall0) if wall1 > wall0 and sim1 > sim0 else self.clock.speed
        return min(rtt for rtt, _, _ in replies) * rate

    def fcu_said(self) -> str:
        """"; FCU: 'text'; 'text'" with the last three distinct STATUSTEXTs of this step, or ""."""
        texts = list(dict.fromkeys(self.statustexts))[-3:]
        return "; FCU: " + "; ".join(repr(t) for t in texts) if texts else ""

    def handle(self, msg: Any) -> None:
        """Take in one message from the link (only the FCU's own change the state)."""
        kind = msg.get_type()
        if kind == "BAD_DATA":
            return
        if self.target is None:
            if kind != "HEARTBEAT" or not self.conn.probably_vehicle_heartbeat(msg):
                return
            self.target = (msg.get_srcSystem(), msg.get_srcComponent())
        if msg.get_srcSystem() != self.target[0]:
            return
        stamp = getattr(msg, "time_boot_ms", None)
        if stamp is not None:
            self.clock.observe(stamp * 1e-3, time.monotonic())
        if kind == "HEARTBEAT" and msg.get_srcComponent() == self.target[1]:
            self.heartbeat = msg
        elif kind == "LOCAL_POSITION_NED":
            self.position = msg
        elif kind == "COMMAND_ACK":
            self._acks[msg.command] = msg.result
        elif kind == "STATUSTEXT":
            self.statustexts.append(msg.text)
            log.info("FCU: %s", msg.text)
        elif kind == "TIMESYNC" and msg.tc1 != 0 and self._timesync.get(msg.ts1, 0.0) is None:
            now_ns = time.monotonic_ns()
            self._timesync[msg.ts1] = ((now_ns - msg.ts1) * 1e-9, msg.tc1, now_ns)
        self.recorder.on_message(msg)

    def _tick(self) -> None:
        now = time.monotonic()
        if now >= self._next_heartbeat_s and self.target is not None:
            self._next_heartbeat_s = now + 1.0
            m = self.m
            self.conn.mav.heartbeat_send(m.MAV_TYPE_GCS, m.MAV_AUTOPILOT_INVALID, 0, 0, m.MAV_STATE_ACTIVE)
            self.recorder.flush()
            if self.zenoh is not None:
                self.zenoh.flush()
        if self.stream is not None and self.target is not None and now >= self._next_stream_s:
            self._next_stream_s += self._stream_period_s
            if self._next_stream_s <= now:
                self._next_stream_s = now + self._stream_period_s
            setpoint, mask = self.stream()
            stamp = int(self.clock.now(now) * 1e3) & 0xFFFFFFFF
            self.conn.mav.set_position_target_local_ned_send(
                stamp, self.target[0], self.target[1], self.m.MAV_FRAME_LOCAL_NED, mask, *setpoint)
        if self.zenoh is not None:
            self.zenoh.drain()
        self.tlog.flush_if_due(time.time())

    def close(self) -> None:
        if self.zenoh is not None:
            self.zenoh.close()
        self.conn.close()


def wait_for_vehicle(conn: Any, timeout_s: float, url: str) -> list[Any]:
    """Messages received up to and including the first autopilot HEARTBEAT; FlightError after ``timeout_s``."""
    seen: list[Any] = []
    end = time.monotonic() + timeout_s
    while True:
        try:
            msg = conn.recv_msg()
        except OSError as err:
            raise FlightError(f"link {url}: {err}") from None
        if msg is None:
            left = end - time.monotonic()
            if left <= 0:
                raise FlightError(f"no heartbeat from an autopilot on {url} within {timeout_s:g} s")
            conn.select(min(left, 0.1))
        elif msg.get_type() != "BAD_DATA":
            seen.append(msg)
            if msg.get_type() == "HEARTBEAT" and conn.probably_vehicle_heartbeat(msg):
                return seen

