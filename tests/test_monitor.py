"""``gcs monitor`` against a real ZenohPlane on loopback: the view, the CSV record, clean exits."""

from __future__ import annotations

import csv
import io
import json
import os
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from pathlib import Path

import pytest
import zenoh

from fcu.config import Config, ZenohConfig
from fcu.zenoh.schema import KEYS, PERIODIC_KEYS
from fcu.zenoh.session import ZenohPlane
from gcs_tools import monitor
from tests.support.daemon import REPO
from tests.support.ports import free_tcp_port
from tests.support.zenoh_peer import peer_config

SYSID = 3

# One plausible sample per key: a vehicle hovering 5 mm off its setpoint.
FIELDS = {
    "state": {"position": [1.0, 2.0, 3.0], "velocity": [0.0, 0.0, 0.0], "mode": "OFFBOARD", "armed": True,
              "landed": False},
    "setpoint": {"source": "offboard", "position": [1.0, 2.0, 3.005]},
    "control/position": {"controller": "iftsmc", "e_p": [0.003, 0.004, 0.0], "s_p": [0.0, 0.0, 0.02]},
    "control/attitude": {"controller": "iftsmc", "s": [0.001, 0.0, 0.0]},
    "control/predictor": {"delay_s": 0.15, "position": [1.0, 2.0, 3.004], "error_position": [0.0, 0.0, 0.001]},
    "actuators": {"u_cmd": [16.677, 0.0, 0.0, 0.0]},
    "timing": {"jitter_s": 4.2e-5},
    "link": {"links": {"gcs": {"rx_packets": 900, "dropped_loss": 2, "dropped_overflow": 0},
                       "api": {"rx_packets": 40, "dropped_loss": 0, "dropped_overflow": 1}}},
}


class FlyingPlane(threading.Thread):
    """An FCU's zenoh side: a 1 kHz simulated loop, paced near real time, publishing every key, an
    event every 0.5 s, and a stray non-JSON sample now and then."""

    def __init__(self, endpoint: str) -> None:
        super().__init__(daemon=True)
        config = Config()
        self.plane = ZenohPlane.open(ZenohConfig(listen=(endpoint,)), sysid=SYSID, instance=0,
                                     config=config.to_dict(), config_digest=config.digest())
        assert self.plane is not None
        self.stop = threading.Event()

    def run(self) -> None:
        step = 0
        while not self.stop.is_set():
            sim_t = step / 1000.0
            for key in PERIODIC_KEYS:
                if self.plane.due(key, sim_t):
                    self.plane.publish(key, sim_t, FIELDS[key])
            if step % 500 == 0 and self.plane.has_subscribers("events"):
                self.plane.event(sim_t, 6, f"tick {step}")
            step += 1
            self.stop.wait(0.001)  # paces the steps; a stop ends the wait at once

    def __enter__(self) -> FlyingPlane:
        self.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop.set()
        self.join(timeout=5)
        self.plane.close()


class StrayJunk(threading.Thread):
    """Another peer's non-JSON, non-UTF-8 samples under fcu/<sysid>/, every 0.1 s."""

    def __init__(self, session: zenoh.Session) -> None:
        super().__init__(daemon=True)
        self.session, self.stop = session, threading.Event()

    def run(self) -> None:
        while not self.stop.wait(0.1):
            self.session.put(f"fcu/{SYSID}/junk", b"\xff\x00 not json")

    def __enter__(self) -> StrayJunk:
        self.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop.set()
        self.join(timeout=5)


@pytest.fixture
def endpoint() -> str:
    return f"tcp/127.0.0.1:{free_tcp_port()}"


@pytest.fixture
def flying(endpoint: str) -> Iterator[FlyingPlane]:
    with FlyingPlane(endpoint) as plane:
        yield plane


def read_rows(path: Path) -> list[dict[str, str]]:
    with open(path, newline="", encoding="utf-8") as f:
        return list(csv.DictReader(f))


def test_the_flying_plane_has_a_sample_for_every_periodic_key():
    assert set(FIELDS) == set(PERIODIC_KEYS)


@pytest.mark.e2e
def test_record_for_two_seconds_has_gapless_rows_for_every_key(flying, endpoint, tmp_path, capsys):
    record = tmp_path / "sub" / "monitor.csv"
    stray_endpoint = f"tcp/127.0.0.1:{free_tcp_port()}"
    with zenoh.open(peer_config(listen=(stray_endpoint,))) as stray, StrayJunk(stray):
        started = time.monotonic()
        rc = monitor.main(["--connect", endpoint, "--connect", stray_endpoint, "--record", str(record),
                           "--duration", "2"])
    # It stops at its duration: the upper bound catches a hang, not a slow machine.
    assert rc == 0 and 2.0 <= time.monotonic() - started < 10.0
    rows = read_rows(record)
    assert list(rows[0]) == list(monitor.CSV_COLUMNS)
    by_key: dict[str, list[dict]] = {}
    for row in rows:
        by_key.setdefault(row["key"], []).append(row)
    for key, spec in KEYS.items():
        key_rows = by_key[f"fcu/{SYSID}/{key}"]
        docs = [json.loads(row["payload"]) for row in key_rows]
        assert all(row["encoding"] == f"application/json;{spec.schema}" for row in key_rows)
        assert [float(row["t_s"]) for row in key_rows] == [d["t"] for d in docs]
        seqs = [int(row["seq"]) for row in key_rows]
        assert seqs == list(range(seqs[0], seqs[0] + len(seqs))), key  # no sample lost on loopback
    # ~2 s of 100 Hz (the loop paces a little slower than real time); timing and link at 10 Hz
    assert 100 <= len(by_key[f"fcu/{SYSID}/state"]) <= 220
    assert 10 <= len(by_key[f"fcu/{SYSID}/timing"]) <= 22
    junk = {r["payload"] for r in by_key[f"fcu/{SYSID}/junk"]}
    assert junk == {"\ufffd\x00 not json"}  # recorded as received, invalid UTF-8 replaced
    out = capsys.readouterr().out
    assert f"fcu/{SYSID} alive" in out
    view = next(line for line in out.splitlines() if line.startswith(f"fcu/{SYSID} alive ") and "OFFBOARD" in line)
    for shown in ("armed", "(  1.00,   2.00,   3.00)", "|e_p| 0.0050 m", "|s_p| 0.0200", "|s_Θ| 0.0010",
                  "U_T 16.68 N", "jitter 0.042 ms", "link drops 3"):
        assert shown in view
    assert "[info] tick" in out
    assert f"fcu/{SYSID}/state: {len(by_key[f'fcu/{SYSID}/state'])} samples, 0 missing by seq" in out


@pytest.mark.e2e
def test_sigterm_ends_the_monitor_cleanly_with_the_record_flushed(flying, endpoint, tmp_path):
    record = tmp_path / "monitor.csv"
    proc = subprocess.Popen(
        [sys.executable, "-m", "gcs_tools.monitor", "--connect", endpoint, "--record", str(record)],
        cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        env={**os.environ, "PYTHONPATH": str(REPO)},
    )
    try:
        deadline = time.monotonic() + 10
        while time.monotonic() < deadline and (not record.exists() or len(read_rows(record)) < 50):
            assert proc.poll() is None, proc.communicate()
            time.sleep(0.05)
        assert len(read_rows(record)) >= 50  # flushed while running: a SIGKILL would keep these
        proc.send_signal(signal.SIGTERM)
        out, err = proc.communicate(timeout=5)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert proc.returncode == 0, err
    assert err == ""
    assert f"fcu/{SYSID}/state:" in out and "recorded" in out
    rows = read_rows(record)
    assert all(json.loads(row["payload"])["t"] == float(row["t_s"]) for row in rows)


def test_a_bad_endpoint_is_one_line_and_exit_2(capsys):
    assert monitor.main(["--connect", "nonsense", "--duration", "1"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("gcs monitor: --connect nonsense:") and err.count("\n") == 1


class _Terminal(io.StringIO):
    def isatty(self) -> bool:
        return True


@pytest.mark.e2e
def test_on_a_terminal_the_view_redraws_in_place_and_shows_null_terms_as_dashes(endpoint):
    with zenoh.open(peer_config(connect=(endpoint,))) as session:
        view = monitor.Monitor(session, SYSID, _Terminal(), None)
        try:
            vehicle = view._vehicle(str(SYSID))
            vehicle.alive = True
            vehicle.update("state", {"t": 1.0, "seq": 0, "position": [0.0, 0.0, 0.0], "mode": "AUTO.LOITER",
                                     "armed": False})
            vehicle.update("control/position", {"t": 1.0, "seq": 0, "controller": None, "e_p": None, "s_p": None})
            view.draw("header")
            view.draw("header")
        finally:
            view.undeclare()
    screen = view._out.getvalue()
    assert screen.count("\x1b[2J") == 1 and screen.count("\x1b[H") == 2  # cleared once, then redrawn in place
    line = screen.split("\x1b[H")[-1].splitlines()[1]
    assert "AUTO.LOITER" in line and "disarmed" in line and "|e_p| - m" in line and "|s_p| -" in line


def test_seq_gaps_count_the_samples_lost_between_receptions():
    vehicle = monitor.Vehicle("1")
    for seq in (0, 1, 4, 5, 9):
        vehicle.update("state", {"seq": seq})
    assert (vehicle.samples["state"], vehicle.gaps["state"]) == (5, 5)
