"""The watchdog against the mock vehicle over real loopback UDP: telemetry in, events out."""

from __future__ import annotations

import asyncio
import contextlib

import pytest

from sim.mock_vehicle import Faults
from tests.mavlink.helpers import fly_up, offset, vehicle_and_mock
from uavfleet.onboard.battery import BatteryMonitor
from uavfleet.onboard.events import AutopilotTookOver, Event, LinkBack, LinkLost
from uavfleet.onboard.flightlog import FlightLog, read_flight_log
from uavfleet.onboard.watchdog import Watchdog

pytestmark = pytest.mark.timeout(60)


async def _until(events: list[Event], kind: type, timeout_s: float = 10.0) -> Event:
    async with asyncio.timeout(timeout_s):
        while not any(isinstance(e, kind) for e in events):  # noqa: ASYNC110 - test observer
            await asyncio.sleep(0.02)
    return next(e for e in events if isinstance(e, kind))


async def stop(task: asyncio.Task[None]) -> None:
    task.cancel()
    with contextlib.suppress(asyncio.CancelledError):
        await task


def watchdog(v, flog: FlightLog, events: list[Event], **options: float) -> Watchdog:
    return Watchdog(
        v.telemetry, post=events.append, flight_log=flog, battery=BatteryMonitor(), **options
    )


async def test_an_outage_is_one_link_lost_then_one_link_back(tmp_path):
    # Silent both ways from 2 s to 12 s of vehicle time: 0.2 s to 1.2 s of wall time.
    faults = Faults(outages=((2.0, 10.0),))
    async with vehicle_and_mock(faults=faults) as (v, _mock):
        await v.wait_ready()
        events: list[Event] = []
        with FlightLog(str(tmp_path / "log.jsonl"), 0) as flog:
            dog = watchdog(v, flog, events, link_timeout_s=0.4, position_log_period_s=1.0)
            task = asyncio.get_running_loop().create_task(dog.run())
            try:
                lost = await _until(events, LinkLost)
                assert lost.age_s >= 0.4
                await _until(events, LinkBack)
            finally:
                await stop(task)
    kinds = [type(e) for e in events if isinstance(e, LinkLost | LinkBack)]
    assert kinds == [LinkLost, LinkBack]


async def test_an_autopilot_mode_becomes_an_event_and_odometry_follows_the_hop(tmp_path):
    path = tmp_path / "log.jsonl"
    async with vehicle_and_mock(cruise_speed_m_s=8.0) as (v, _mock):
        async with asyncio.timeout(30):
            await fly_up(v, 5.0)
            events: list[Event] = []
            with FlightLog(str(path), 0) as flog:
                dog = watchdog(v, flog, events, link_timeout_s=3.0, position_log_period_s=0.1)
                task = asyncio.get_running_loop().create_task(dog.run())
                try:
                    await asyncio.sleep(0.2)
                    lat, lon = offset(v, 30.0, 0.0)
                    await v.action.goto(lat, lon, 5.0, radius_m=1.0)
                    assert events == []  # GUIDED is the agent's own mode
                    await v.action.set_mode("RTL")
                    took = await _until(events, AutopilotTookOver)
                finally:
                    await stop(task)
    assert took == AutopilotTookOver("RTL")
    assert dog.distance_m == pytest.approx(30.0, abs=3.0)
    positions = [r for r in read_flight_log(path) if r["event"] == "position"]
    assert len(positions) >= 3 and max(r["alt_m"] for r in positions) == pytest.approx(5, abs=1)
