"""The Vehicle facade flying the mock vehicle over real loopback UDP and TCP."""

import asyncio
import math

import pytest

from sim.mock_vehicle import MockVehicle, MockVehicleConfig
from tests.mavlink.helpers import fly_up, offset, vehicle_and_mock
from uavfleet.mavlink import (
    CommandError,
    CommandTimeout,
    FlightInterrupted,
    GpsFix,
    LandedState,
    MavlinkError,
    Outcome,
    Vehicle,
    ground_distance_m,
)
from uavfleet.mavlink.link import dialect

pytestmark = pytest.mark.timeout(60)


async def test_wait_ready_reports_telemetry():
    async with vehicle_and_mock(sysid=7, home=(47.397742, 8.545594, 488.0)) as (v, _mock):
        async with asyncio.timeout(10):
            t = await v.wait_ready()
        assert v.target_system == 7
        assert t.gps_fix >= GpsFix.FIX_3D
        assert t.home is not None
        lat, lon, alt = t.home  # home unpacks as (lat, lon, alt)
        assert (lat, lon, alt) == pytest.approx((47.397742, 8.545594, 488.0), abs=1e-6)
        assert t.mode == "STABILIZE" and not t.armed
        assert t.landed_state == LandedState.ON_GROUND
        assert t.battery_remaining_pct == pytest.approx(100, abs=1)
        assert 16.0 < t.voltage_v < 17.0
        assert v.telemetry.link_age_s() < 5.0


async def test_commands_before_ready_raise():
    async with Vehicle.connect("udpin:127.0.0.1:0") as v:
        with pytest.raises(MavlinkError, match="wait_ready"):
            await v.action.arm()
        assert math.isinf(v.telemetry.link_age_s())
        # Nobody there: wait_ready waits (a vehicle may be booting) until the caller's timeout.
        with pytest.raises(TimeoutError):
            async with asyncio.timeout(0.3):
                await v.wait_ready()


async def test_takeoff_refused_unless_armed_and_guided():
    async with vehicle_and_mock() as (v, _mock):
        async with asyncio.timeout(20):
            await v.wait_ready()
            with pytest.raises(CommandError) as refused:
                await v.action.takeoff(10)  # disarmed, STABILIZE
            assert refused.value.command == "takeoff"
            assert refused.value.result == dialect.MAV_RESULT_FAILED
            assert "MAV_RESULT_FAILED" in str(refused.value)
            await v.action.arm()  # armed but still STABILIZE: ArduCopter refuses too
            with pytest.raises(CommandError, match="takeoff"):
                await v.action.takeoff(10)
            await v.action.disarm()
            await v.action.set_mode("GUIDED")  # GUIDED but disarmed
            with pytest.raises(CommandError, match="takeoff"):
                await v.action.takeoff(10)


async def test_arm_refused_in_rtl_carries_the_result_code():
    async with vehicle_and_mock() as (v, _mock):
        async with asyncio.timeout(20):
            await v.wait_ready()
            await v.action.set_mode("RTL")
            with pytest.raises(CommandError) as refused:
                await v.action.arm()
            assert (refused.value.command, refused.value.result) == ("arm", 4)


async def test_takeoff_goto_rtl_land_disarm():
    async with vehicle_and_mock(cruise_speed_m_s=8.0) as (v, mock):
        async with asyncio.timeout(30):
            await fly_up(v, 6.0)
            assert v.telemetry.latest.alt_rel_m == pytest.approx(6.0, abs=0.5)
            assert v.telemetry.latest.armed and v.telemetry.latest.mode == "GUIDED"
            lat, lon = offset(v, 40.0, -25.0)
            await v.action.goto(lat, lon, 8.0, radius_m=1.0)
            t = v.telemetry.latest
            assert ground_distance_m(t.lat_deg, t.lon_deg, lat, lon) <= 1.0
            assert t.alt_rel_m == pytest.approx(8.0, abs=0.5)
            # Ground truth agrees with the telemetry.
            truth = mock.state
            assert ground_distance_m(truth.lat_deg, truth.lon_deg, lat, lon) <= 1.5
            await v.action.return_to_launch()
            t = v.telemetry.latest
            assert not t.armed and t.landed_state == LandedState.ON_GROUND
            home = t.home
            assert ground_distance_m(t.lat_deg, t.lon_deg, home.lat_deg, home.lon_deg) < 1.0
            assert mock.state.mode == "RTL" and not mock.state.armed


async def test_rtl_climbs_to_rtl_alt_first():
    async with vehicle_and_mock(rtl_alt_m=12.0) as (v, _mock):
        async with asyncio.timeout(30):
            await fly_up(v, 4.0)
            lat, lon = offset(v, 20.0, 0.0)
            await v.action.goto(lat, lon, 4.0, radius_m=1.0)
            highest = 0.0
            async with v.telemetry.positions() as positions:
                await v.action.return_to_launch(wait=False)
                async for pos in positions:
                    highest = max(highest, pos.alt_rel_m)
                    if (
                        v.telemetry.latest.landed_state == LandedState.ON_GROUND
                        and not v.telemetry.latest.armed
                    ):
                        break
            assert highest == pytest.approx(12.0, abs=0.6)


async def test_land_where_it_is_and_disarm():
    async with vehicle_and_mock() as (v, _mock):
        async with asyncio.timeout(30):
            await fly_up(v, 5.0)
            lat, lon = offset(v, 15.0, 15.0)
            await v.action.goto(lat, lon, 5.0)
            await v.action.land()
            t = v.telemetry.latest
            assert not t.armed and t.alt_rel_m < 0.1 and t.mode == "LAND"
            assert ground_distance_m(t.lat_deg, t.lon_deg, lat, lon) < 2.0


async def test_goto_needs_guided():
    async with vehicle_and_mock() as (v, _mock):
        async with asyncio.timeout(20):
            await fly_up(v, 5.0)
            await v.action.set_mode("LOITER")
            lat, lon = offset(v, 10.0, 0.0)
            with pytest.raises(FlightInterrupted, match="left GUIDED"):
                await v.action.goto(lat, lon, 5.0)


async def test_telemetry_streams():
    async with vehicle_and_mock() as (v, _mock):
        async with asyncio.timeout(20):
            await v.wait_ready()
            modes = v.telemetry.modes()
            assert await anext(modes) == "STABILIZE"
            await v.action.set_mode("GUIDED")
            assert await anext(modes) == "GUIDED"
            async with v.telemetry.battery() as battery:
                b = await anext(battery)
                assert 0 < b.remaining_pct <= 100 and b.voltage_v > 10
            async with v.telemetry.positions() as positions:
                p1 = await anext(positions)
                p2 = await anext(positions)
                assert p2.time_s >= p1.time_s
                assert p1.lat_deg == pytest.approx(v.telemetry.latest.home.lat_deg, abs=1e-5)
        await v.close()
        with pytest.raises(StopAsyncIteration):  # streams end with the vehicle
            async with asyncio.timeout(2):
                await anext(modes)


async def test_set_speed_changes_cruise_speed():
    async with vehicle_and_mock(cruise_speed_m_s=3.0) as (v, mock):
        async with asyncio.timeout(30):
            await fly_up(v, 5.0)
            await v.action.set_speed(9.0)
            lat, lon = offset(v, 0.0, 200.0)
            fastest = 0.0
            async with v.telemetry.positions():
                task = asyncio.ensure_future(v.action.goto(lat, lon, 5.0))
                while not task.done():
                    fastest = max(fastest, mock.state.speed_m_s)
                    await asyncio.sleep(0.02)
                await task
            assert 6.0 < fastest <= 9.0 + 1e-6


async def test_unknown_mode_is_a_clear_error():
    async with vehicle_and_mock() as (v, _mock):
        async with asyncio.timeout(10):
            await v.wait_ready()
            with pytest.raises(MavlinkError, match="unknown ArduCopter mode"):
                await v.action.set_mode("WARP")


async def test_no_ack_raises_command_timeout_after_retries():
    async with vehicle_and_mock(
        vehicle_options={"command_timeout_s": 0.1, "command_attempts": 2}
    ) as (v, mock):
        async with asyncio.timeout(10):
            await v.wait_ready()
            await mock.stop()  # silent from now on
            with pytest.raises(CommandTimeout, match=r"arm: no COMMAND_ACK .* 2 attempt"):
                await v.action.arm()


async def test_signed_vehicle_accepts_signed_commands_and_ignores_unsigned():
    key = bytes(range(100, 132))
    # A signed mock: the facade with the key flies it; one without the key is ignored.
    async with Vehicle.connect("udpin:127.0.0.1:0", signing_key=key) as signed:
        port = signed.link.local_address[1]
        config = MockVehicleConfig(out=f"udpout:127.0.0.1:{port}", time_scale=10, signing_key=key)
        async with MockVehicle(config) as mock:
            async with asyncio.timeout(10):
                await signed.wait_ready()
                await signed.action.set_mode("GUIDED")
                await signed.action.arm()
            assert mock.state.armed
            await signed.action.disarm()
    async with Vehicle.connect(
        "udpin:127.0.0.1:0", command_timeout_s=0.1, command_attempts=2
    ) as unsigned:
        port = unsigned.link.local_address[1]
        config = MockVehicleConfig(out=f"udpout:127.0.0.1:{port}", time_scale=10, signing_key=key)
        async with MockVehicle(config) as mock:
            async with asyncio.timeout(10):
                await unsigned.wait_ready()  # it can read the vehicle's signed telemetry...
                with pytest.raises(CommandTimeout):
                    await unsigned.action.arm()  # ... but its unsigned commands are dropped
            assert not mock.state.armed
            assert mock.link.counters["bad"] >= 2


async def test_tcp_link_to_a_listening_mock():
    config = MockVehicleConfig(listen="tcpin:127.0.0.1:0", time_scale=10, sysid=3)
    async with MockVehicle(config) as mock:
        port = mock.local_address[1]
        async with Vehicle.connect(f"tcp:127.0.0.1:{port}", command_timeout_s=0.5) as v:
            async with asyncio.timeout(20):
                await fly_up(v, 3.0)
                await v.action.land()
            assert v.target_system == 3 and not v.telemetry.latest.armed


async def test_tcp_link_reconnects_when_the_vehicle_comes_back():
    first = MockVehicle(MockVehicleConfig(listen="tcpin:127.0.0.1:0", time_scale=10, sysid=3))
    await first.start()
    port = first.local_address[1]
    try:
        async with Vehicle.connect(f"tcp:127.0.0.1:{port}", command_timeout_s=0.5) as v:
            async with asyncio.timeout(20):
                await v.wait_ready()
                await first.stop()  # the autopilot reboots: the TCP connection drops
                second = MockVehicle(
                    MockVehicleConfig(listen=f"tcpin:127.0.0.1:{port}", time_scale=10, sysid=3)
                )
                async with second:
                    await v.link.wait_for(lambda m: m.get_type() == "HEARTBEAT", timeout_s=10)
                    await v.action.set_mode("GUIDED")
                    assert second.state.mode == "GUIDED"
            assert v.link.counters["tcp_reconnects"] >= 1
    finally:
        await first.stop()


async def test_udpin_listening_mock_answers_the_last_peer():
    config = MockVehicleConfig(listen="udpin:127.0.0.1:0", time_scale=10)
    async with MockVehicle(config) as mock:
        port = mock.local_address[1]
        async with Vehicle.connect(f"udpout:127.0.0.1:{port}", command_timeout_s=0.3) as v:
            # The listening mock says nothing until it hears us: send anything to introduce us.
            v.link.send(v.link.mav.heartbeat_encode(18, 8, 0, 0, 4))
            async with asyncio.timeout(10):
                await v.wait_ready()
                await v.action.set_mode("GUIDED")
            assert mock.state.mode == "GUIDED"


async def test_vehicle_ignores_other_systems_and_ground_stations():
    async with vehicle_and_mock(sysid=9) as (v, _mock):
        # A ground station's heartbeat first: the facade must not lock onto it.
        gcs = v.link.mav.heartbeat_encode(6, 8, 0, 0, 4)
        v.link._dispatch(_fake(gcs, 255))
        assert v.target_system is None
        async with asyncio.timeout(10):
            await v.wait_ready()
        assert v.target_system == 9


def _fake(msg, src):
    from uavfleet.mavlink.link import new_codec

    codec = new_codec(src, 190)
    return codec.parse_buffer(msg.pack(codec))[0]


async def test_wait_ready_waits_for_a_first_position_report():
    # Heartbeat, 3D fix and home alone are not ready: lat/lon would still be placeholders.
    from uavfleet.mavlink.link import MavlinkLink

    async with Vehicle.connect("udpin:127.0.0.1:0") as v:
        port = v.link.local_address[1]
        async with await MavlinkLink.open(
            f"udpout:127.0.0.1:{port}", source_system=3, source_component=1
        ) as fake:
            mav = fake.mav
            ready = asyncio.get_running_loop().create_task(v.wait_ready())
            for _ in range(10):
                fake.send(mav.heartbeat_encode(2, 3, 0, 0, 3))  # quadrotor, ArduPilot, standby
                fake.send(mav.gps_raw_int_encode(0, 3, 473977420, 85455940, 488000, 0, 0, 0, 0, 9))
                fake.send(
                    mav.home_position_encode(
                        473977420, 85455940, 488000, 0, 0, 0, [1, 0, 0, 0], 0, 0, 0
                    )
                )
                await asyncio.sleep(0.05)
            assert not ready.done()
            fake.send(
                mav.global_position_int_encode(0, 473977500, 85456000, 488500, 500, 0, 0, 0, 0)
            )
            async with asyncio.timeout(5):
                t = await ready
            assert (t.lat_deg, t.lon_deg) == pytest.approx((47.39775, 8.5456), abs=1e-7)
            assert t.position_s > 0.0


async def _fake_copter(fake, *, climbs_on_first: bool, stop: asyncio.Event) -> list[int]:
    """A hand-driven armed ArduCopter in GUIDED: the first take-off command gets no ACK (lost);
    with ``climbs_on_first`` it climbs anyway. A resend is refused as "already flying" (FAILED).
    Returns the confirmation numbers of the take-off commands it saw."""
    mav = fake.mav
    seen: list[int] = []
    alt_mm = 0

    def takeoff_cmd(m) -> bool:
        return m.get_type() == "COMMAND_LONG" and m.command == dialect.MAV_CMD_NAV_TAKEOFF

    async def commands() -> None:
        while not stop.is_set():
            try:
                m = await fake.wait_for(takeoff_cmd, timeout_s=0.2)
            except Exception:
                continue
            seen.append(int(m.confirmation))
            if len(seen) > 1:  # the resend
                fake.send(mav.command_ack_encode(m.command, dialect.MAV_RESULT_FAILED))

    task = asyncio.get_running_loop().create_task(commands())
    try:
        while not stop.is_set():
            climbing = climbs_on_first and bool(seen)
            if climbing:
                alt_mm = min(alt_mm + 150, 3000)
            fake.send(mav.heartbeat_encode(2, 3, 129, 4, 4))  # armed, GUIDED
            fake.send(mav.gps_raw_int_encode(0, 3, 473977420, 85455940, 488000, 0, 0, 0, 0, 9))
            fake.send(
                mav.home_position_encode(
                    473977420, 85455940, 488000, 0, 0, 0, [1, 0, 0, 0], 0, 0, 0
                )
            )
            fake.send(mav.extended_sys_state_encode(0, 3 if climbing else 1))
            fake.send(
                mav.global_position_int_encode(
                    0, 473977420, 85455940, 488000 + alt_mm, alt_mm, 0, 0, 0, 0
                )
            )
            await asyncio.sleep(0.05)
    finally:
        task.cancel()
    return seen


@pytest.mark.parametrize("climbs", [True, False], ids=["ack-lost-but-climbing", "refused"])
async def test_a_refused_takeoff_resend_counts_when_the_first_copy_took_effect(climbs):
    from uavfleet.mavlink.link import MavlinkLink

    opts = {"command_timeout_s": 0.3, "link_timeout_s": 1.0}
    async with Vehicle.connect("udpin:127.0.0.1:0", **opts) as v:
        port = v.link.local_address[1]
        async with await MavlinkLink.open(
            f"udpout:127.0.0.1:{port}", source_system=3, source_component=1
        ) as fake:
            stop = asyncio.Event()
            copter = asyncio.get_running_loop().create_task(
                _fake_copter(fake, climbs_on_first=climbs, stop=stop)
            )
            try:
                async with asyncio.timeout(15):
                    await v.wait_ready()
                    if climbs:
                        result = await v.action.takeoff(2.0)
                        assert (result.outcome, result.attempts) == (Outcome.TOOK_EFFECT, 2)
                        assert v.telemetry.latest.alt_rel_m >= 2.0 - v.alt_tolerance_m
                    else:
                        with pytest.raises(CommandError, match="MAV_RESULT_FAILED"):
                            await v.action.takeoff(2.0)
            finally:
                stop.set()
                seen = await copter
            assert seen[:2] == [0, 1]  # the first copy, then one resend
