"""`fcu run` as a process, spoken to over loopback UDP with pymavlink: identity, commands, parameters,
streams, requests and start-up errors."""

from __future__ import annotations

import math
import socket
import struct
import subprocess
import time

import pytest
from pymavlink.dialects.v20 import common as mavlink2

from tests.support.daemon import DaemonProcess, fcu_run_command
from tests.support.flight import enter_offboard_hover
from tests.support.mavclient import FCU_COMPID, FCU_SYSID, MavClient, is_armed, mode_name, setpoint
from tests.support.ports import free_udp_port

pytestmark = pytest.mark.e2e
R = mavlink2
START_TIMEOUT_S = 30.0  # a bounded wait, not a speed claim: a loaded machine imports slowly
ACK_DEADLINE_S = 0.5  # every command is acknowledged within 0.5 s, of the FCU's simulated time
HOME_LAT_E7, HOME_LON_E7 = 473977420, 85455940  # the default home, PX4 SITL's


def measure_rate(client: MavClient, kind: str, sim_window_s: float, timeout: float = 10.0) -> float:
    """Messages of ``kind`` per simulated second, counted by their time_boot_ms over ``sim_window_s``.
    What sat in the socket buffer is dropped first, so the window holds only fresh, unthrottled traffic."""
    for _ in client.messages(0.0):
        pass
    fresh = client.wait_for(("ATTITUDE", "LOCAL_POSITION_NED", "ATTITUDE_QUATERNION", "GLOBAL_POSITION_INT"),
                            timeout=2.0, what="after draining the socket")
    start = fresh.time_boot_ms * 1e-3 + 0.05
    stamps: list[int] = []
    deadline = time.monotonic() + timeout
    for msg in client.messages(timeout):
        if msg.get_type() == kind and start <= msg.time_boot_ms * 1e-3 < start + sim_window_s:
            stamps.append(msg.time_boot_ms)
        if client.sim_t >= start + sim_window_s + 0.05 or time.monotonic() > deadline:
            break
    if client.sim_t < start + sim_window_s:
        client.fail(f"simulated time did not reach {start + sim_window_s:.2f} s while measuring {kind}")
    return len(stamps) / sim_window_s


# ------------------------------------------------------------------------- identity


def test_first_heartbeat_says_px4_quadrotor_autopilot(fcu_daemon):
    fcu: DaemonProcess = fcu_daemon(wait_heartbeat=None)
    hb = fcu.api.heartbeat(timeout=START_TIMEOUT_S, what="(the first)")
    assert hb.autopilot == R.MAV_AUTOPILOT_PX4
    assert hb.type == R.MAV_TYPE_QUADROTOR
    assert (hb.get_srcSystem(), hb.get_srcComponent()) == (FCU_SYSID, FCU_COMPID)
    assert hb.get_msgbuf()[0] == 0xFD, "MAVLink 2 out"
    assert hb.base_mode & R.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
    assert not is_armed(hb)
    assert mode_name(hb) in ("HOLD", "POSCTL"), "disarmed on the ground: a mode pymavlink can name"
    assert hb.system_status == R.MAV_STATE_STANDBY
    # The GCS link streams too, from its own port.
    gcs_hb = fcu.gcs.heartbeat(timeout=2.0)
    assert gcs_hb.autopilot == R.MAV_AUTOPILOT_PX4
    assert fcu.gcs.conn.clients == {("127.0.0.1", fcu.ports["gcs_local"])}, "sent from --gcs-local-port"
    assert fcu.api.conn.clients == {("127.0.0.1", fcu.ports["api_local"])}, "sent from --api-local-port"


def test_on_a_fresh_clone_the_first_heartbeat_does_not_wait_for_the_kernel_compile(fcu_daemon, tmp_path,
                                                                                   monkeypatch):
    cache = tmp_path / "numba-cache"  # empty, as after an install: the kernel must be compiled
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(cache))
    fcu = fcu_daemon(wait_heartbeat=None)
    fcu.api.heartbeat(timeout=START_TIMEOUT_S, what="(the first)")
    # numba writes the cache index when the compile ends: not yet, so the heartbeat did not wait for it.
    assert not list(cache.rglob("*.nbi")), "the first HEARTBEAT came only after the kernel was compiled"
    sim_at_heartbeat = fcu.api.fresh_sim_t()  # the HEARTBEAT has no time stamp: the next message's
    for _ in fcu.api.messages_sim(1.0, timeout=20.0):
        pass
    # The compile takes tens of seconds of CPU: the loop flew on through a simulated second of it, interpreted.
    # (The swap to the compiled kernel once it is ready: tests/test_compiling.py.)
    assert fcu.api.sim_t >= sim_at_heartbeat + 1.0, "the loop stopped while the kernel compiled"
    assert not list(cache.rglob("*.nbi")), "the compile ended already: this test showed nothing"
    assert fcu.proc.poll() is None and not is_armed(fcu.api.heartbeat(timeout=5.0)), fcu.diagnose()


def test_starts_on_the_ground_at_home(fcu_daemon):
    fcu = fcu_daemon()
    pos = fcu.api.wait_for("LOCAL_POSITION_NED", timeout=2.0)
    assert math.dist((pos.x, pos.y, pos.z), (0.0, 0.0, 0.0)) < 0.02
    state = fcu.api.wait_for("EXTENDED_SYS_STATE", timeout=2.0)
    assert state.landed_state == R.MAV_LANDED_STATE_ON_GROUND
    gpos = fcu.api.wait_for("GLOBAL_POSITION_INT", timeout=2.0)
    assert abs(gpos.lat - HOME_LAT_E7) <= 2 and abs(gpos.lon - HOME_LON_E7) <= 2
    assert abs(gpos.relative_alt) < 20


# ------------------------------------------------------------------------- commands


def test_arm_is_accepted_repeats_are_harmless_and_disarm_works(fcu_daemon):
    fcu = fcu_daemon()
    nan = math.nan
    result, latency = fcu.api.command(R.MAV_CMD_COMPONENT_ARM_DISARM, 1, nan, nan, nan, nan, nan, nan)
    assert result == R.MAV_RESULT_ACCEPTED and latency < 0.5
    hb = fcu.api.heartbeat(is_armed, timeout=2.0, what="armed")
    assert hb.system_status == R.MAV_STATE_ACTIVE
    assert fcu.api.arm() == R.MAV_RESULT_ACCEPTED  # again: harmless
    result, _ = fcu.api.command(R.MAV_CMD_COMPONENT_ARM_DISARM, 0)
    assert result == R.MAV_RESULT_ACCEPTED
    fcu.api.heartbeat(lambda m: not is_armed(m), timeout=2.0, what="disarmed")


@pytest.mark.parametrize("use_int", [False, True], ids=["COMMAND_LONG", "COMMAND_INT"])
def test_unknown_command_is_unsupported_within_half_a_second(fcu_daemon, use_int):
    fcu = fcu_daemon()
    result, latency = fcu.api.command(R.MAV_CMD_USER_1, 1, 2, 3, use_int=use_int)
    assert result == R.MAV_RESULT_UNSUPPORTED
    assert latency < ACK_DEADLINE_S


def test_takeoff_to_mis_takeoff_alt_then_hold_then_land_and_disarm(fcu_daemon):
    fcu = fcu_daemon("--speed-factor", "2")  # every bound below is in simulated time
    api = fcu.api
    assert api.param_set("COM_DISARM_LAND", 0.5) == pytest.approx(0.5)
    assert api.arm() == R.MAV_RESULT_ACCEPTED
    nan = math.nan
    result, latency = api.command(R.MAV_CMD_NAV_TAKEOFF, *[nan] * 7)  # MAVSDK sends all NaN: defaults
    assert result == R.MAV_RESULT_ACCEPTED and latency < ACK_DEADLINE_S
    api.wait_for("EXTENDED_SYS_STATE", lambda m: m.landed_state in (R.MAV_LANDED_STATE_TAKEOFF,
                                                                     R.MAV_LANDED_STATE_IN_AIR), timeout=5.0)
    api.wait_for("LOCAL_POSITION_NED", lambda m: abs(m.z + 2.5) < 0.1 and abs(m.vz) < 0.1, timeout=15.0,
                 what="at the takeoff altitude, 2.5 m up")
    hb = api.wait_mode("HOLD", timeout=5.0, armed=True)
    assert is_armed(hb)
    pos = api.wait_for("LOCAL_POSITION_NED", timeout=1.0)
    assert math.hypot(pos.x, pos.y) < 0.1, "straight up"
    api.wait_sim(1.0, timeout=5.0)
    pos = api.wait_for("LOCAL_POSITION_NED", timeout=1.0)
    assert abs(pos.z + 2.5) < 0.1, "hold keeps the altitude"

    result, latency = api.command(R.MAV_CMD_NAV_LAND, *[nan] * 7)
    assert result == R.MAV_RESULT_ACCEPTED and latency < ACK_DEADLINE_S
    api.wait_mode("LAND", timeout=2.0)
    api.wait_for("LOCAL_POSITION_NED", lambda m: m.vz > 0.2, timeout=5.0, what="descending")
    api.wait_for("EXTENDED_SYS_STATE", lambda m: m.landed_state == R.MAV_LANDED_STATE_ON_GROUND, timeout=15.0)
    api.heartbeat(lambda m: not is_armed(m), timeout=6.0, what="disarmed after touchdown")
    pos = api.wait_for("LOCAL_POSITION_NED", timeout=1.0)
    assert abs(pos.z) < 0.05 and math.hypot(pos.x, pos.y) < 0.15


# ------------------------------------------------------------------------- parameters


def _param_list(client: MavClient, timeout: float = 5.0) -> dict[str, tuple[int, float, int, int]]:
    """PARAM_REQUEST_LIST -> {name: (index, value, type, count)}; every index must arrive.  PX4's
    _HASH_CHECK (index -1, sent first) is not a parameter: it is left out."""
    client.conn.mav.param_request_list_send(FCU_SYSID, FCU_COMPID)
    params: dict[str, tuple[int, float, int, int]] = {}
    count = None
    until = time.monotonic() + timeout
    for msg in client.messages(timeout):
        if msg.get_type() == "PARAM_VALUE" and msg.param_id != "_HASH_CHECK":
            params[msg.param_id] = (msg.param_index, msg.param_value, msg.param_type, msg.param_count)
            count = msg.param_count
            if len(params) == count:
                return params
        if time.monotonic() > until:
            break
    client.fail(f"PARAM_REQUEST_LIST: {len(params)} of {count} parameters arrived")


def test_param_list_read_by_name_and_index_and_set_with_echo(fcu_daemon):
    fcu = fcu_daemon()
    api = fcu.api
    params = _param_list(api)
    assert sorted(i for i, *_ in params.values()) == list(range(len(params)))
    assert all(len(name) <= 16 for name in params)
    for name in ("IFT_P_K1", "IFT_P_K3", "IFT_A_K3", "DLY_INPUT_S", "MPC_XY_VEL_MAX", "COM_OF_LOSS_T",
                 "COM_FAIL_ACT_T", "MIS_TAKEOFF_ALT"):
        assert name in params, name
    assert params["COM_OF_LOSS_T"][1] == pytest.approx(1.0)
    assert params["MIS_TAKEOFF_ALT"][1] == pytest.approx(2.5)
    index, value, ptype, _ = params["CTL_TYPE"]
    assert ptype == R.MAV_PARAM_TYPE_INT32
    assert struct.unpack("<i", struct.pack("<f", value))[0] == 0, "int32 sent bytewise, the PX4 way"

    by_name = api.param_read("IFT_P_K3")
    assert by_name.param_value == pytest.approx(params["IFT_P_K3"][1])
    by_index = api.param_read(index=params["IFT_P_K3"][0])
    assert by_index.param_id == "IFT_P_K3"

    assert api.param_set("COM_OF_LOSS_T", 2.0) == pytest.approx(2.0)
    assert api.param_read("COM_OF_LOSS_T").param_value == pytest.approx(2.0)
    # Out of range: refused, the echo keeps the old value, and a STATUSTEXT says why.
    seen = len(api.statustexts)
    assert api.param_set("COM_OF_LOSS_T", -5.0) == pytest.approx(2.0)
    api.wait_for("STATUSTEXT", lambda m: "COM_OF_LOSS_T" in m.text, timeout=1.0)
    assert len(api.statustexts) > seen


def _tracking_error_of_step(client: MavClient, north_m: float, sim_window_s: float = 4.0) -> float:
    """Largest distance (m) between the vehicle and the reference it tracks (POSITION_TARGET_LOCAL_NED at
    the nearest time_boot_ms, within 10 ms) over ``sim_window_s`` after a step of the setpoint to ``north_m``."""
    client.stream(setpoint(position=(north_m, 0.0, -2.0), yaw=0.0))
    positions: dict[int, tuple[float, float, float]] = {}
    targets: dict[int, tuple[float, float, float]] = {}
    until = client.sim_t + sim_window_s
    for msg in client.messages(3.0 * sim_window_s + 5.0):
        if msg.get_type() == "LOCAL_POSITION_NED":
            positions[msg.time_boot_ms] = (msg.x, msg.y, msg.z)
        elif msg.get_type() == "POSITION_TARGET_LOCAL_NED":
            targets[msg.time_boot_ms] = (msg.x, msg.y, msg.z)
        if client.sim_t > until:
            break
    stamps = sorted(targets)
    errors = []
    for t, p in positions.items():
        nearest = min(stamps, key=lambda s: abs(s - t), default=None)
        if nearest is not None and abs(nearest - t) <= 10:
            errors.append(math.dist(p, targets[nearest]))
    if len(errors) < 0.5 * sim_window_s * 50:
        client.fail(f"only {len(errors)} position/target pairs over the step")
    return max(errors)


def test_a_changed_gain_changes_the_response(fcu_daemon):
    """IFT_P_K3, the position loop's reaching gain, set from 5 to 0.5 in flight: the same 1 m step (shaped by
    the reference filter) is tracked several times less closely, from the next step on."""
    fcu = fcu_daemon("--speed-factor", "2")  # the error pairs a position with the target of its own time_boot_ms
    api = fcu.api
    for message in (R.MAVLINK_MSG_ID_LOCAL_POSITION_NED, R.MAVLINK_MSG_ID_POSITION_TARGET_LOCAL_NED):
        assert api.set_message_interval(message, 20_000) == R.MAV_RESULT_ACCEPTED  # both at 50 Hz
    enter_offboard_hover(api)
    assert api.param_read("IFT_P_K3").param_value == pytest.approx(5.0)
    stiff = _tracking_error_of_step(api, 1.0)
    assert api.param_set("IFT_P_K3", 0.5) == pytest.approx(0.5)
    soft = _tracking_error_of_step(api, 0.0)
    assert stiff < 0.06, f"{stiff:.3f} m off the reference with k3 = 5"
    assert soft > 3.0 * stiff, f"{stiff:.3f} m with k3 = 5, {soft:.3f} m with k3 = 0.5"


# ------------------------------------------------------------------------- streams and requests


def test_set_message_interval_changes_the_measured_attitude_rate(fcu_daemon):
    fcu = fcu_daemon()
    api = fcu.api
    assert measure_rate(api, "ATTITUDE", 1.0) == pytest.approx(100.0, rel=0.05), "API link default: 100 Hz"
    assert api.set_message_interval(R.MAVLINK_MSG_ID_ATTITUDE, 40_000) == R.MAV_RESULT_ACCEPTED
    assert measure_rate(api, "ATTITUDE", 2.0) == pytest.approx(25.0, rel=0.05)
    assert api.set_message_interval(R.MAVLINK_MSG_ID_ATTITUDE, -1) == R.MAV_RESULT_ACCEPTED  # off
    assert measure_rate(api, "ATTITUDE", 1.0) == 0.0
    assert api.set_message_interval(R.MAVLINK_MSG_ID_ATTITUDE, 0) == R.MAV_RESULT_ACCEPTED  # default again
    assert measure_rate(api, "ATTITUDE", 1.0) == pytest.approx(100.0, rel=0.05)
    # Intervals are per link: the GCS link kept its 50 Hz all along.
    assert measure_rate(fcu.gcs, "ATTITUDE", 1.0) == pytest.approx(50.0, rel=0.05)


def test_request_message_returns_autopilot_version_and_home_position(fcu_daemon):
    fcu = fcu_daemon()
    api = fcu.api
    # Stop the HOME_POSITION stream, so what arrives is the answer to the request.
    assert api.set_message_interval(R.MAVLINK_MSG_ID_HOME_POSITION, -1) == R.MAV_RESULT_ACCEPTED
    for _ in api.messages(0.1):
        pass

    start = api.fresh_sim_t()
    api.conn.mav.command_long_send(FCU_SYSID, FCU_COMPID, R.MAV_CMD_REQUEST_MESSAGE, 0,
                                   R.MAVLINK_MSG_ID_AUTOPILOT_VERSION, 0, 0, 0, 0, 0, 0)
    version = api.wait_for("AUTOPILOT_VERSION", timeout=5.0)
    assert api.sim_t - start < ACK_DEADLINE_S
    for bit in (R.MAV_PROTOCOL_CAPABILITY_MAVLINK2, R.MAV_PROTOCOL_CAPABILITY_COMMAND_INT,
                R.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE,
                R.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED):
        assert version.capabilities & bit, bit
    assert version.flight_sw_version >> 24 == 1, "a PX4 1.x version, so clients take their PX4 paths"
    ack = api.wait_for("COMMAND_ACK", lambda m: m.command == R.MAV_CMD_REQUEST_MESSAGE, timeout=1.0)
    assert ack.result == R.MAV_RESULT_ACCEPTED

    api.last.pop("HOME_POSITION", None)
    start = api.fresh_sim_t()
    result, _ = api.command(R.MAV_CMD_REQUEST_MESSAGE, R.MAVLINK_MSG_ID_HOME_POSITION)
    assert result == R.MAV_RESULT_ACCEPTED
    home = api.last.get("HOME_POSITION") or api.wait_for("HOME_POSITION", timeout=5.0)
    assert api.sim_t - start < ACK_DEADLINE_S
    assert abs(home.latitude - HOME_LAT_E7) <= 2 and abs(home.longitude - HOME_LON_E7) <= 2
    assert home.altitude == 488_000
    assert (home.x, home.y, home.z) == (0.0, 0.0, 0.0)

    # The legacy request (MAVSDK's fallback) works as well.
    api.last.pop("AUTOPILOT_VERSION")
    result, _ = api.command(R.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES, 1)
    assert result == R.MAV_RESULT_ACCEPTED
    assert api.last.get("AUTOPILOT_VERSION") or api.wait_for("AUTOPILOT_VERSION", timeout=1.0)


# ------------------------------------------------------------------------- start-up errors


@pytest.mark.parametrize("link", ["gcs", "api"])
def test_port_in_use_exits_2_with_one_line(fcu_daemon, link):
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as squatter:
        squatter.bind(("0.0.0.0", 0))
        port = squatter.getsockname()[1]
        fcu = fcu_daemon(f"--{link}-local-port", str(port), wait_heartbeat=None)
        try:
            code = fcu.proc.wait(15.0)
        except subprocess.TimeoutExpired:
            fcu.api.fail(f"still running with its {link} port {port} taken")
    lines = [line for line in fcu.stderr_text().splitlines() if line.strip()]
    assert code == 2
    assert len(lines) == 1, lines
    assert str(port) in lines[0] and "in use" in lines[0]


def test_bad_option_exits_2_with_one_line():
    port = free_udp_port()
    proc = subprocess.run(fcu_run_command("--no-zenoh", "--api-local-port", str(port), "--speed-factor", "fast"),
                          capture_output=True, text=True, timeout=30)
    lines = [line for line in proc.stderr.splitlines() if line.strip()]
    assert proc.returncode == 2
    assert len(lines) == 1 and "speed-factor" in lines[0], lines
