"""``gcs fly``: fly a trajectory through a PX4-style FCU over MAVLink and record the flight.

Steps, each checked (a refusal names the step and the MAV_RESULT): heartbeat -> telemetry rates ->
arm -> NAV_TAKEOFF -> approach (stream the trajectory's start point, switch to OFFBOARD, settle
there) -> trajectory (SET_POSITION_TARGET_LOCAL_NED with position, velocity, acceleration
feed-forward and yaw) -> HOLD -> LAND -> disarmed.  Ctrl-C, SIGTERM or a failure once armed
lands first.

The trajectory runs on the FCU's simulated clock, estimated from the telemetry's time_boot_ms and
led by the measured link round trip (TIMESYNC), so each setpoint is the reference for the moment
it reaches the FCU, at any speed factor.  Trajectories are NWU (the paper frame); the wire is NED.
Timeouts here are wall-clock seconds.
"""

from __future__ import annotations

import argparse
import csv
import itertools
import logging
import math
import os
import signal
import sys
import time
from collections import deque
from datetime import datetime, timezone
from pathlib import Path
from typing import Any, Callable

import numpy as np

import fcu
from fcu.config import TrajectoryConfig
from fcu.frames import wrap_pi
from fcu.reference import Reference
from fcu.trajectory import make_trajectory
from gcs_tools.recording import FlightRecorder, ZenohRecorder, write_flight_json
from gcs_tools.tlog import TlogWriter, record_link

log = logging.getLogger(__name__)

TRAJECTORY_NAMES = ("paper", "hover", "step", "circle", "figure8")
# SET_POSITION_TARGET_LOCAL_NED type_mask (a set bit = ignore): position, velocity, acceleration
# feed-forward and yaw; or position and yaw only (the FCU's reference filter shapes the motion).
MASK_PVA_YAW = 0b1000_0000_0000
MASK_POSITION_YAW = 0b1001_1111_1000
SETTLE_RADIUS_M = 0.05
SETTLE_SPEED_M_S = 0.05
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


class CsvTrajectory:
    """A trajectory from a CSV file in the paper frame (NWU, z up), header ``t_s,x_m,y_m,z_m[,yaw_rad]``.

    Linear interpolation; velocity and acceleration from finite differences of the samples;
    held at both ends.
    """

    def __init__(self, t: np.ndarray, xyz: np.ndarray, yaw: np.ndarray) -> None:
        self._t = t
        vel = np.gradient(xyz, t, axis=0)
        self._columns = np.column_stack([xyz, vel, np.gradient(vel, t, axis=0), yaw])

    @classmethod
    def from_file(cls, path: str) -> CsvTrajectory:
        try:
            with open(path, newline="") as f:
                rows = list(csv.DictReader(f))
            t = np.array([float(r["t_s"]) for r in rows])
            xyz = np.array([[float(r["x_m"]), float(r["y_m"]), float(r["z_m"])] for r in rows])
            yaw = np.array([float(r.get("yaw_rad") or 0.0) for r in rows])
        except OSError as err:
            raise ValueError(f"--trajectory: cannot read {path} ({err.strerror})") from None
        except (KeyError, TypeError, ValueError) as err:
            raise ValueError(f"--trajectory: {path}: expected numeric columns t_s,x_m,y_m,z_m[,yaw_rad] ({err})") from None
        if t.size < 2 or not np.all(np.diff(t) > 0) or not np.all(np.isfinite(xyz)):
            raise ValueError(f"--trajectory: {path}: needs at least 2 finite rows with increasing t_s")
        return cls(t - t[0], xyz, yaw)

    def sample(self, t: float) -> Reference:
        values = [float(np.interp(t, self._t, col)) for col in self._columns.T]
        return Reference(*values, yaw_rate=0.0)


def load_trajectory(spec: str) -> Any:
    """A trajectory by name (TrajectoryConfig's defaults) or a CSV file; ValueError naming the problem."""
    if spec in TRAJECTORY_NAMES:
        return make_trajectory(TrajectoryConfig(type=spec))
    if spec.endswith(".csv"):
        return CsvTrajectory.from_file(spec)
    raise ValueError(f"--trajectory: expected one of {', '.join(TRAJECTORY_NAMES)} or a .csv file, got {spec!r}")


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
        self._timesync: dict[int, float | None] = {}

    @property
    def mode(self) -> str:
        hb = self.heartbeat
        return "NONE" if hb is None else self.mavutil.interpret_px4_mode(hb.base_mode, hb.custom_mode)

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
        """DO_SET_MODE to a PX4 mode by pymavlink's name (OFFBOARD, LOITER, ...), confirmed by HEARTBEAT."""
        base, main, sub = self.mavutil.px4_map[name]
        self.command(name, "MAV_CMD_DO_SET_MODE", base, main, sub)
        self.wait_for(name, lambda: self.mode == name, 3.0)

    def request_rate(self, message: str, rate_hz: float) -> None:
        msg_id = getattr(self.m, f"MAVLINK_MSG_ID_{message}")
        self.command(f"{message} at {rate_hz:g} Hz", "MAV_CMD_SET_MESSAGE_INTERVAL", msg_id, 1e6 / rate_hz)

    def measure_round_trip(self, probes: int = 10) -> float | None:
        """Link round trip in simulated s: the shortest of ``probes`` TIMESYNC exchanges (scheduling
        only ever adds to one) times the speed factor; None if the FCU answers none."""
        rtts = []
        for _ in range(probes):
            ts1 = time.monotonic_ns()
            self._timesync[ts1] = None
            self.conn.mav.timesync_send(0, ts1)
            end = time.monotonic() + 0.5
            while self._timesync[ts1] is None and time.monotonic() < end:
                self.pump(0.02)
            if self._timesync[ts1] is not None:
                rtts.append(self._timesync[ts1])
        self._timesync.clear()
        return min(rtts) * self.clock.speed if rtts else None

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
            self._timesync[msg.ts1] = (time.monotonic_ns() - msg.ts1) * 1e-9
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


def _sigterm_as_interrupt() -> Any:
    """Make SIGTERM land the vehicle like Ctrl-C; the previous handler (None off the main thread)."""

    def interrupt(signum: int, frame: Any) -> None:
        raise KeyboardInterrupt

    try:
        return signal.signal(signal.SIGTERM, interrupt)
    except ValueError:  # not the main thread: signals stay as they are
        return None


def run(args: argparse.Namespace) -> int:
    """``gcs fly`` with parsed arguments (see ``gcs_tools.cli``); exit code 0, 1 (flight failed), 2 (usage), 130."""
    if not (args.duration > 0 and args.rate > 0 and args.telemetry_rate > 0):
        print("gcs fly: --duration, --rate and --telemetry-rate must be > 0", file=sys.stderr)
        return 2
    try:
        trajectory = load_trajectory(args.trajectory)
    except ValueError as err:
        print(f"gcs fly: {err}", file=sys.stderr)
        return 2
    os.environ["MAVLINK20"] = "1"  # before the import: mavutil picks the wire version then
    os.environ.setdefault("MAVLINK_DIALECT", "common")
    from pymavlink import mavutil

    try:
        conn = mavutil.mavlink_connection(args.connect, source_system=255, source_component=190)
    except (OSError, ValueError, OverflowError) as err:
        print(f"gcs fly: cannot open {args.connect}: {err}", file=sys.stderr)
        return 2
    try:
        early = wait_for_vehicle(conn, args.heartbeat_timeout, args.connect)
    except FlightError as err:
        conn.close()
        print(f"gcs fly: {err}", file=sys.stderr)
        return 1
    out = args.out or Path("flights") / datetime.now(timezone.utc).strftime("%Y%m%dT%H%M%SZ")
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        conn.close()
        print(f"gcs fly: cannot create {out}: {err.strerror}", file=sys.stderr)
        return 2
    info: dict[str, Any] = {
        "scenario": {"trajectory": args.trajectory, "duration_s": args.duration, "setpoint_rate_hz": args.rate,
                     "telemetry_rate_hz": args.telemetry_rate},
        "fcu_emulator_version": fcu.__version__,
        "connection": {"url": args.connect, "gcs_sysid": 255, "gcs_compid": 190},
        "started_utc": datetime.now(timezone.utc).isoformat(),
    }
    tlog = TlogWriter(out / "flight.tlog")
    recorder = FlightRecorder(out)
    session = Session(conn, mavutil, recorder, tlog)
    for msg in early:
        tlog.write(bytes(msg.get_msgbuf()), time.time())
        session.handle(msg)
    record_link(conn.mav, tlog)
    previous_sigterm = _sigterm_as_interrupt()
    try:
        code = _Flight(session, trajectory, args, info).run()
    finally:
        if previous_sigterm is not None:
            signal.signal(signal.SIGTERM, previous_sigterm)
        session.close()
        recorder.close()
        tlog.close()
        info.update(ended_utc=datetime.now(timezone.utc).isoformat(), tlog_messages=tlog.messages_written,
                    csv_rows=recorder.rows)
        write_flight_json(out, info)
    print(f"flight recorded in {out}/: flight.tlog ({tlog.messages_written} messages), "
          f"flight.csv ({recorder.rows} rows), flight.json", file=sys.stdout if code == 0 else sys.stderr)
    if code == 0 and not args.no_plot:
        from gcs_tools.plot import write_flight_figures
        from gcs_tools.report import print_headline, write_report

        print("figures: " + ", ".join(p.name for p in write_flight_figures(out)) + ", metrics.json")
        print_headline("over MAVLink", write_report(out))
    return code


class _Flight:
    """The steps of one flight over an open :class:`Session`."""

    def __init__(self, session: Session, trajectory: Any, args: argparse.Namespace, info: dict[str, Any]) -> None:
        self.s, self.traj, self.args, self.info = session, trajectory, args, info
        self.armed = False
        self._tty = sys.stdout.isatty()
        self._last_progress_s = 0.0

    def run(self) -> int:
        try:
            self._fly()
            self.info["result"] = "ok"
            return 0
        except FlightError as err:
            self._end_progress()
            print(f"gcs fly: {err}", file=sys.stderr)
            self.info["result"] = f"error: {err}"
            if self.armed:
                self._land_after_failure()
            return 1
        except KeyboardInterrupt:
            self._end_progress()
            self.info["result"] = "interrupted"
            if self.armed:
                print("gcs fly: interrupted, landing (Ctrl-C again leaves it to the FCU)", file=sys.stderr)
                try:
                    self._land_after_failure()
                except KeyboardInterrupt:
                    pass
            return 130

    def _fly(self) -> None:
        s, args = self.s, self.args
        if s.heartbeat.autopilot != s.m.MAV_AUTOPILOT_PX4:
            raise FlightError(f"heartbeat: autopilot {s.heartbeat.autopilot} is not PX4; gcs fly speaks PX4's modes")
        self.info["connection"].update(fcu_sysid=s.target[0], fcu_compid=s.target[1])
        for name in ("ATTITUDE", "LOCAL_POSITION_NED", "ATTITUDE_TARGET", "POSITION_TARGET_LOCAL_NED", "SERVO_OUTPUT_RAW"):
            s.request_rate(name, args.telemetry_rate)
        if args.zenoh_connect:
            self._open_zenoh(args.zenoh_connect)
        s.command("arm", "MAV_CMD_COMPONENT_ARM_DISARM", 1)
        self.armed = True  # from here on, every way out lands first
        s.set_phase("takeoff")
        s.command("takeoff", "MAV_CMD_NAV_TAKEOFF", *[math.nan] * 7)
        s.wait_for("takeoff", lambda: s.mode == "LOITER" and s.altitude_m() > 0.5 and abs(s.position.vz) < 0.2,
                   args.takeoff_timeout)
        lead = args.lead if args.lead is not None else s.measure_round_trip()
        if lead is None:
            print("gcs fly: the FCU answers no TIMESYNC; setpoints are not led by the link delay", file=sys.stderr)
            lead = 0.0
        self.info.update(setpoint_lead_s=lead, fcu_speed_factor_estimate=s.clock.speed)
        self._approach()
        self._trajectory(lead)
        s.set_phase("hold")
        s.set_mode("LOITER")
        self._land()

    def _approach(self) -> None:
        s, start = self.s, self.traj.sample(0.0)
        s.set_phase("approach")
        s.start_stream(lambda: (setpoint_ned(start), MASK_POSITION_YAW), self.args.rate)
        s.pump_for(max(0.6, 5.0 / self.args.rate))  # PX4's gate wants the stream running before the switch
        s.set_mode("OFFBOARD")
        target = setpoint_ned(start)[:3]

        def settled() -> bool:
            p = s.position
            return math.dist((p.x, p.y, p.z), target) < SETTLE_RADIUS_M and math.hypot(p.vx, p.vy, p.vz) < SETTLE_SPEED_M_S

        s.wait_for("approach to the start point", settled, self.args.takeoff_timeout)

    def _trajectory(self, lead: float) -> None:
        s, traj, duration = self.s, self.traj, self.args.duration
        s.set_phase("offboard")
        t0 = s.clock.now(time.monotonic()) + lead
        s.recorder.start_trajectory(t0, traj, duration)
        self.info["trajectory_start_sim_s"] = t0
        end = traj.sample(duration)
        done = False

        def next_setpoint() -> tuple[Setpoint, int]:
            nonlocal done
            t = s.clock.now(time.monotonic()) + lead - t0
            done = t > duration
            return (setpoint_ned(end), MASK_POSITION_YAW) if done else (setpoint_ned(traj.sample(max(t, 0.0))), MASK_PVA_YAW)

        s.start_stream(next_setpoint, self.args.rate)
        while not done:
            s.pump(0.05)
            if s.mode != "OFFBOARD":
                raise FlightError(f"trajectory: the FCU left OFFBOARD for {s.mode}{s.fcu_said()}")
            self._progress(t0, duration)
        self._end_progress()

    def _land(self) -> None:
        s = self.s
        s.stream = None
        s.set_phase("land")
        s.command("land", "MAV_CMD_NAV_LAND", *[math.nan] * 7)
        s.wait_for("land and disarm", lambda: not s.armed, self.args.land_timeout)
        self.armed = False

    def _land_after_failure(self) -> None:
        self.s.recorder.end_trajectory(self.s.clock.now(time.monotonic()))
        try:
            self._land()
            print("gcs fly: landed and disarmed", file=sys.stderr)
        except FlightError as err:
            print(f"gcs fly: {err}", file=sys.stderr)

    def _open_zenoh(self, endpoint: str) -> None:
        try:
            self.s.zenoh = ZenohRecorder.open(endpoint, self.s.target[0], self.s.recorder.path.parent, time.time)
            self.info["zenoh"] = {"endpoint": endpoint, "recorded": True}
        except ValueError as err:
            print(f"gcs fly: {err}; flying without the zenoh record", file=sys.stderr)
            self.info["zenoh"] = {"endpoint": endpoint, "recorded": False, "reason": str(err)}

    def _progress(self, t0: float, duration: float) -> None:
        now = time.monotonic()
        if now - self._last_progress_s < (0.1 if self._tty else 1.0):
            return
        self._last_progress_s = now
        p = self.s.position
        t = min(max(p.time_boot_ms * 1e-3 - t0, 0.0), duration)
        err = math.dist((p.x, p.y, p.z), setpoint_ned(self.traj.sample(t))[:3])
        line = f"trajectory {t:6.2f}/{duration:.2f} s  |e| = {err:.3f} m"
        print("\r" + line if self._tty else line, end="" if self._tty else "\n", flush=True)

    def _end_progress(self) -> None:
        if self._tty and self._last_progress_s:
            print()
        self._last_progress_s = 0.0
