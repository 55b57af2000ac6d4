"""The mock vehicle's point mass and battery, without a link."""

import math

import pytest

from sim.mock_vehicle.kinematics import BatteryModel, PointMass


@pytest.mark.parametrize("dt", [0.01, 0.05])
def test_point_mass_reaches_target_within_limits(dt):
    body = PointMass()
    target = (120.0, -45.0, 20.0)
    speed, climb, accel = 6.0, 2.0, 3.0
    prev_v = (0.0, 0.0)
    steps = 0
    while math.dist((body.east_m, body.north_m, body.up_m), target) > 0 or body.speed_m_s > 0:
        body.step(dt, target, speed_m_s=speed, climb_m_s=climb, descent_m_s=1.0, accel_m_s2=accel)
        assert body.speed_m_s <= speed + 1e-9
        assert body.vu <= climb + 1e-9
        dv = math.hypot(body.ve - prev_v[0], body.vn - prev_v[1])
        assert dv <= accel * dt + 0.2 + 1e-9  # (+ the final snap onto the target from < 0.2 m/s)
        prev_v = (body.ve, body.vn)
        steps += 1
        assert steps < 100_000
    # ~137 m at 6 m/s plus braking: the time is what a point mass needs, no more.
    assert 137 / speed <= steps * dt <= 137 / speed + 10


def test_point_mass_does_not_overshoot():
    body = PointMass()
    target = (50.0, 0.0, 0.0)
    furthest = 0.0
    for _ in range(2000):
        body.step(0.05, target, speed_m_s=10, climb_m_s=1, descent_m_s=1, accel_m_s2=2)
        furthest = max(furthest, body.east_m)
    assert furthest <= 50.0 + 0.05
    assert body.east_m == 50.0 and body.speed_m_s == 0


def test_battery_drains_per_second_and_per_metre_only_when_armed():
    battery = BatteryModel(remaining_pct=50, drain_pct_per_s=0.1, drain_pct_per_m=0.01)
    battery.drain(10.0, 100.0, armed=False)
    assert battery.remaining_pct == 50
    battery.drain(10.0, 100.0, armed=True)
    assert battery.remaining_pct == pytest.approx(48.0)
    full, empty = BatteryModel(remaining_pct=100), BatteryModel(remaining_pct=0)
    assert full.voltage_v == pytest.approx(16.8) and empty.voltage_v < full.voltage_v
    battery.drain(1e6, 0, armed=True)
    assert battery.remaining_pct == 0
