"""`fcu run --personality ardupilot` flown by ArduCopter-style pymavlink scripts over the TCP link (as SITL's
SERIAL0 on 5760) and the UDP GCS link: modes, arming, GUIDED takeoff, targets in every frame, GUID_TIMEOUT,
LAND, disarm, parameters, streams, missions."""

from __future__ import annotations

import math
import time

import pytest
from pymavlink import mavutil, mavwp
from pymavlink.dialects.v20 import common as m

from tests.support.ports import free_tcp_port

pytestmark = pytest.mark.e2e
HOME_ALT_M = 488.0
FIRST_HEARTBEAT_S = 60.0  # generous: the machine is shared


@pytest.fixture
def ardupilot(fcu_daemon):
    """Factory: an ardupilot daemon on a free TCP port and a pymavlink TCP connection to it."""
    def start(*extra: str):
        port = free_tcp_port()
        fcu = fcu_daemon("--personality", "ardupilot", "--tcp-port", str(port), *extra, wait_heartbeat=None)
        fcu.gcs.heartbeat(timeout=FIRST_HEARTBEAT_S, what="(first one, UDP GCS link)")
        # the TCP server listens from before the loop's first HEARTBEAT: one connect must do
        conn = mavutil.mavlink_connection(f"tcp:127.0.0.1:{port}", source_system=255, source_component=190,
                                          retries=0)
        fcu.clients.append(conn)
        return fcu, conn
    return start


def latest(conn, kind: str, timeout: float = 3.0):
    """The newest message of ``kind`` after draining what the socket holds (TCP keeps everything)."""
    msg = conn.recv_match(type=kind, blocking=True, timeout=timeout)
    while (newer := conn.recv_match(type=kind, blocking=False)) is not None:
        msg = newer
    assert msg is not None, f"no {kind} within {timeout} s"
    return msg


def wait_until(conn, kind: str, condition, timeout: float, what: str):
    end = time.monotonic() + timeout
    last = None
    while time.monotonic() < end:
        msg = conn.recv_match(type=kind, blocking=True, timeout=0.5)
        if msg is not None:
            last = msg
            if condition(msg):
                return msg
    raise AssertionError(f"{what}: not within {timeout} s (last {last})")


def ack(conn, command: int, timeout: float = 3.0) -> int:
    msg = wait_until(conn, "COMMAND_ACK", lambda a: a.command == command, timeout, f"ACK of {command}")
    return msg.result


def takeoff(conn, altitude: float = 3.0) -> None:
    conn.mav.request_data_stream_send(conn.target_system, conn.target_component, m.MAV_DATA_STREAM_ALL, 10, 1)
    conn.set_mode("GUIDED")
    assert ack(conn, m.MAV_CMD_DO_SET_MODE) == m.MAV_RESULT_ACCEPTED
    conn.arducopter_arm()
    assert ack(conn, m.MAV_CMD_COMPONENT_ARM_DISARM) == m.MAV_RESULT_ACCEPTED
    conn.motors_armed_wait()
    conn.mav.command_long_send(conn.target_system, conn.target_component, m.MAV_CMD_NAV_TAKEOFF, 0,
                               0, 0, 0, 0, 0, 0, altitude)
    assert ack(conn, m.MAV_CMD_NAV_TAKEOFF) == m.MAV_RESULT_ACCEPTED
    wait_until(conn, "GLOBAL_POSITION_INT", lambda p: p.relative_alt > (altitude - 0.15) * 1e3, 30.0, "takeoff")


def test_heartbeat_modes_and_copter_answers_over_tcp(ardupilot):
    fcu, conn = ardupilot()
    hb = conn.wait_heartbeat(timeout=10)
    assert (hb.autopilot, hb.type) == (m.MAV_AUTOPILOT_ARDUPILOTMEGA, m.MAV_TYPE_QUADROTOR)
    assert conn.flightmode == "STABILIZE" and hb.base_mode & m.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
    assert {"GUIDED", "LOITER", "AUTO", "RTL", "LAND", "BRAKE"} <= set(conn.mode_mapping())
    # Copter streams nothing but HEARTBEAT until asked (every SRn_* is 0)
    assert conn.recv_match(type="ATTITUDE", blocking=True, timeout=1.5) is None
    conn.mav.request_data_stream_send(1, 0, m.MAV_DATA_STREAM_EXTRA1, 20, 1)
    assert conn.recv_match(type="ATTITUDE", blocking=True, timeout=3) is not None
    conn.mav.param_request_read_send(1, 0, b"SR0_EXTRA1", -1)
    value = wait_until(conn, "PARAM_VALUE", lambda v: v.param_id == "SR0_EXTRA1", 3.0, "SR0_EXTRA1")
    assert value.param_value == 20.0
    # NAV_TAKEOFF outside GUIDED, and arming in a mode that is not armable: FAILED with ArduPilot's words
    conn.mav.command_long_send(1, 0, m.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 0, 3)
    assert ack(conn, m.MAV_CMD_NAV_TAKEOFF) == m.MAV_RESULT_FAILED
    conn.set_mode("RTL")
    assert ack(conn, m.MAV_CMD_DO_SET_MODE) == m.MAV_RESULT_ACCEPTED
    conn.arducopter_arm()
    texts, result = [], None
    end = time.monotonic() + 3.0
    while result is None and time.monotonic() < end:
        msg = conn.recv_match(type=["COMMAND_ACK", "STATUSTEXT"], blocking=True, timeout=0.5)
        if msg is not None and msg.get_type() == "STATUSTEXT":
            texts.append(msg.text)
        elif msg is not None and msg.command == m.MAV_CMD_COMPONENT_ARM_DISARM:
            result = msg.result
    assert result == m.MAV_RESULT_FAILED
    assert "Arm: RTL mode not armable" in texts


def test_parameters_are_c_cast_in_arducopter_units(ardupilot):
    fcu, conn = ardupilot()
    conn.wait_heartbeat(timeout=10)
    conn.mav.param_request_read_send(1, 0, b"WPNAV_SPEED", -1)
    v = wait_until(conn, "PARAM_VALUE", lambda p: p.param_id == "WPNAV_SPEED", 3.0, "WPNAV_SPEED")
    assert v.param_value == 500.0  # cm/s: the config's 5 m/s cruise
    conn.mav.param_set_send(1, 0, b"ANGLE_MAX", 3000, m.MAV_PARAM_TYPE_INT16)
    v = wait_until(conn, "PARAM_VALUE", lambda p: p.param_id == "ANGLE_MAX", 3.0, "ANGLE_MAX echo")
    assert (v.param_value, v.param_type) == (3000.0, m.MAV_PARAM_TYPE_INT32)  # the value itself, not its bits
    conn.mav.param_request_read_send(1, 0, b"NO_SUCH_PARAM", -1)
    assert conn.recv_match(type=["PARAM_VALUE", "PARAM_ERROR"], blocking=True, timeout=1.0) is None
    conn.mav.param_request_list_send(1, 0)
    seen = set()
    end = time.monotonic() + 10
    while time.monotonic() < end:
        p = conn.recv_match(type="PARAM_VALUE", blocking=True, timeout=1.0)
        if p is not None:
            seen.add(p.param_index)
            if len(seen) == p.param_count:
                break
    assert {"GUID_TIMEOUT", "DISARM_DELAY", "RTL_ALT", "FENCE_RADIUS"} <= set(conn.params)
    assert len(seen) == len(conn.params)


def test_guided_takeoff_targets_in_every_frame_timeout_land_and_disarm(ardupilot):
    fcu, conn = ardupilot("--speed-factor", "2")
    conn.wait_heartbeat(timeout=10)
    takeoff(conn, 3.0)
    assert conn.flightmode == "GUIDED"
    pos_only = 0b110111111000
    vel_only = 0b110111000111
    send = conn.mav.set_position_target_local_ned_send
    # LOCAL_NED position: persists
    send(0, 1, 0, m.MAV_FRAME_LOCAL_NED, pos_only, 2.0, 0.0, -3.0, 0, 0, 0, 0, 0, 0, 0, 0)
    wait_until(conn, "LOCAL_POSITION_NED", lambda p: math.dist((p.x, p.y, p.z), (2, 0, -3)) < 0.1, 20, "LOCAL_NED")
    # LOCAL_OFFSET_NED: 1 m east of here
    send(0, 1, 0, m.MAV_FRAME_LOCAL_OFFSET_NED, pos_only, 0.0, 1.0, 0.0, 0, 0, 0, 0, 0, 0, 0, 0)
    wait_until(conn, "LOCAL_POSITION_NED", lambda p: math.dist((p.x, p.y, p.z), (2, 1, -3)) < 0.1, 20, "OFFSET")
    # BODY_OFFSET_NED: 1 m forward, facing north: 1 m north
    send(0, 1, 0, m.MAV_FRAME_BODY_OFFSET_NED, pos_only, 1.0, 0.0, 0.0, 0, 0, 0, 0, 0, 0, 0, 0)
    wait_until(conn, "LOCAL_POSITION_NED", lambda p: math.dist((p.x, p.y, p.z), (3, 1, -3)) < 0.1, 20, "BODY")
    # GLOBAL_RELATIVE_ALT_INT: back above home at 4 m
    conn.mav.set_position_target_global_int_send(0, 1, 0, m.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, pos_only,
                                                 473977420, 85455940, 4.0, 0, 0, 0, 0, 0, 0, 0, 0)  # home
    wait_until(conn, "LOCAL_POSITION_NED", lambda p: math.dist((p.x, p.y, p.z), (0, 0, -4)) < 0.15, 20, "GLOBAL")
    # BODY_NED velocity 1 m/s forward: moves, then stops after GUID_TIMEOUT (3 s, wall clock)
    start = latest(conn, "LOCAL_POSITION_NED")
    send(0, 1, 0, m.MAV_FRAME_BODY_NED, vel_only, 0, 0, 0, 1.0, 0, 0, 0, 0, 0, 0, 0)
    sent = time.monotonic()
    wait_until(conn, "LOCAL_POSITION_NED", lambda p: p.vx > 0.8, 10, "velocity target")
    wait_until(conn, "LOCAL_POSITION_NED", lambda p: time.monotonic() - sent > 3.5 and abs(p.vx) < 0.05, 15,
               "stop after GUID_TIMEOUT")
    stopped = latest(conn, "LOCAL_POSITION_NED")
    assert stopped.x - start.x > 2.0  # it flew for about 3 s
    later = wait_until(conn, "LOCAL_POSITION_NED", lambda p: p.time_boot_ms >= stopped.time_boot_ms + 1000, 10,
                       "a simulated second later")
    assert abs(later.x - stopped.x) < 0.1  # and holds there
    conn.set_mode("LAND")
    assert ack(conn, m.MAV_CMD_DO_SET_MODE) == m.MAV_RESULT_ACCEPTED
    conn.motors_disarmed_wait()
    assert conn.flightmode == "LAND"  # ArduCopter keeps its mode after the disarm


def test_udp_gcs_link_flies_too(ardupilot):
    fcu, conn = ardupilot("--speed-factor", "2")
    client = fcu.gcs  # listening where the daemon's UDP GCS link sends
    hb = client.heartbeat(timeout=5)
    assert hb.autopilot == m.MAV_AUTOPILOT_ARDUPILOTMEGA
    client.conn.mav.request_data_stream_send(1, 0, m.MAV_DATA_STREAM_POSITION, 10, 1)
    client.wait_for("GLOBAL_POSITION_INT", timeout=5)
    assert client.command(m.MAV_CMD_DO_SET_MODE, 1, 4)[0] == m.MAV_RESULT_ACCEPTED
    assert client.command(m.MAV_CMD_COMPONENT_ARM_DISARM, 1)[0] == m.MAV_RESULT_ACCEPTED
    assert client.command(m.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 2.0)[0] == m.MAV_RESULT_ACCEPTED
    client.wait_for("GLOBAL_POSITION_INT", lambda p: p.relative_alt > 1.85e3, timeout=30, what="at 2 m")
    assert client.command(m.MAV_CMD_NAV_LAND)[0] == m.MAV_RESULT_ACCEPTED
    client.heartbeat(lambda h: not h.base_mode & m.MAV_MODE_FLAG_SAFETY_ARMED, timeout=30, what="disarmed")


def test_mission_round_trip_home_is_item_0_and_auto_flies_it(ardupilot):
    fcu, conn = ardupilot("--speed-factor", "2")
    conn.wait_heartbeat(timeout=10)
    wp = mavwp.MAVWPLoader()
    lat0, lon0 = 47.397742, 8.545594
    items = [(m.MAV_CMD_NAV_WAYPOINT, m.MAV_FRAME_GLOBAL, lat0, lon0, HOME_ALT_M),  # home, as MAVProxy sends it
             (m.MAV_CMD_NAV_TAKEOFF, m.MAV_FRAME_GLOBAL_RELATIVE_ALT, 0, 0, 3.0),
             (m.MAV_CMD_NAV_WAYPOINT, m.MAV_FRAME_GLOBAL_RELATIVE_ALT, lat0 + 4e-5, lon0, 3.0),
             (m.MAV_CMD_NAV_LAND, m.MAV_FRAME_GLOBAL_RELATIVE_ALT, 0, 0, 0)]
    for seq, (cmd, frame, lat, lon, alt) in enumerate(items):
        wp.add(m.MAVLink_mission_item_int_message(1, 0, seq, frame, cmd, 0, 1, 0, 0, 0, 0, round(lat * 1e7),
                                                  round(lon * 1e7), alt))
    conn.mav.mission_count_send(1, 0, wp.count())
    for _ in range(wp.count()):
        req = wait_until(conn, ["MISSION_REQUEST_INT", "MISSION_REQUEST"], lambda r: True, 3, "request")
        conn.mav.send(wp.wp(req.seq))
    result = wait_until(conn, "MISSION_ACK", lambda a: True, 3, "upload ACK")
    assert result.type == m.MAV_MISSION_ACCEPTED
    conn.mav.mission_request_list_send(1, 0)
    assert wait_until(conn, "MISSION_COUNT", lambda c: True, 3, "count").count == 4
    conn.mav.mission_request_int_send(1, 0, 0)
    home = wait_until(conn, "MISSION_ITEM_INT", lambda i: i.seq == 0, 3, "item 0")
    assert (home.x, home.y, home.z) == (round(lat0 * 1e7), round(lon0 * 1e7), HOME_ALT_M)
    conn.mav.request_data_stream_send(1, 0, m.MAV_DATA_STREAM_ALL, 10, 1)
    conn.set_mode("GUIDED")
    conn.arducopter_arm()
    conn.motors_armed_wait()
    conn.set_mode("AUTO")
    assert ack(conn, m.MAV_CMD_DO_SET_MODE) == m.MAV_RESULT_ACCEPTED
    reached = set()
    end = time.monotonic() + 60
    while len(reached) < 3 and time.monotonic() < end:
        msg = conn.recv_match(type="MISSION_ITEM_REACHED", blocking=True, timeout=1)
        if msg is not None:
            reached.add(msg.seq)
    assert reached == {1, 2, 3}
    conn.motors_disarmed_wait()
    p = latest(conn, "LOCAL_POSITION_NED")
    assert math.hypot(p.x - 4.45, p.y) < 0.5 and p.z > -0.2  # landed at the last waypoint (4e-5 deg = 4.45 m)
    conn.mav.mission_clear_all_send(1, 0)
    assert wait_until(conn, "MISSION_ACK", lambda a: True, 3, "clear ACK").type == m.MAV_MISSION_ACCEPTED
    conn.mav.mission_request_list_send(1, 0)
    assert wait_until(conn, "MISSION_COUNT", lambda c: True, 3, "count").count == 1  # home only
