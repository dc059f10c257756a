"""`fcu run` seen through its zenoh plane, end to end.

The daemon runs as a subprocess on free ports (``fcu_daemon``); this test process opens real zenoh peer
sessions (multicast scouting off) on its listen endpoint and flies it with pymavlink.  Expected values are
written out here (encodings, frame flips, the sliding surface), not read from the code under test; the
fields of every key are checked against ``fcu.zenoh.schema``, the contract the README prints.
"""

from __future__ import annotations

import csv
import json
import math
import re
import signal
import socket
import subprocess
import sys
import threading
import time
from collections import defaultdict
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any, NamedTuple

import pytest
import yaml
import zenoh
from pymavlink.dialects.v20 import common as mavlink2

from fcu.zenoh.schema import COMMON_FIELDS, KEYS
from tests.support.daemon import REPO, DaemonProcess
from tests.support.flight import TAKEOFF_ALT_M, go_offboard, take_off, wrap_pi
from tests.support.mavclient import MavClient, setpoint, wait_settled
from tests.support.ports import free_tcp_port
from tests.support.zenoh_peer import Sample, peer_config

R = mavlink2
SYSID = 1  # instance 0
PERIODIC_KEYS = ("state", "setpoint", "control/position", "control/attitude", "control/predictor", "actuators",
                 "timing", "link")
ALL_KEYS = (*PERIODIC_KEYS, "events")
SPEED = "2"  # simulated seconds per wall second: the assertions are on simulated time
TARGET_NED = (1.0, 2.0, -3.0)  # somewhere with every axis non-zero: sign flips show
TARGET_YAW_NED = 0.5  # rad, clockwise from north seen from above
CONTROL_DT_S = 1e-3  # rates.control_hz = 1000 (default)
FLOAT32_REL = 2.0**-23  # MAVLink floats are float32: half an ulp is 2^-24 of the value; allow one ulp
# Distinctive position gains (not the defaults 0.5/4/0.2/5/0.1): the config reply and s_p must use these.
POSITION_GAINS = {"alpha": 0.6, "k1": 3.5, "k2": 0.75, "k3": 4.5, "k4": 0.15}
pytestmark = pytest.mark.e2e


def expected_encoding(key: str) -> str:
    return "application/json;fcu." + key.replace("/", ".") + ".v1"


def start_fcu(fcu_daemon: Callable[..., DaemonProcess], tmp_path: Path, config: dict | None = None,
              *extra: str, speed: str = SPEED) -> tuple[DaemonProcess, str]:
    """``fcu run`` with zenoh listening on a free loopback port and ``config`` as its YAML file; (daemon, endpoint)."""
    endpoint = f"tcp/127.0.0.1:{free_tcp_port()}"
    args = ["--zenoh-listen", endpoint, "--speed-factor", speed, *extra]
    if config is not None:
        path = tmp_path / f"fcu-{len(list(tmp_path.glob('fcu-*.yaml')))}.yaml"
        path.write_text(yaml.safe_dump(config))
        args += ["--config", str(path)]
    return fcu_daemon(*args, zenoh=True), endpoint


def consecutive(samples: list[Sample]) -> list[tuple[dict, dict]]:
    """Pairs of samples whose seq differ by one (nothing lost between them)."""
    return [(a.doc, b.doc) for a, b in zip(samples, samples[1:]) if b.doc["seq"] == a.doc["seq"] + 1]


def seq_gaps(samples: list[Sample]) -> int:
    return sum(b.doc["seq"] - a.doc["seq"] - 1 for a, b in zip(samples, samples[1:]))


def sig(x: float, alpha: float) -> float:
    return math.copysign(abs(x) ** alpha, x) if x else 0.0


def schema_fields(key: str) -> set[str]:
    """The fields a sample of ``key`` carries by its schema: its own, ``t`` and ``seq``, and ``frame`` where
    the key has one."""
    spec = KEYS[key]
    common = {"t", "seq"} | ({"frame"} if spec.frame is not None else set())
    assert common <= set(COMMON_FIELDS)
    return set(spec.fields) | common


# ------------------------------------------------------------------------- every key: rate, order, fields


def _record_with_gcs_monitor(endpoint: str, record: Path, api: MavClient, tmp_path: Path) -> None:
    """``gcs monitor --record`` for 3 wall seconds; once it records, an event is caused (OFFBOARD without a
    setpoint stream, refused).  ``api`` is pumped meanwhile."""
    monitor_err = tmp_path / "monitor.stderr"
    with open(monitor_err, "wb") as err:
        monitor = subprocess.Popen(
            [sys.executable, "-m", "gcs_tools", "monitor", "--record", str(record), "--duration", "3",
             "--connect", endpoint], cwd=REPO, stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=err)
    try:
        # once the monitor records (it flushes every second), cause an event
        deadline = time.monotonic() + 5.0
        while not (record.exists() and len(record.read_text().splitlines()) > 1):
            assert time.monotonic() < deadline and monitor.poll() is None, monitor_err.read_text()
            for _ in api.messages(0.05):
                pass
        assert api.set_mode("OFFBOARD") == R.MAV_RESULT_TEMPORARILY_REJECTED
        deadline = time.monotonic() + 10.0
        while monitor.poll() is None:
            assert time.monotonic() < deadline, "gcs monitor --duration 3 still running after 10 s"
            for _ in api.messages(0.05):
                pass
    finally:
        if monitor.poll() is None:
            monitor.kill()
        monitor.wait(5.0)
    assert monitor.returncode == 0, monitor_err.read_text()


def test_every_key_arrives_at_its_rate_in_order_with_its_schema_fields_and_gcs_monitor_records_it(
        fcu_daemon, zenoh_tap, tmp_path):
    """One flight (on the ground, take off, hover, a refused OFFBOARD) watched by a tap of this test and by
    ``gcs monitor --record`` at once."""
    rates = {"setpoint": 50, "actuators": 200, "link": 20}  # the rest: 100 Hz (default), timing 10 Hz (its default)
    expected = {key: 100.0 for key in PERIODIC_KEYS} | {"timing": 10.0} | rates
    fcu, endpoint = start_fcu(fcu_daemon, tmp_path, {"zenoh": {"rates_hz": rates}})
    api = fcu.api
    tap = zenoh_tap(connect=(endpoint,), diagnose=fcu.diagnose)
    tap.wait(lambda tap: all(tap.samples[k] for k in PERIODIC_KEYS), timeout=5.0, what="sample of every key",
             pump=api)
    take_off(api)  # arming and the mode changes are events; the controller terms become non-null
    record = tmp_path / "monitor.csv"
    _record_with_gcs_monitor(endpoint, record, api, tmp_path)  # 3 wall s: 6 simulated s
    samples = tap.drain()

    assert set(samples) == set(ALL_KEYS), sorted(samples)
    for key in PERIODIC_KEYS:
        got = samples[key]
        times = [s.doc["t"] for s in got]
        assert {s.encoding for s in got} == {expected_encoding(key)}, key
        assert all(b > a for a, b in zip(times, times[1:])), f"{key}: simulated time increases"
        assert seq_gaps(got) == 0 and all(b.doc["seq"] > a.doc["seq"] for a, b in zip(got, got[1:])), \
            f"{key}: no sequence number missing"
        window = [t for t in times if t >= times[-1] - 3.0]  # the last 3 simulated seconds
        rate = (len(window) - 1) / (window[-1] - window[0])
        assert rate == pytest.approx(expected[key], rel=0.10), f"{key}: {rate:.1f} Hz, configured {expected[key]}"
    # Every sample, on the ground and in the air, carries exactly the fields its key's schema lists.
    for key in ALL_KEYS:
        fields = schema_fields(key)
        wrong = [sorted(set(s.doc) ^ fields) for s in samples[key] if set(s.doc) != fields]
        assert not wrong, f"{key}: fields beyond or missing from the schema: {wrong[0]} ({len(wrong)} samples)"
    events = samples["events"]
    assert {s.encoding for s in events} == {expected_encoding("events")}
    assert seq_gaps(events) == 0 and all(b.doc["t"] >= a.doc["t"] for a, b in zip(events, events[1:]))
    assert any("Armed" in s.doc["text"] for s in events), [s.doc for s in events]
    assert all(isinstance(s.doc["severity"], int) and 0 <= s.doc["severity"] <= 7 for s in events)
    flying = samples["control/position"][-1].doc
    assert flying["controller"] == "iftsmc" and len(flying["s_p"]) == 3, "controller terms once engaged"

    with open(record, newline="") as f:
        rows = list(csv.DictReader(f))
    by_key: dict[str, list[dict]] = defaultdict(list)
    for row in rows:
        by_key[row["key"]].append(row)
    assert set(by_key) == {f"fcu/{SYSID}/{key}" for key in ALL_KEYS}, sorted(by_key)
    for key, got in by_key.items():
        docs = [json.loads(row["payload"]) for row in got]
        assert all(float(row["t_s"]) == d["t"] and int(row["seq"]) == d["seq"] for row, d in zip(got, docs)), key
        assert {row["encoding"] for row in got} == {expected_encoding(key.removeprefix(f"fcu/{SYSID}/"))}
    assert len(by_key[f"fcu/{SYSID}/state"]) >= 100, "about 100 Hz x 2 simulated s per wall s x 3 s"
    assert all(not json.loads(r["payload"])["landed"] for r in by_key[f"fcu/{SYSID}/state"]), "flying throughout"
    events = [json.loads(r["payload"])["text"] for r in by_key[f"fcu/{SYSID}/events"]]
    assert any("ffboard" in text or "OFFBOARD" in text for text in events), events


# ------------------------------------------------------------------------- state == MAVLink; s_p, recomputed


def test_state_agrees_with_mavlink_and_control_position_obeys_its_definition_at_1khz(fcu_daemon, zenoh_tap,
                                                                                     tmp_path):
    """One flight from the takeoff altitude to TARGET_NED with distinctive position gains, state and
    control/position at the control rate: every LOCAL_POSITION_NED and ATTITUDE has a state sample of that
    very step to agree with, and every control/position sample of the transit obeys eqs. (9)-(11)."""
    g = POSITION_GAINS
    config = {"controller": {"iftsmc": {"position": g}},
              "zenoh": {"rates_hz": {"state": 1000, "control/position": 1000}}}
    # 1x: two keys at the control rate are 2000 samples per wall second, no more than one of them at 2x
    fcu, endpoint = start_fcu(fcu_daemon, tmp_path, config, speed="1")
    api = fcu.api
    tap = zenoh_tap(connect=(endpoint,), diagnose=fcu.diagnose)
    tap.wait(lambda tap: tap.samples["state"] and tap.samples["control/position"], timeout=5.0,
             what="state and control/position samples", pump=api)
    take_off(api)
    go_offboard(api, TARGET_NED, yaw=TARGET_YAW_NED)
    transit_from = api.sim_t
    moving = [m for m in api.messages(4.0) if m.get_type() in ("LOCAL_POSITION_NED", "ATTITUDE")
              and m.get_srcSystem() == SYSID]
    wait_settled(api, TARGET_NED, tolerance_m=0.1, timeout=20.0)
    tap.wait(lambda tap: tap.latest_t() >= api.sim_t, timeout=5.0, what="state as recent as MAVLink", pump=api)
    samples = tap.drain()

    # state == MAVLink at equal simulated time, NWU vs NED
    by_ms = {round(s.doc["t"] * 1e3): s.doc for s in samples["state"]}

    def agree(received: float, expected: float) -> bool:
        return abs(received - expected) <= FLOAT32_REL * abs(expected) + 1e-37

    matched = 0
    speeds, tilts = [], []
    for m in moving:
        doc = by_ms.get(m.time_boot_ms)
        if doc is None:
            continue
        matched += 1
        assert doc["frame"] == "NWU"
        if m.get_type() == "LOCAL_POSITION_NED":
            (px, py, pz), (vx, vy, vz) = doc["position"], doc["velocity"]
            ned = (px, -py, -pz, vx, -vy, -vz)  # NWU -> NED: y and z flip
            got = (m.x, m.y, m.z, m.vx, m.vy, m.vz)
            assert all(map(agree, got, ned)), f"t={doc['t']}: MAVLink {got} vs zenoh NWU->NED {ned}"
            speeds.append(math.hypot(vx, vy, vz))
        else:
            (roll, pitch, yaw), (p, q, r) = doc["attitude"], doc["body_rates"]
            assert agree(m.roll, roll) and agree(m.pitch, -pitch), f"t={doc['t']}: {m} vs {doc['attitude']}"
            assert abs(wrap_pi(m.yaw + yaw)) <= FLOAT32_REL * math.pi, f"t={doc['t']}: yaw {m.yaw} vs NWU {yaw}"
            rates = (m.rollspeed, m.pitchspeed, m.yawspeed)
            assert all(map(agree, rates, (p, -q, -r))), f"t={doc['t']}: {rates} vs FLU {doc['body_rates']}"
            tilts.append(max(abs(roll), abs(pitch)))
    assert matched >= 0.9 * len(moving) and matched >= 100, f"{matched} of {len(moving)} messages have a sample"
    assert max(speeds) > 0.3 and max(tilts) > 0.02, "compared while the vehicle moves and tilts"

    settled = samples["state"][-1].doc
    assert settled["position"] == pytest.approx((1.0, -2.0, 3.0), abs=0.15), "NED (1, 2, -3) is NWU (1, -2, 3)"
    assert settled["attitude"][2] == pytest.approx(-TARGET_YAW_NED, abs=0.05), "yaw 0.5 NED is -0.5 NWU"
    assert settled["mode"] == "OFFBOARD" and settled["armed"] and not settled["landed"]

    # control/position over the first 2 simulated seconds of the transit: errors far from zero
    got = [s for s in samples["control/position"] if transit_from <= s.doc["t"] <= transit_from + 2.0]
    docs = [s.doc for s in got]
    assert all(d["controller"] == "iftsmc" for d in docs), "engaged throughout"
    pairs = consecutive(got)
    assert len(docs) >= 1900 and len(pairs) >= 0.99 * (len(docs) - 1), f"{len(docs)} samples, {len(pairs)} pairs"
    for a, b in pairs:
        assert b["t"] - a["t"] == pytest.approx(CONTROL_DT_S, abs=1e-9), "one sample per control step"
    for d in docs:
        for i in range(3):
            e, e_dot, integral, s = d["e_p"][i], d["e_p_dot"][i], d["integral"][i], d["s_p"][i]
            s_def = e_dot + g["k1"] * e + g["k2"] * integral  # IFTSMC eq. (9)
            assert s == pytest.approx(s_def, rel=1e-9, abs=1e-12), f"t={d['t']} axis {i}: s_p {s} vs {s_def}"
            u_sw = -g["k3"] * s - g["k4"] * math.tanh(s)
            assert d["u_sw"][i] == pytest.approx(u_sw, rel=1e-9, abs=1e-12), f"t={d['t']} axis {i}: u_sw"
            assert d["u_p"][i] == pytest.approx(d["u_eq"][i] + d["u_sw"][i], rel=1e-9, abs=1e-12)
    for a, b in pairs:  # the integral grows by sig^alpha(e_p) dt per step (rectangle rule on this step's error)
        for i in range(3):
            step = sig(b["e_p"][i], g["alpha"]) * CONTROL_DT_S
            assert b["integral"][i] - a["integral"][i] == pytest.approx(step, rel=1e-6, abs=1e-12), \
                f"t={b['t']} axis {i}"
    assert max(abs(e) for d in docs for e in d["e_p"]) > 0.01, "the errors were not trivially zero"
    assert max(abs(x) for d in docs for x in d["integral"]) > 1e-3


# ------------------------------------------------------------------------- one event stream


def test_every_refusal_is_said_once_on_statustext_and_on_zenoh_events_alike(fcu_daemon, zenoh_tap, tmp_path):
    fcu, endpoint = start_fcu(fcu_daemon, tmp_path)
    api = fcu.api
    tap = zenoh_tap(connect=(endpoint,), diagnose=fcu.diagnose)
    tap.wait(lambda tap: tap.samples["state"], timeout=5.0, what="a state sample", pump=api)
    texts: list[tuple[int, str]] = []  # every STATUSTEXT the API link brings, waits included: (severity, text)
    note = api._note

    def note_severity(msg: Any) -> None:
        if msg.get_type() == "STATUSTEXT":
            texts.append((msg.severity, msg.text))
        note(msg)

    api._note = note_severity
    # one of each kind, each sent once: a setpoint the decoder refuses, a command the server refuses, a
    # parameter out of range, a mode change the mode machine refuses
    api.send_setpoint(setpoint(position=(0.0, 0.0, -2.0), frame=mavlink2.MAV_FRAME_BODY_OFFSET_NED))
    assert api.command(R.MAV_CMD_COMPONENT_ARM_DISARM, 3)[0] == R.MAV_RESULT_UNSUPPORTED
    api.param_set("COM_OF_LOSS_T", -1.0)
    assert api.arm() == R.MAV_RESULT_ACCEPTED
    assert api.set_mode("OFFBOARD") == R.MAV_RESULT_TEMPORARILY_REJECTED  # no setpoint stream
    for _ in api.messages(1.5):  # what the last refusal said arrives
        pass
    events = [(s.doc["severity"], s.doc["text"]) for s in tap.drain()["events"]]

    expected = {  # the text (its start) and the MAV_SEVERITY, PX4's where PX4 says it
        "Offboard: coordinate frame 9 unsupported": R.MAV_SEVERITY_WARNING,
        "Unsupported ARM_DISARM param: 3.000": R.MAV_SEVERITY_WARNING,
        "PARAM_SET COM_OF_LOSS_T": R.MAV_SEVERITY_WARNING,
        "Offboard: no setpoint stream": R.MAV_SEVERITY_CRITICAL,  # the mode machine's, as PX4's commander
    }
    for start, severity in expected.items():
        on_mavlink = [t for t in texts if t[1].startswith(start)]
        on_zenoh = [e for e in events if e[1].startswith(start)]
        assert len(on_zenoh) == 1 and on_zenoh[0][0] == severity, f"{start!r} on zenoh: {events}"
        # the same severity and text (a STATUSTEXT holds 50 characters: a longer text's first chunk)
        assert len(on_mavlink) == 1 and on_mavlink[0][0] == severity and on_zenoh[0][1].startswith(on_mavlink[0][1]), \
            f"{start!r}: STATUSTEXT {on_mavlink}, zenoh events {on_zenoh}"


# ------------------------------------------------------------------------- discovery and queries


def test_liveliness_appears_on_start_and_goes_on_sigterm(fcu_daemon, tmp_path):
    # The test's peer listens first and the daemon connects to it, so the token's arrival is seen live.
    tap_endpoint = f"tcp/127.0.0.1:{free_tcp_port()}"
    session = zenoh.open(peer_config(listen=(tap_endpoint,)))
    seen: list[tuple[str, zenoh.SampleKind]] = []
    changed = threading.Condition()

    def on_token(sample: zenoh.Sample) -> None:
        with changed:
            seen.append((str(sample.key_expr), sample.kind))
            changed.notify_all()

    try:
        watcher = session.liveliness().declare_subscriber("fcu/*/alive", on_token, history=True)
        fcu, _ = start_fcu(fcu_daemon, tmp_path, None, "--zenoh-connect", tap_endpoint)

        def wait_kind(kind: zenoh.SampleKind, timeout: float) -> None:
            with changed:
                if not changed.wait_for(lambda: (f"fcu/{SYSID}/alive", kind) in seen, timeout):
                    raise AssertionError(f"no liveliness {kind} within {timeout} s; seen {seen}\n{fcu.diagnose()}")

        wait_kind(zenoh.SampleKind.PUT, 5.0)
        fcu.proc.send_signal(signal.SIGTERM)
        # Withdrawn by the clean shutdown, well before zenoh's 10 s lease would expire it.
        wait_kind(zenoh.SampleKind.DELETE, 5.0)
        assert fcu.proc.wait(5.0) == 0
        watcher.undeclare()
    finally:
        session.close()


def test_config_queryable_returns_the_files_values(fcu_daemon, zenoh_tap, tmp_path):
    rates = {"control/position": 250}
    fcu, endpoint = start_fcu(fcu_daemon, tmp_path, {"controller": {"iftsmc": {"position": POSITION_GAINS}},
                                                     "zenoh": {"rates_hz": rates}})
    tap = zenoh_tap(connect=(endpoint,), diagnose=fcu.diagnose)
    replies = [r.ok for r in tap.session.get(f"fcu/{SYSID}/config", timeout=5.0)]
    assert len(replies) == 1 and replies[0] is not None, "one reply, not an error"
    reply = replies[0]
    assert str(reply.key_expr) == f"fcu/{SYSID}/config"
    assert str(reply.encoding) == "application/json;fcu.config.v1"
    doc = json.loads(reply.payload.to_bytes())
    assert doc["sysid"] == SYSID and re.fullmatch(r"[0-9a-f]{16}", doc["digest"]), doc.get("digest")
    assert doc["config"]["controller"]["iftsmc"]["position"] == POSITION_GAINS, "the file's gains"
    assert doc["config"]["controller"]["iftsmc"]["attitude"]["k1"] == 4.0, "defaults where the file is silent"
    assert doc["config"]["zenoh"]["rates_hz"] == rates
    assert doc["config"]["speed_factor"] == float(SPEED), "command-line options are part of the resolved config"

    params = [r.ok for r in tap.session.get(f"fcu/{SYSID}/params", timeout=5.0)]
    assert len(params) == 1 and params[0] is not None
    values = json.loads(params[0].payload.to_bytes())
    assert values["IFT_P_K1"] == pytest.approx(POSITION_GAINS["k1"]), "parameters agree with the file"


# ------------------------------------------------------------------------- flying without zenoh


class Held(NamedTuple):
    endpoint: str
    sock: socket.socket


@pytest.fixture
def taken_endpoint() -> Iterator[Held]:
    """A loopback TCP port with a listener on it, so zenoh cannot listen there."""
    sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    sock.bind(("127.0.0.1", 0))
    sock.listen()
    yield Held(f"tcp/127.0.0.1:{sock.getsockname()[1]}", sock)
    sock.close()


@pytest.mark.parametrize("case", ["no-zenoh", "listen-taken", "connect-dead"])
def test_flies_normally_without_a_working_zenoh(case, fcu_daemon, zenoh_tap, taken_endpoint, tmp_path):
    if case == "no-zenoh":
        fcu = fcu_daemon("--speed-factor", SPEED)  # conftest passes --no-zenoh
    elif case == "listen-taken":
        fcu = fcu_daemon("--speed-factor", SPEED, "--zenoh-listen", taken_endpoint.endpoint, zenoh=True)
    else:
        dead = f"tcp/127.0.0.1:{free_tcp_port()}"  # nothing listens there
        fcu, endpoint = start_fcu(fcu_daemon, tmp_path, None, "--zenoh-connect", dead)
    api = fcu.api
    api.heartbeat(timeout=3.0)
    take_off(api)
    api.wait_sim(1.0, timeout=5.0)
    assert abs(api.last["LOCAL_POSITION_NED"].z + TAKEOFF_ALT_M) < 0.1, "and holds the altitude"
    assert fcu.proc.poll() is None

    stderr = fcu.stderr_text()
    warnings = [line for line in stderr.splitlines() if " WARNING " in line or " ERROR " in line]
    assert "Traceback" not in stderr
    if case == "listen-taken":
        assert len(warnings) == 1 and "zenoh" in warnings[0] and taken_endpoint.endpoint in warnings[0], warnings
    else:
        assert warnings == []
    if case == "connect-dead":  # the plane still serves on its own listen endpoint
        tap = zenoh_tap(connect=(endpoint,), diagnose=fcu.diagnose)
        tap.wait(lambda tap: tap.samples["state"] and not tap.samples["state"][-1].doc["landed"], timeout=5.0,
                 what="state sample in the air", pump=api)
    assert fcu.stop() == 0


def test_a_zenoh_peer_that_disappears_does_not_disturb_the_loop(fcu_daemon, tmp_path):
    """A subscriber to every key at 1 kHz is SIGKILLed mid-flight (its TCP session dies unannounced):
    the FCU keeps its simulated clock in step with the wall clock, keeps hovering and keeps answering."""
    rates = {key: 1000.0 for key in PERIODIC_KEYS}
    fcu, endpoint = start_fcu(fcu_daemon, tmp_path, {"zenoh": {"rates_hz": rates}}, speed="1")
    api = fcu.api
    hover = take_off(api)
    peer = subprocess.Popen([sys.executable, "-m", "gcs_tools", "monitor", "--connect", endpoint],
                            cwd=REPO, stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        api.wait_sim(2.0, timeout=10.0)  # the peer subscribes and the keys flow at 1 kHz
        peer.kill()
        peer.wait(5.0)
        killed_sim = api.fresh_sim_t()
        killed_wall = time.monotonic()
        # 6 s, so that the catch-up of a loop that was a few steps late when the peer died (the pacer runs
        # the steps it owes, then holds the schedule) is a small part of the ratio
        api.wait_sim(6.0, timeout=15.0)
        elapsed_wall, elapsed_sim = time.monotonic() - killed_wall, api.sim_t - killed_sim
    finally:
        if peer.poll() is None:
            peer.kill()
            peer.wait(5.0)
    assert elapsed_sim / elapsed_wall == pytest.approx(1.0, abs=0.05), "the simulated clock kept pace"
    last = api.wait_for("LOCAL_POSITION_NED", timeout=2.0)
    assert math.dist((last.x, last.y, last.z), (hover.x, hover.y, hover.z)) < 0.05, "still hovering"
    result, latency = api.command(R.MAV_CMD_REQUEST_MESSAGE, R.MAVLINK_MSG_ID_AUTOPILOT_VERSION)
    assert result == R.MAV_RESULT_ACCEPTED and latency < 0.5
