"""A pymavlink client on one of ``fcu run``'s links, and what the tests know of PX4 without asking the code
under test: its custom modes, MAV_RESULT names, the SET_POSITION_TARGET_LOCAL_NED type_mask.

Clients (:class:`MavClient`) are single-threaded: every wait pumps the client's periodic duties (the
setpoint stream, a GCS HEARTBEAT at 1 Hz) and records what arrives (latest message of each type, every
STATUSTEXT, the simulated clock from ``time_boot_ms``).  Waits have deadlines and never sleep blindly.

A wait's ``timeout`` is seconds of the FCU's clock (:class:`FcuDeadline`): the behaviour a test bounds happens
in simulated time, which a busy machine slows down with the FCU.
"""

from __future__ import annotations

import math
import os
import re
import time
from collections.abc import Callable, Iterator
from typing import Any, NoReturn

os.environ.setdefault("MAVLINK20", "1")  # before pymavlink: mavutil defaults to MAVLink 1 otherwise

from pymavlink import mavutil
from pymavlink.dialects.v20 import common as mavlink2

FCU_SYSID = 1  # instance 0
FCU_COMPID = 1

# PX4's custom_mode values, written out here so that the tests do not trust the code under test.
PX4_MODES = {
    "MANUAL": 1 << 16,
    "ALTCTL": 2 << 16,
    "ACRO": 5 << 16,
    "STABILIZED": 7 << 16,
    "POSCTL": 3 << 16,
    "OFFBOARD": 6 << 16,
    "HOLD": 0x03040000,
    "TAKEOFF": 0x02040000,
    "LAND": 0x06040000,
    "RTL": 0x05040000,
    "MISSION": 0x04040000,
}
PX4_MODE_NAMES = {value: name for name, value in PX4_MODES.items()}

MODE_FLAG_CUSTOM = mavlink2.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
MODE_FLAG_ARMED = mavlink2.MAV_MODE_FLAG_SAFETY_ARMED
RESULT_NAMES = {v: k for k, v in vars(mavlink2).items() if k.startswith("MAV_RESULT_") and isinstance(v, int)}
SLOW_FCU_STRETCH = 5.0  # a wait lasts at most this many times its timeout, however slowly the FCU's clock runs


# ------------------------------------------------------------------------- setpoints


def setpoint(position: tuple[float, float, float] | None = None,
             velocity: tuple[float, float, float] | None = None,
             acceleration: tuple[float, float, float] | None = None,
             yaw: float | None = None, yaw_rate: float | None = None,
             frame: int = mavlink2.MAV_FRAME_LOCAL_NED) -> dict[str, Any]:
    """Fields of a SET_POSITION_TARGET_LOCAL_NED (NED metres, m/s, m/s², rad): what is None is ignored
    in the type_mask, as PX4 reads it."""
    mask = 0
    if position is None:
        mask |= 0b000_000_111
    if velocity is None:
        mask |= 0b000_111_000
    if acceleration is None:
        mask |= 0b111_000_000
    if yaw is None:
        mask |= mavlink2.POSITION_TARGET_TYPEMASK_YAW_IGNORE
    if yaw_rate is None:
        mask |= mavlink2.POSITION_TARGET_TYPEMASK_YAW_RATE_IGNORE
    p, v, a = position or (0.0, 0.0, 0.0), velocity or (0.0, 0.0, 0.0), acceleration or (0.0, 0.0, 0.0)
    return {"coordinate_frame": frame, "type_mask": mask, "x": p[0], "y": p[1], "z": p[2],
            "vx": v[0], "vy": v[1], "vz": v[2], "afx": a[0], "afy": a[1], "afz": a[2],
            "yaw": yaw or 0.0, "yaw_rate": yaw_rate or 0.0}


# ------------------------------------------------------------------------- the client


class DaemonFailure(AssertionError):
    pass


class FcuDeadline:
    """The end of a wait of ``timeout`` seconds as the FCU counts them: ``timeout`` wall seconds when its
    simulated clock keeps its speed factor (``client.speed``), longer while a starved FCU's clock lags, up
    to ``SLOW_FCU_STRETCH`` times.  A clock that did not move at all (a dead or frozen FCU, or no time
    stamps on this link yet) does not stretch the wait."""

    def __init__(self, client: MavClient, timeout: float) -> None:
        self.client = client
        self.timeout = timeout
        self.start = time.monotonic()
        self.sim_start = client.sim_t
        self.until = self.start + timeout  # wall, monotonic; moves on while the FCU's clock lags

    def expired(self) -> bool:
        now = time.monotonic()
        if now < self.until:
            return False
        flown = self.client.sim_t - self.sim_start
        if (self.sim_start >= 0.0 and 0.0 < flown < self.timeout * self.client.speed
                and now < self.start + SLOW_FCU_STRETCH * self.timeout):
            self.until = now + 0.05
            return False
        return True


class MavClient:
    """A pymavlink client on one of the daemon's links (``udpin`` on a port the daemon sends to).

    ``sim_t`` is the latest simulated time (s) seen in a ``time_boot_ms``; ``last[type]`` the latest message
    of each type from the FCU; ``statustexts`` every STATUSTEXT text with the wall time it arrived;
    ``speed`` the FCU's speed factor, by which waits count the FCU's clock.
    """

    def __init__(self, name: str, diagnose: Callable[[], str] = lambda: "", *,
                 source_system: int = 255, source_component: int = 190, gcs_heartbeat: bool = True,
                 port: int = 0, sysid: int = FCU_SYSID, speed: float = 1.0) -> None:
        self.name = name
        self.speed = speed
        self.sysid = sysid  # the vehicle this client talks to and listens to (one of a fleet: 1 + instance + i)
        self.conn = mavutil.mavlink_connection(f"udpin:127.0.0.1:{port}", source_system=source_system,
                                               source_component=source_component)
        self.port = self.conn.port.getsockname()[1]
        self.diagnose = diagnose
        self.gcs_heartbeat = gcs_heartbeat
        self.sim_t = -1.0
        self.last: dict[str, Any] = {}
        self.statustexts: list[tuple[float, str]] = []
        self.received = 0
        self._stream_fields: Callable[[float], dict[str, Any]] | dict[str, Any] | None = None
        self._stream_period = 0.05
        self._next_setpoint = 0.0
        self._next_heartbeat = 0.0
        self.setpoints_sent = 0
        self.last_setpoint_wall = -math.inf
        self.last_setpoint_sim = -math.inf  # the latest simulated time seen when the last setpoint left
        # the FCU's clock against this process's: the largest (time_boot_ms - speed * wall at reading) of the
        # last second, from the message read soonest after it was sent (see sim_now)
        self._clock_offset = -math.inf
        self._clock_offset_wall = -math.inf

    def close(self) -> None:
        self.conn.close()

    def fail(self, message: str) -> NoReturn:
        raise DaemonFailure(f"[{self.name} link] {message}\n{self.diagnose()}")

    # ---------------------------------------------------------------- periodic duties

    def stream(self, fields: dict[str, Any] | Callable[[float], dict[str, Any]] | None, rate_hz: float = 20.0) -> None:
        """Send SET_POSITION_TARGET_LOCAL_NED at ``rate_hz`` (wall clock) from now on, during every wait.
        ``fields`` is a :func:`setpoint` dict, or a function of the FCU's simulated time (:meth:`sim_now`)
        giving one; None stops the stream."""
        self._stream_fields = fields
        self._stream_period = 1.0 / rate_hz
        self._next_setpoint = 0.0
        self.pump()

    def send_setpoint(self, fields: dict[str, Any]) -> None:
        f = fields
        self.conn.mav.set_position_target_local_ned_send(
            max(0, int(self.sim_t * 1e3)), self.sysid, FCU_COMPID, f["coordinate_frame"], f["type_mask"],
            f["x"], f["y"], f["z"], f["vx"], f["vy"], f["vz"], f["afx"], f["afy"], f["afz"], f["yaw"], f["yaw_rate"])
        self.setpoints_sent += 1
        self.last_setpoint_wall = time.monotonic()
        self.last_setpoint_sim = self.sim_t

    def pump(self) -> None:
        """Do what is due: the setpoint stream, the GCS heartbeat (once the FCU's address is known)."""
        if not self.conn.clients:  # pymavlink's udpin learns whom to send to from what it receives
            return
        now = time.monotonic()
        if self._stream_fields is not None and now >= self._next_setpoint:
            fields = self._stream_fields
            self.send_setpoint(fields(self.sim_now()) if callable(fields) else fields)
            self._next_setpoint = max(self._next_setpoint + self._stream_period, now)
        if self.gcs_heartbeat and now >= self._next_heartbeat:
            self.conn.mav.heartbeat_send(mavlink2.MAV_TYPE_GCS, mavlink2.MAV_AUTOPILOT_INVALID, 0, 0, 0)
            self._next_heartbeat = now + 1.0

    # ---------------------------------------------------------------- receiving

    def _poll(self, until: float) -> Any:
        """The next message from the FCU, or None at ``until`` (wall, monotonic)."""
        while True:
            self.pump()
            msg = self.conn.recv_msg()
            if msg is not None:
                if msg.get_type() == "BAD_DATA":
                    continue
                self._note(msg)
                return msg
            now = time.monotonic()
            if now >= until:
                return None
            wake = until
            if self._stream_fields is not None:
                wake = min(wake, self._next_setpoint)
            self.conn.select(max(0.0, min(wake - now, 0.05)))

    def _note(self, msg: Any) -> None:
        self.received += 1
        kind = msg.get_type()
        self.last[kind] = msg
        boot_ms = getattr(msg, "time_boot_ms", None)
        if boot_ms is not None and msg.get_srcSystem() == self.sysid:
            self.sim_t = max(self.sim_t, boot_ms * 1e-3)
            now = time.monotonic()
            offset = boot_ms * 1e-3 - self.speed * now
            if offset > self._clock_offset or now - self._clock_offset_wall > 1.0:
                self._clock_offset, self._clock_offset_wall = offset, now
        if kind == "STATUSTEXT":
            self.statustexts.append((time.monotonic(), msg.text))

    def sim_now(self) -> float:
        """The FCU's simulated time now, as this process's clock carries on from the least delayed of the
        FCU's messages of the last second (about one transport delay old).  ``sim_t``, the latest time read,
        is as old again as this process was late to read it: after a stall on a busy machine, a stream
        computed from it would send the trajectory of the past."""
        return max(self.sim_t, self._clock_offset + self.speed * time.monotonic())

    def messages(self, duration: float) -> Iterator[Any]:
        """Every FCU message for ``duration`` wall seconds."""
        until = time.monotonic() + duration
        while (msg := self._poll(until)) is not None:
            yield msg

    def messages_sim(self, sim_seconds: float, *, timeout: float) -> Iterator[Any]:
        """Every FCU message until ``sim_seconds`` of simulated time have passed (by time_boot_ms), or at most
        ``timeout`` wall seconds: the FCU's clock, which a busy machine slows down with the FCU."""
        target = self.sim_t + sim_seconds
        until = time.monotonic() + timeout
        while self.sim_t < target and (msg := self._poll(until)) is not None:
            yield msg

    def wait_for(self, kind: str | tuple[str, ...], condition: Callable[[Any], bool] = lambda m: True, *,
                 timeout: float, what: str = "") -> Any:
        """The first FCU message of ``kind`` that satisfies ``condition`` within ``timeout`` s of the FCU's clock."""
        kinds = (kind,) if isinstance(kind, str) else kind
        deadline = FcuDeadline(self, timeout)
        while (msg := self._poll(deadline.until)) is not None or not deadline.expired():
            if msg is not None and msg.get_type() in kinds and msg.get_srcSystem() == self.sysid and condition(msg):
                return msg
        last = {k: self.last.get(k) for k in kinds}
        self.fail(f"no {'/'.join(kinds)} {what or 'matching'} within {timeout} s (sim t {self.sim_t:.3f} s); "
                  f"last seen: {last}")

    def wait_sim(self, sim_seconds: float, *, timeout: float) -> None:
        """Let ``sim_seconds`` of simulated time pass (measured on the FCU's time_boot_ms)."""
        target = self.sim_t + sim_seconds
        self.wait_for(("ATTITUDE", "LOCAL_POSITION_NED"), lambda m: self.sim_t >= target, timeout=timeout,
                      what=f"at sim t >= {target:.3f} s")

    def heartbeat(self, condition: Callable[[Any], bool] = lambda m: True, *, timeout: float = 3.0,
                  what: str = "") -> Any:
        return self.wait_for("HEARTBEAT", condition, timeout=timeout, what=what)

    def wait_mode(self, mode: str, *, timeout: float, armed: bool | None = None) -> Any:
        def ok(hb: Any) -> bool:
            return hb.custom_mode == PX4_MODES[mode] and (armed is None or is_armed(hb) == armed)
        return self.heartbeat(ok, timeout=timeout, what=f"in {mode}" + ("" if armed is None else f" armed={armed}"))

    # ---------------------------------------------------------------- requests

    def fresh_sim_t(self) -> float:
        """The FCU's simulated time now, as near as the telemetry tells: what is already here is read first,
        then the next time-stamped message.  A socket left unread overflows, and the kernel then keeps the
        oldest datagrams and drops the newest: only a message that arrives after the drain is fresh."""
        for _ in self.messages(0.0):
            pass
        self.wait_for(("ATTITUDE", "LOCAL_POSITION_NED"), timeout=10.0, what="(time-stamped telemetry)")
        return self.sim_t

    def command(self, command: int, *params: float, timeout: float = 2.0, use_int: bool = False) -> tuple[int, float]:
        """Send COMMAND_LONG (or COMMAND_INT) to the FCU; (MAV_RESULT, simulated seconds until its COMMAND_ACK).
        The latency counts the FCU's own clock, which a busy machine slows down with the answer, so that
        it measures the FCU, not the machine."""
        p = [float(x) for x in params] + [0.0] * (7 - len(params))
        start = self.fresh_sim_t()
        if use_int:
            self.conn.mav.command_int_send(self.sysid, FCU_COMPID, mavlink2.MAV_FRAME_GLOBAL, command, 0, 0,
                                           p[0], p[1], p[2], p[3], int(p[4] * 1e7), int(p[5] * 1e7), p[6])
        else:
            self.conn.mav.command_long_send(self.sysid, FCU_COMPID, command, 0, *p)
        ack = self.wait_for("COMMAND_ACK", lambda m: m.command == command, timeout=timeout,
                            what=f"for command {command}")
        return ack.result, self.sim_t - start

    def set_mode(self, mode: str, timeout: float = 2.0) -> int:
        """DO_SET_MODE with PX4's main/sub mode, as MAVSDK sends it; the MAV_RESULT."""
        custom = PX4_MODES[mode]
        main, sub = (custom >> 16) & 0xFF, (custom >> 24) & 0xFF
        result, _ = self.command(mavlink2.MAV_CMD_DO_SET_MODE, MODE_FLAG_CUSTOM, main, sub, timeout=timeout)
        return result

    def arm(self, timeout: float = 2.0) -> int:
        return self.command(mavlink2.MAV_CMD_COMPONENT_ARM_DISARM, 1, timeout=timeout)[0]

    def set_message_interval(self, message_id: int, interval_us: float) -> int:
        return self.command(mavlink2.MAV_CMD_SET_MESSAGE_INTERVAL, message_id, interval_us)[0]

    def param_set(self, name: str, value: float, timeout: float = 2.0) -> float:
        """PARAM_SET (REAL32) and the echoed value."""
        self.conn.mav.param_set_send(self.sysid, FCU_COMPID, name.encode(), value, mavlink2.MAV_PARAM_TYPE_REAL32)
        echo = self.wait_for("PARAM_VALUE", lambda m: m.param_id == name, timeout=timeout, what=f"echo of {name}")
        return echo.param_value

    def param_read(self, name: str = "", index: int = -1, timeout: float = 2.0) -> Any:
        self.conn.mav.param_request_read_send(self.sysid, FCU_COMPID, name.encode(), index)
        return self.wait_for("PARAM_VALUE", lambda m: (m.param_id == name) if index < 0 else (m.param_index == index),
                             timeout=timeout, what=f"for {name or index}")


def crc32part(data: bytes, crc: int) -> int:
    """The CRC PX4 sends as _HASH_CHECK and QGC keeps its parameter cache under: the reflected CRC-32
    update, no inversions (PX4's crc32part), written out here so the tests do not trust the code."""
    for byte in data:
        crc ^= byte
        for _ in range(8):
            crc = (crc >> 1) ^ 0xEDB88320 if crc & 1 else crc >> 1
    return crc


def is_armed(heartbeat: Any) -> bool:
    return bool(heartbeat.base_mode & MODE_FLAG_ARMED)


def mode_name(heartbeat: Any) -> str:
    return PX4_MODE_NAMES.get(heartbeat.custom_mode, hex(heartbeat.custom_mode))


def distance(msg: Any, target: tuple[float, float, float]) -> float:
    """Euclidean distance of a LOCAL_POSITION_NED from a NED point."""
    return math.dist((msg.x, msg.y, msg.z), target)


def wait_settled(client: MavClient, target: tuple[float, float, float], *, tolerance_m: float = 0.1,
                 speed_m_s: float = 0.1, timeout: float = 20.0) -> Any:
    """The first LOCAL_POSITION_NED within ``tolerance_m`` of the NED ``target`` and slower than ``speed_m_s``."""
    return client.wait_for(
        "LOCAL_POSITION_NED",
        lambda m: distance(m, target) < tolerance_m and math.hypot(m.vx, m.vy, m.vz) < speed_m_s,
        timeout=timeout, what=f"settled within {tolerance_m} m of {target}")



def texts_since(client: MavClient, start: int) -> list[str]:
    """The STATUSTEXT texts the client received from index ``start`` on."""
    return [text for _, text in client.statustexts[start:]]


def wait_any_text(client: MavClient, pattern: str, *, start: int, timeout: float) -> str | None:
    """Like :func:`wait_text`, but None instead of a failure."""
    rx = re.compile(pattern, re.IGNORECASE)
    deadline = FcuDeadline(client, timeout)
    while True:
        for text in texts_since(client, start):
            if rx.search(text):
                return text
        if deadline.expired():
            return None
        for _ in client.messages(0.05):
            pass


def wait_text(client: MavClient, pattern: str, *, start: int, timeout: float) -> str:
    """The first STATUSTEXT from index ``start`` on that matches ``pattern`` (regex, case-insensitive)."""
    text = wait_any_text(client, pattern, start=start, timeout=timeout)
    if text is None:
        client.fail(f"no STATUSTEXT matching {pattern!r} within {timeout} s; seen: {texts_since(client, start)}")
    return text


def command_with_retries(client: MavClient, command: int, *params: float, tries: int = 10,
                         ack_timeout: float = 0.3) -> int:
    """COMMAND_LONG until a COMMAND_ACK comes back, as MAVSDK retries over a lossy link; the MAV_RESULT.
    Repeats are harmless, so a command whose ACK was lost may run twice."""
    p = [float(x) for x in params] + [0.0] * (7 - len(params))
    for _ in range(tries):
        client.conn.mav.command_long_send(FCU_SYSID, FCU_COMPID, command, 0, *p)
        for msg in client.messages(ack_timeout):
            if msg.get_type() == "COMMAND_ACK" and msg.command == command:
                return msg.result
    client.fail(f"no COMMAND_ACK for command {command} in {tries} tries")
