"""Stream scheduling on simulated time with SET_MESSAGE_INTERVAL semantics."""

from __future__ import annotations

import pytest
from pymavlink.dialects.v20 import common as mavlink2

from fcu.mavlink import px4
from fcu.mavlink.outbound import BUILDERS
from fcu.mavlink.streams import StreamScheduler

ACCEPTED = mavlink2.MAV_RESULT_ACCEPTED
DENIED = mavlink2.MAV_RESULT_DENIED
UNSUPPORTED = mavlink2.MAV_RESULT_UNSUPPORTED


def _count(scheduler: StreamScheduler, name: str, start_s: float, end_s: float, step_s: float = 0.001) -> int:
    """Run due() every step from start to end (exclusive), as the 1 kHz loop does; messages of ``name``."""
    n = 0
    steps = round((end_s - start_s) / step_s)
    for i in range(steps):
        n += scheduler.due(start_s + i * step_s).count(name)
    return n


def test_fifty_hz_over_ten_sim_seconds_is_five_hundred():
    scheduler = StreamScheduler({"ATTITUDE": 50.0, "HEARTBEAT": 1.0})
    assert abs(_count(scheduler, "ATTITUDE", 0.0, 10.0) - 500) <= 1


def test_rate_does_not_drift_when_the_loop_period_does_not_divide_the_interval():
    scheduler = StreamScheduler({"LOCAL_POSITION_NED": 30.0})  # 33.3 ms against 0.7 ms steps
    assert abs(_count(scheduler, "LOCAL_POSITION_NED", 0.0, 10.0, step_s=0.0007) - 300) <= 1


def test_no_burst_catch_up_after_a_pause():
    scheduler = StreamScheduler({"ATTITUDE": 50.0})
    _count(scheduler, "ATTITUDE", 0.0, 1.0)
    assert scheduler.due(5.0) == ["ATTITUDE"]  # one message after a 4 s stall, not 200
    assert scheduler.due(5.001) == []
    assert abs(_count(scheduler, "ATTITUDE", 5.001, 6.0) - 50) <= 1


def test_set_interval_changes_the_rate_minus_one_disables_zero_restores_default():
    scheduler = StreamScheduler({"ATTITUDE": 50.0, "HEARTBEAT": 1.0})
    assert scheduler.set_interval(mavlink2.MAVLINK_MSG_ID_ATTITUDE, 100_000) == ACCEPTED
    assert scheduler.interval_us("ATTITUDE") == 100_000
    assert abs(_count(scheduler, "ATTITUDE", 0.0, 10.0) - 100) <= 1
    assert scheduler.set_interval("ATTITUDE", -1) == ACCEPTED
    assert scheduler.interval_us("ATTITUDE") == -1 and _count(scheduler, "ATTITUDE", 10.0, 12.0) == 0
    assert scheduler.set_interval("ATTITUDE", 0) == ACCEPTED
    assert scheduler.interval_us("ATTITUDE") == 20_000
    assert abs(_count(scheduler, "ATTITUDE", 12.0, 22.0) - 500) <= 1


def test_messages_we_cannot_stream_are_unsupported_and_report_interval_zero():
    scheduler = StreamScheduler(px4.GCS_STREAM_RATES_HZ, streamable=BUILDERS)
    assert scheduler.set_interval(mavlink2.MAVLINK_MSG_ID_HIGHRES_IMU, 10_000) == UNSUPPORTED
    assert scheduler.set_interval(0xFFFFFF, 10_000) == UNSUPPORTED
    assert scheduler.set_interval(float("nan"), 10_000) == UNSUPPORTED
    assert scheduler.interval_us(mavlink2.MAVLINK_MSG_ID_HIGHRES_IMU) == 0


def test_a_streamable_message_off_by_default_can_be_switched_on_and_back_to_off():
    scheduler = StreamScheduler(px4.GCS_STREAM_RATES_HZ, streamable=BUILDERS)
    assert scheduler.interval_us("ACTUATOR_OUTPUT_STATUS") == -1
    assert scheduler.set_interval("ACTUATOR_OUTPUT_STATUS", 200_000) == ACCEPTED
    assert abs(_count(scheduler, "ACTUATOR_OUTPUT_STATUS", 0.0, 2.0) - 10) <= 1
    assert scheduler.set_interval("ACTUATOR_OUTPUT_STATUS", 0) == ACCEPTED
    assert scheduler.interval_us("ACTUATOR_OUTPUT_STATUS") == -1


def test_nonsense_intervals_are_denied_and_heartbeat_cannot_be_disabled():
    scheduler = StreamScheduler({"ATTITUDE": 50.0, "HEARTBEAT": 1.0})
    assert scheduler.set_interval("ATTITUDE", -7) == DENIED
    assert scheduler.set_interval("ATTITUDE", float("nan")) == DENIED
    assert scheduler.set_interval("HEARTBEAT", -1) == DENIED
    assert scheduler.interval_us("HEARTBEAT") == 1_000_000


def test_rates_above_the_cap_are_capped():
    scheduler = StreamScheduler({"ATTITUDE": 50.0}, max_rate_hz=200.0)
    assert scheduler.set_interval("ATTITUDE", 1) == ACCEPTED
    assert scheduler.interval_us("ATTITUDE") == 5000


def test_px4_default_tables_are_streamable_and_heartbeat_is_one_hertz():
    for table in (px4.GCS_STREAM_RATES_HZ, px4.API_STREAM_RATES_HZ):
        # MISSION_CURRENT is built by the server's mission service
        assert set(table) <= set(BUILDERS) | {"MISSION_CURRENT"} and table["MISSION_CURRENT"] == 1.0
        assert table["HEARTBEAT"] == 1.0 and table["HOME_POSITION"] == 0.5
    assert px4.GCS_STREAM_RATES_HZ["ATTITUDE"] == px4.GCS_STREAM_RATES_HZ["LOCAL_POSITION_NED"] == 50.0
    assert px4.API_STREAM_RATES_HZ["ATTITUDE"] == 100.0


def test_streams_start_at_their_start_time_and_keep_that_phase():
    # a fleet's vehicle starts its streams a few steps after the others, so their messages do not coincide
    sched = StreamScheduler({"HEARTBEAT": 1.0, "ATTITUDE": 50.0}, start_s=0.007)
    assert sched.table.next_s[sched.row] == pytest.approx(0.007)
    assert sched.due(0.001) == [] and sched.due(0.006) == []
    assert sorted(sched.due(0.007)) == ["ATTITUDE", "HEARTBEAT"]
    assert sched.due(0.026) == [] and sched.due(0.027) == ["ATTITUDE"]
    assert sched.table.next_s[sched.row] == pytest.approx(0.047)
