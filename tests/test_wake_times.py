"""The loop's wake times: the vehicles due by a time come out once each, in vehicle order, and a time
superseded by a later one neither wakes its vehicle early nor hides it."""

import math

from fcu.app.wake_times import WakeTimes


def test_the_due_vehicles_come_out_in_vehicle_order_and_once():
    w = WakeTimes([0.3, math.inf, 0.1, 0.2])
    assert w.earliest == 0.1
    assert w.pop_due(0.05) == []
    assert w.pop_due(0.25) == [2, 3]
    assert w.pop_due(0.25) == []  # once: popped, their times are unset
    assert w.earliest == 0.3
    assert w.pop_due(1.0) == [0]
    assert w.earliest == math.inf and w.pop_due(math.inf) == []


def test_a_later_time_replaces_an_earlier_one_and_lower_keeps_the_earlier():
    w = WakeTimes([0.1, 0.5])
    w.set(0, 0.4)  # the visit at 0.1 found that vehicle 0 next has something to do at 0.4
    assert w.earliest <= 0.4  # the superseded 0.1 may still be looked at: never later than the truth
    assert w.pop_due(0.2) == []
    w.lower(1, 0.45)
    w.lower(1, 0.9)  # later than what it has: no change
    assert w.pop_due(0.42) == [0]
    assert w.earliest == 0.45
    assert w.pop_due(0.46) == [1]


def test_at_once_is_minus_infinity_and_repeated_times_wake_once():
    w = WakeTimes([math.inf, math.inf])
    w.set(1, -math.inf)
    w.lower(0, 0.2)
    w.set(0, 0.2)  # the same time twice: one visit
    assert w.pop_due(0.0) == [1]
    assert w.pop_due(0.2) == [0]
    assert w.pop_due(10.0) == []
