"""Each injected fault does what it says, seen from the far end of a real loopback link."""

import asyncio
import time

import pytest

from sim.mock_vehicle import Faults, MockVehicleError
from tests.mavlink.helpers import fly_up, gcs_and_mock, offset, vehicle_and_mock
from uavfleet.mavlink import (
    CommandError,
    CommandTimeout,
    ConnectionTimeout,
    FlightInterrupted,
    GpsFix,
    ground_distance_m,
)
from uavfleet.mavlink.link import dialect as M

pytestmark = pytest.mark.timeout(60)


def positions(gcs):
    return gcs.messages(lambda m: m.get_type() == "GLOBAL_POSITION_INT", maxsize=100_000)


async def test_loss_out_drops_about_that_share_of_outgoing_messages():
    async with gcs_and_mock(faults=Faults(loss_out=0.5), seed=1, time_scale=5.0) as (gcs, mock):
        stream = positions(gcs)
        await asyncio.sleep(1.0)
        stream.close()
        received = 0
        async for _ in stream:  # closed: drains what arrived, then ends
            received += 1
        sent, dropped = mock.link.counters["sent"], mock.counters["dropped_out"]
        assert sent + dropped > 50
        assert 0.35 < dropped / (sent + dropped) < 0.65
        assert received > 0


async def test_loss_in_total_means_no_command_is_ever_answered():
    async with vehicle_and_mock(
        faults=Faults(loss_in=1.0),
        vehicle_options={"command_timeout_s": 0.1, "command_attempts": 3},
    ) as (v, mock):
        async with asyncio.timeout(10):
            await v.wait_ready()  # telemetry still flows out
            with pytest.raises(CommandTimeout):
                await v.action.set_mode("GUIDED")
        assert mock.counters["dropped_in"] >= 3
        assert mock.counters["commands"] == 0


async def test_partial_loss_in_is_survived_by_retries():
    async with vehicle_and_mock(
        faults=Faults(loss_in=0.4),
        seed=3,
        vehicle_options={"command_timeout_s": 0.15, "command_attempts": 12},
    ) as (v, mock):
        async with asyncio.timeout(30):
            await fly_up(v, 3.0)
            lat, lon = offset(v, 15.0, 0.0)
            await v.action.goto(lat, lon, 3.0)  # position targets are re-sent until arrival
        assert mock.counters["dropped_in"] > 0


async def test_latency_delays_both_directions():
    async with gcs_and_mock(faults=Faults(latency_ms=80.0)) as (gcs, _mock):
        await gcs.wait_for(lambda m: m.get_type() == "HEARTBEAT", timeout_s=2)
        t0 = time.monotonic()
        gcs.send(gcs.mav.ping_encode(1, 1, 0, 0))
        await gcs.wait_for(lambda m: m.get_type() == "PING", timeout_s=2)
        rtt = time.monotonic() - t0
        # A lower bound only: the injected delay cannot be beaten; slowness is not asserted.
        assert rtt >= 2 * 0.080 * 0.95


async def test_outage_silences_the_link_both_ways_for_its_window():
    faults = Faults(outages=((2.0, 4.0),))
    async with gcs_and_mock(faults=faults, time_scale=5.0) as (gcs, mock):
        stream = positions(gcs)
        boot_ms = []
        async with asyncio.timeout(10):
            await asyncio.sleep((2.5 - mock.sim_time_s) / mock.config.time_scale)
            gcs.send(gcs.mav.ping_encode(5, 5, 0, 0))  # into the outage: dropped, no PONG
            async for msg in stream:
                boot_ms.append(msg.time_boot_ms)
                if msg.time_boot_ms > 7000:
                    break
        stream.close()
        assert any(t < 2000 for t in boot_ms) and any(t >= 6000 for t in boot_ms)
        assert not any(2000 <= t < 6000 for t in boot_ms)
        assert mock.counters["dropped_in"] >= 1


async def test_gps_loss_refuses_arming_then_recovers():
    async with vehicle_and_mock(faults=Faults(gps_loss=(0.0, 4.0)), time_scale=10.0) as (v, mock):
        async with asyncio.timeout(20):
            await v.link.wait_for(lambda m: m.get_type() == "GPS_RAW_INT", timeout_s=2)
            assert v.telemetry.latest.gps_fix < GpsFix.FIX_3D
            with pytest.raises(CommandError) as refused:
                await v.action.arm()
            assert refused.value.result == M.MAV_RESULT_FAILED
            await v.wait_ready()  # the fix comes back after 4 simulated seconds
            assert mock.state.sim_time_s >= 4.0
            await v.action.arm()


async def test_gps_loss_in_flight_lands_and_interrupts_goto():
    async with vehicle_and_mock(faults=Faults(gps_loss=(10.0, None)), time_scale=10.0) as (v, mock):
        async with asyncio.timeout(30):
            await fly_up(v, 5.0)
            assert mock.state.sim_time_s < 10.0
            lat, lon = offset(v, 0.0, 500.0)
            with pytest.raises(FlightInterrupted) as interrupted:
                await v.action.goto(lat, lon, 5.0)
            assert interrupted.value.mode == "LAND"
            await v.action.wait_landed()
        assert v.telemetry.latest.gps_fix == GpsFix.NO_FIX and not mock.state.armed


async def test_battery_failsafe_at_switches_to_rtl_and_lands_home():
    async with vehicle_and_mock(faults=Faults(battery_failsafe_at=10.0), time_scale=10.0) as (v, m):
        async with asyncio.timeout(40):
            await fly_up(v, 5.0)
            lat, lon = offset(v, 0.0, 500.0)
            with pytest.raises(FlightInterrupted) as interrupted:
                await v.action.goto(lat, lon, 5.0)
            assert interrupted.value.mode == "RTL"
            assert v.telemetry.latest.battery_remaining_pct > 50  # early: not a real low battery
            await v.action.wait_landed()
        t = v.telemetry.latest
        assert ground_distance_m(t.lat_deg, t.lon_deg, t.home.lat_deg, t.home.lon_deg) < 1.0
        assert m.state.failsafe and not m.state.armed


async def test_low_battery_failsafe_triggers_rtl():
    async with vehicle_and_mock(
        battery_start_pct=30.0, battery_drain_pct_per_s=1.0, time_scale=10.0
    ) as (v, mock):
        async with asyncio.timeout(40):
            await fly_up(v, 5.0)
            lat, lon = offset(v, 300.0, 0.0)
            with pytest.raises(FlightInterrupted, match="RTL"):
                await v.action.goto(lat, lon, 5.0)
            assert v.telemetry.latest.battery_remaining_pct <= 21
            await v.action.wait_landed()
        assert mock.state.mode == "RTL"
        with pytest.raises(CommandError):  # and it will not arm again on a flat battery
            async with asyncio.timeout(5):
                await v.action.arm()


async def test_crash_goes_silent_for_good():
    async with vehicle_and_mock(
        faults=Faults(crash_at=10.0),
        time_scale=10.0,
        vehicle_options={"command_timeout_s": 0.1, "command_attempts": 2, "link_timeout_s": 0.5},
    ) as (v, mock):
        async with asyncio.timeout(20):
            await fly_up(v, 5.0)
            lat, lon = offset(v, 0.0, 500.0)
            with pytest.raises(ConnectionTimeout, match="no telemetry"):
                await v.action.goto(lat, lon, 5.0)
            assert mock.state.crashed
            assert v.telemetry.link_age_s() >= 0.5
            with pytest.raises(CommandTimeout):
                await v.action.set_mode("RTL")


def test_fault_validation():
    with pytest.raises(MockVehicleError, match="probability"):
        Faults(loss_in=1.5)
    with pytest.raises(MockVehicleError, match="latency"):
        Faults(latency_ms=-1)
    with pytest.raises(MockVehicleError, match="outage"):
        Faults(outages=((1.0, 0.0),))
    with pytest.raises(MockVehicleError, match="gps loss"):
        Faults(gps_loss=(-1.0, None))
    with pytest.raises(MockVehicleError, match="crash_at"):
        Faults(crash_at=-2)
    f = Faults(outages=((1.0, 2.0),), gps_loss=(5.0, None))
    assert f.in_outage(1.0) and f.in_outage(2.9) and not f.in_outage(3.0)
    assert not f.gps_lost(4.9) and f.gps_lost(1e9)
