"""The flight rules of the mock ArduCopter, driven directly (no link): what it accepts, refuses,
says and does as simulated time goes by."""

import pytest

from sim.mock_vehicle import Faults, MockVehicleConfig
from sim.mock_vehicle.copter import GUIDED, RESULT_ACCEPTED, RESULT_FAILED, RTL, Copter
from sim.mock_vehicle.telemetry import Streams
from uavfleet.mavlink.link import dialect as M


def copter(**config) -> tuple[Copter, list[str], list[int]]:
    said: list[str] = []
    changes: list[int] = []
    c = Copter(
        MockVehicleConfig(out="udpout:127.0.0.1:1", **config),
        say=lambda _severity, text: said.append(text),
        changed=lambda: changes.append(c.mode),
    )
    return c, said, changes


def test_takes_off_only_armed_and_in_guided_then_holds_its_altitude():
    c, said, changes = copter()
    assert c.takeoff(10.0) == RESULT_FAILED and said[-1] == "Takeoff refused: not armed"
    assert c.arm(True, force=False) == RESULT_ACCEPTED  # STABILIZE is armable
    assert c.takeoff(10.0) == RESULT_FAILED and said[-1] == "Takeoff refused: not in GUIDED"
    assert c.change_mode(GUIDED) == RESULT_ACCEPTED
    assert c.takeoff(10.0) == RESULT_ACCEPTED and c.taking_off
    c.advance(20.0)
    assert c.body.up_m == pytest.approx(10.0, abs=0.05)
    assert not c.taking_off and not c.landed and c.armed
    assert changes == [0, GUIDED]  # arming and the mode change were each announced
    assert c.arm(False, force=False) == RESULT_FAILED and said[-1] == "Disarm: vehicle is flying"


def test_battery_failsafe_returns_lands_and_disarms_at_home():
    c, said, _changes = copter(faults=Faults(battery_failsafe_at=30.0))
    c.change_mode(GUIDED)
    c.arm(True, force=False)
    c.takeoff(8.0)
    c.advance(10.0)
    c.follow(*c.frame.to_latlon(40.0, 0.0), 8.0)  # fly 40 m east
    c.advance(29.0)
    assert c.mode == GUIDED and c.body.east_m > 30.0
    c.advance(31.0)
    assert c.mode == RTL and c.failsafe and "Battery failsafe: changed to RTL Mode" in said
    c.advance(200.0)
    assert not c.armed and said[-1] == "Disarming motors (landed)"
    assert abs(c.body.east_m) < 0.5 and abs(c.body.north_m) < 0.5 and c.body.up_m == 0.0
    assert c.arming_problem() == "PreArm: Battery below minimum"


def test_stream_schedule_and_set_message_interval():
    hb, pos = M.MAVLINK_MSG_ID_HEARTBEAT, M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT
    s = Streams({"HEARTBEAT": 1.0, "GLOBAL_POSITION_INT": 10.0})
    assert sorted(s.due(0.0)) == sorted([hb, pos])
    assert s.due(0.05) == [] and s.next_due(default=9.0) == pytest.approx(0.1)
    assert s.due(0.1) == [pos]
    assert s.set_interval(pos, -1, now=0.1) == RESULT_ACCEPTED  # off
    assert s.due(5.0) == [hb]  # fell behind: one message, not a burst
    assert s.set_interval(pos, 0, now=5.0) == RESULT_ACCEPTED  # back to its default rate
    assert s.due(5.0) == [pos] and s.next_due(default=9.0) == pytest.approx(5.1)
    assert s.set_interval(9999, 1000, now=5.0) == RESULT_FAILED
    assert s.set_interval(M.MAVLINK_MSG_ID_AUTOPILOT_VERSION, 1000, now=5.0) == RESULT_FAILED
