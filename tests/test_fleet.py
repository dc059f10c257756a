"""The fleet: N autopilots in one kernel call per step fly as each would alone, fault alone, and leave
Python alone while nothing happens to them."""

from pathlib import Path

import numpy as np
import pytest

from fcu.autopilot.autopilot import Autopilot
from fcu.autopilot.fleet import Fleet
from fcu.autopilot.modes import Mode
from fcu.autopilot.setpoint import OffboardTarget
from fcu.config import Config, with_override
from tests.support.autopilot_flights import flights, fly, rules_of

# Recorded with the per-vehicle Python autopilot (see tests/support/autopilot_flights.py): four 45 s
# flights, every 10th step: reference, position, quaternion, mode, armed, failsafe, battery; and
# every event with its step.  The reference filter now runs compiled, where x**3 is a product rather
# than pow(): positions agree to a few 1e-13 m, hence the tolerance.
RECORDED = np.load(Path(__file__).parent / "data" / "autopilot_flights.npz")
FLIGHTS = {name: (cfg, rules, script) for name, cfg, rules, script in flights()}


def _assert_recorded(name, rows, events):
    np.testing.assert_allclose(rows[::10], RECORDED[f"{name}_rows"], rtol=0.0, atol=1e-11)
    assert [text for _, text in events] == list(RECORDED[f"{name}_event_texts"])
    assert [k for k, _ in events] == list(RECORDED[f"{name}_event_steps"])


@pytest.mark.parametrize("name", FLIGHTS)
def test_an_autopilot_flies_the_recorded_flight_of_the_per_vehicle_autopilot(name):
    cfg, rules, script = FLIGHTS[name]
    ap = Autopilot(cfg, sysid=1, rules=rules_of(rules))
    _assert_recorded(name, *fly(ap.step, ap, script))


def test_a_vehicle_of_a_fleet_flies_as_it_would_alone_while_the_others_do_their_own():
    cfg = Config()
    fleet = Fleet([cfg, cfg, with_override(cfg, "limits.xy_vel_max_m_s", 2.0)], [1, 2, 3])
    scripted, other = fleet.autopilots[1], fleet.autopilots[2]
    other.arm(False, 0.0)
    other.takeoff(4.0, 0.0)
    _assert_recorded("main", *fly(fleet.step, scripted, FLIGHTS["main"][2]))
    idle = fleet.autopilots[0]
    assert not idle.modes.armed and idle.core.plant.landed and idle.core.plant.z == 0.0
    assert other.mode == Mode.HOLD and other.core.plant.z == pytest.approx(4.0, abs=0.05)


def test_a_diverging_vehicle_lands_or_disarms_alone():
    cfg = Config()
    bad = with_override(cfg, "delay.input_delay_s", 0.25)  # beyond the controller's margin: diverges
    fleet = Fleet([cfg, bad, cfg], [1, 2, 3])
    for ap in fleet.autopilots:
        ap.arm(False, 0.0)
        ap.takeoff(2.0, 0.0)
    said = {i: [] for i in range(3)}
    for _ in range(20000):
        fleet.step(fleet.t)
        for i in fleet.take_noted():
            said[i] += [e.text for e in fleet.autopilots[i].snapshot.events]
    assert fleet.autopilots[1].faults > 0 and any("Failsafe" in text for text in said[1])
    for i in (0, 2):
        ap = fleet.autopilots[i]
        assert ap.faults == 0 and ap.modes.armed and ap.mode == Mode.HOLD
        assert ap.core.plant.z == pytest.approx(2.0, abs=0.05)
        assert not any("Failsafe" in text for text in said[i])


def test_a_hovering_fleet_runs_no_mode_logic_step_by_step(monkeypatch):
    fleet = Fleet([Config()] * 10, list(range(1, 11)))
    for ap in fleet.autopilots:
        ap.arm(False, 0.0)
        ap.takeoff(2.0, 0.0)
    for _ in range(4000):  # the climbs, the takeoffs completed
        fleet.step(fleet.t)
    assert {ap.mode for ap in fleet.autopilots} == {Mode.HOLD}
    updates = []
    monkeypatch.setattr(Autopilot, "update", lambda self, wall_t: updates.append(self.index))
    for _ in range(2000):
        fleet.step(fleet.t)
    assert updates == []  # no vehicle's mode logic ran: nothing had anything to decide
    fleet.autopilots[4].set_mode(Mode.LAND, fleet.t)
    fleet.step(fleet.t)
    assert updates == [4]  # a command: that vehicle, once


def test_a_setpoint_stream_in_offboard_is_flown_without_waking_the_mode_logic(monkeypatch):
    fleet = Fleet([Config()], [1])
    ap = fleet.autopilots[0]
    first = OffboardTarget(px=1.0, py=0.0, pz=2.0)
    ap.offboard_setpoint(first, 0.0)
    ap.arm(False, 0.0)
    ap.set_mode(Mode.OFFBOARD, 0.0)
    for k in range(3000):  # climbing to the first target, streaming at 50 Hz
        if k % 20 == 0:
            ap.offboard_setpoint(first, fleet.t)
        fleet.step(fleet.t)
    assert ap.mode == Mode.OFFBOARD
    updates = []
    real_update = Autopilot.update
    monkeypatch.setattr(Autopilot, "update", lambda self, wall_t: (updates.append(fleet.t), real_update(self, wall_t)))
    for k in range(2000):  # 2 s of setpoints toward x = 2 m
        if k % 20 == 0:
            ap.offboard_setpoint(OffboardTarget(px=2.0, py=0.0, pz=2.0), fleet.t)
        fleet.step(fleet.t)
    # no update per setpoint: at most the wakes of the offboard-loss deadline (one per timeout)
    timeout = Config().failsafe.offboard_loss_timeout_s
    assert len(updates) <= 2.0 / timeout + 1
    assert ap.core.plant.x == pytest.approx(2.0, abs=0.1)  # yet each new target was flown
    lost = fleet.t
    while ap.mode == Mode.OFFBOARD and fleet.t < lost + 5.0:  # the stream stops: the failsafe still fires
        fleet.step(fleet.t)
    assert ap.mode == Mode.HOLD
    assert fleet.t - lost == pytest.approx(timeout, abs=0.02)
