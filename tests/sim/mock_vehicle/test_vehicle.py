"""The mock ArduCopter as a ground station sees it: raw MAVLink over loopback UDP."""

import asyncio
import math

import pytest

from sim.mock_vehicle import MockVehicle, MockVehicleConfig, MockVehicleError
from tests.mavlink.helpers import fly_up, gcs_and_mock, offset, vehicle_and_mock
from uavfleet.mavlink.link import MavlinkLink
from uavfleet.mavlink.link import dialect as M

pytestmark = pytest.mark.timeout(60)


def command_long(link: MavlinkLink, command: int, *params: float, target: int = 1):
    p = [float(x) for x in params] + [0.0] * (7 - len(params))
    return link.mav.command_long_encode(target, 1, command, 0, *p)


async def ack_for(link: MavlinkLink, command: int):
    return await link.wait_for(
        lambda m: m.get_type() == "COMMAND_ACK" and m.command == command, timeout_s=2
    )


async def test_heartbeat_looks_like_arducopter():
    async with gcs_and_mock(sysid=3) as (gcs, _mock):
        hb = await gcs.wait_for(lambda m: m.get_type() == "HEARTBEAT", timeout_s=2)
        assert (hb.get_srcSystem(), hb.get_srcComponent()) == (3, 1)
        assert hb.type == M.MAV_TYPE_QUADROTOR
        assert hb.autopilot == M.MAV_AUTOPILOT_ARDUPILOTMEGA
        assert hb.base_mode & M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
        assert not hb.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED
        assert hb.custom_mode == 0  # STABILIZE
        status = await gcs.wait_for(lambda m: m.get_type() == "SYS_STATUS", timeout_s=2)
        for bit in (M.MAV_SYS_STATUS_PREARM_CHECK, M.MAV_SYS_STATUS_SENSOR_GPS):
            assert status.onboard_control_sensors_present & bit
            assert status.onboard_control_sensors_health & bit
        assert status.onboard_control_sensors_present & M.MAV_SYS_STATUS_GEOFENCE


async def test_every_command_long_and_int_is_acknowledged():
    unknown = [
        M.MAV_CMD_DO_SET_SERVO,
        M.MAV_CMD_PREFLIGHT_CALIBRATION,
        31000,
    ]
    known = [
        M.MAV_CMD_REQUEST_MESSAGE,
        M.MAV_CMD_SET_MESSAGE_INTERVAL,
        M.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES,
        M.MAV_CMD_GET_HOME_POSITION,
        M.MAV_CMD_DO_CHANGE_SPEED,
        M.MAV_CMD_DO_SET_MODE,
        M.MAV_CMD_NAV_TAKEOFF,
        M.MAV_CMD_COMPONENT_ARM_DISARM,
        M.MAV_CMD_NAV_LAND,
        M.MAV_CMD_NAV_RETURN_TO_LAUNCH,
        M.MAV_CMD_DO_REPOSITION,
        M.MAV_CMD_DO_FENCE_ENABLE,
    ]
    async with gcs_and_mock() as (gcs, mock):
        await gcs.wait_for(lambda m: m.get_type() == "HEARTBEAT", timeout_s=2)
        for command in unknown:
            gcs.send(command_long(gcs, command, 1))
            ack = await ack_for(gcs, command)
            assert ack.result == M.MAV_RESULT_UNSUPPORTED
            assert (ack.target_system, ack.target_component) == (255, 190)
        for command in known:
            gcs.send(command_long(gcs, command, 0))
            ack = await ack_for(gcs, command)
            assert ack.result != M.MAV_RESULT_UNSUPPORTED or command == M.MAV_CMD_DO_SET_MODE
        # COMMAND_INT too, known and unknown.
        for command in (M.MAV_CMD_DO_SET_SERVO, M.MAV_CMD_DO_REPOSITION):
            gcs.send(gcs.mav.command_int_encode(1, 1, 6, command, 0, 0, 0, 0, 0, 0, 0, 0, 0))
            ack = await ack_for(gcs, command)
            expected = M.MAV_RESULT_UNSUPPORTED if command == M.MAV_CMD_DO_SET_SERVO else 4
            assert ack.result == expected  # reposition on the ground: FAILED
        assert mock.counters["commands"] == len(unknown) + len(known) + 2


async def test_commands_for_another_system_are_ignored():
    async with gcs_and_mock(sysid=5) as (gcs, mock):
        await gcs.wait_for(lambda m: m.get_type() == "HEARTBEAT", timeout_s=2)
        gcs.send(command_long(gcs, M.MAV_CMD_COMPONENT_ARM_DISARM, 1, target=6))
        gcs.send(command_long(gcs, M.MAV_CMD_DO_SET_SERVO, 1, target=5))
        ack = await ack_for(gcs, M.MAV_CMD_DO_SET_SERVO)
        assert ack.result == M.MAV_RESULT_UNSUPPORTED
        assert mock.counters["commands"] == 1


async def test_set_mode_message_and_do_set_mode():
    async with gcs_and_mock() as (gcs, mock):
        await gcs.wait_for(lambda m: m.get_type() == "HEARTBEAT", timeout_s=2)
        gcs.send(gcs.mav.set_mode_encode(1, M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 5))
        ack = await ack_for(gcs, M.MAVLINK_MSG_ID_SET_MODE)
        assert ack.result == M.MAV_RESULT_ACCEPTED and mock.state.mode == "LOITER"
        gcs.send(command_long(gcs, M.MAV_CMD_DO_SET_MODE, 1, 4))
        assert (await ack_for(gcs, M.MAV_CMD_DO_SET_MODE)).result == M.MAV_RESULT_ACCEPTED
        hb = await gcs.wait_for(
            lambda m: m.get_type() == "HEARTBEAT" and m.custom_mode == 4, timeout_s=2
        )
        assert hb.base_mode & M.MAV_MODE_FLAG_GUIDED_ENABLED
        gcs.send(command_long(gcs, M.MAV_CMD_DO_SET_MODE, 1, 3))  # AUTO, no mission
        assert (await ack_for(gcs, M.MAV_CMD_DO_SET_MODE)).result == M.MAV_RESULT_FAILED


async def test_request_message_autopilot_version_and_home():
    async with gcs_and_mock(home=(51.5, -0.12, 30.0)) as (gcs, _mock):
        await gcs.wait_for(lambda m: m.get_type() == "HEARTBEAT", timeout_s=2)
        acks = gcs.messages(lambda m: m.get_type() == "COMMAND_ACK")  # none can slip past
        gcs.send(command_long(gcs, M.MAV_CMD_REQUEST_MESSAGE, M.MAVLINK_MSG_ID_AUTOPILOT_VERSION))
        version = await gcs.wait_for(lambda m: m.get_type() == "AUTOPILOT_VERSION", timeout_s=2)
        assert version.capabilities & M.MAV_PROTOCOL_CAPABILITY_MAVLINK2
        assert version.capabilities & M.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_GLOBAL_INT
        assert version.flight_sw_version >> 24 == 4
        gcs.send(command_long(gcs, M.MAV_CMD_REQUEST_MESSAGE, M.MAVLINK_MSG_ID_HOME_POSITION))
        home = await gcs.wait_for(lambda m: m.get_type() == "HOME_POSITION", timeout_s=2)
        assert (home.latitude, home.longitude, home.altitude) == (515000000, -1200000, 30000)
        gcs.send(command_long(gcs, M.MAV_CMD_REQUEST_MESSAGE, 9999))
        async with asyncio.timeout(2):
            results = [(await anext(acks)).result for _ in range(3)]
        acks.close()
        assert results == [M.MAV_RESULT_ACCEPTED, M.MAV_RESULT_ACCEPTED, M.MAV_RESULT_FAILED]


async def _count(gcs: MavlinkLink, mock: MockVehicle, names: set[str], sim_s: float):
    """Messages per simulated second, by name, over about ``sim_s`` simulated seconds."""
    counts = dict.fromkeys(names, 0)
    stream = gcs.messages(lambda m: m.get_type() in names, maxsize=100_000)
    t0 = mock.sim_time_s
    await asyncio.sleep(sim_s / mock.config.time_scale)
    elapsed = mock.sim_time_s - t0
    stream.close()
    async for msg in stream:
        counts[msg.get_type()] += 1
    return {k: v / elapsed for k, v in counts.items()}


async def test_stream_rates_roughly_as_configured_and_set_message_interval():
    names = {"HEARTBEAT", "GLOBAL_POSITION_INT", "ATTITUDE", "VFR_HUD", "SYS_STATUS", "GPS_RAW_INT"}
    async with gcs_and_mock(time_scale=5.0) as (gcs, mock):
        await gcs.wait_for(lambda m: m.get_type() == "HEARTBEAT", timeout_s=2)
        rates = await _count(gcs, mock, names, sim_s=6.0)
        # Generous bounds: this counts messages, it does not time the CPU.
        assert 6 <= rates["GLOBAL_POSITION_INT"] <= 12
        assert 6 <= rates["ATTITUDE"] <= 12 and 6 <= rates["VFR_HUD"] <= 12
        assert 0.5 <= rates["HEARTBEAT"] <= 1.7
        assert 0.5 <= rates["SYS_STATUS"] <= 1.7
        assert 1.0 <= rates["GPS_RAW_INT"] <= 3.0
        gcs.send(command_long(gcs, M.MAV_CMD_SET_MESSAGE_INTERVAL, 33, 500_000))  # 2 Hz
        gcs.send(command_long(gcs, M.MAV_CMD_SET_MESSAGE_INTERVAL, 30, -1))  # ATTITUDE off
        await ack_for(gcs, M.MAV_CMD_SET_MESSAGE_INTERVAL)
        await asyncio.sleep(0.05)
        rates = await _count(gcs, mock, names, sim_s=6.0)
        assert 1.0 <= rates["GLOBAL_POSITION_INT"] <= 3.0
        assert rates["ATTITUDE"] == 0
        assert 6 <= rates["VFR_HUD"] <= 12


async def test_params_missions_timesync_ping():
    async with gcs_and_mock(sysid=2) as (gcs, mock):
        await gcs.wait_for(lambda m: m.get_type() == "HEARTBEAT", timeout_s=2)
        stream = gcs.messages(lambda m: m.get_type() == "PARAM_VALUE", maxsize=1000)
        gcs.send(gcs.mav.param_request_list_encode(2, 1))
        params = {}
        async with asyncio.timeout(3):
            async for p in stream:
                params[p.param_id] = p.param_value
                if len(params) == p.param_count:
                    break
        stream.close()
        assert params["SYSID_THISMAV"] == 2 and params["RTL_ALT"] == 1500
        gcs.send(gcs.mav.param_set_encode(2, 1, b"RTL_ALT", 2500, M.MAV_PARAM_TYPE_REAL32))
        echoed = await gcs.wait_for(
            lambda m: m.get_type() == "PARAM_VALUE" and m.param_id == "RTL_ALT", timeout_s=2
        )
        assert echoed.param_value == 2500 and mock.copter.rtl_alt_m == 25.0
        gcs.send(gcs.mav.param_request_read_encode(2, 1, b"WPNAV_SPEED", -1))
        read = await gcs.wait_for(
            lambda m: m.get_type() == "PARAM_VALUE" and m.param_id == "WPNAV_SPEED", timeout_s=2
        )
        assert read.param_value == 500
        for mission_type in (0, 1, 2):  # mission, fence, rally: all empty at power-up
            gcs.send(gcs.mav.mission_request_list_encode(2, 1, mission_type))
            count = await gcs.wait_for(
                lambda m, t=mission_type: m.get_type() == "MISSION_COUNT" and m.mission_type == t,
                timeout_s=2,
            )
            assert count.count == 0 and count.target_system == 255
        gcs.send(gcs.mav.timesync_encode(0, 123456789))
        ts = await gcs.wait_for(lambda m: m.get_type() == "TIMESYNC", timeout_s=2)
        assert ts.ts1 == 123456789 and ts.tc1 > 0
        gcs.send(gcs.mav.ping_encode(42, 7, 0, 0))
        pong = await gcs.wait_for(lambda m: m.get_type() == "PING", timeout_s=2)
        assert (pong.time_usec, pong.seq, pong.target_system, pong.target_component) == (
            42,
            7,
            255,
            190,
        )


async def test_position_target_ignored_unless_guided_and_flying():
    async with vehicle_and_mock() as (v, mock):
        async with asyncio.timeout(20):
            await v.wait_ready()
            lat, lon = offset(v, 30.0, 0.0)
            msg = v.link.mav.set_position_target_global_int_encode(
                0, 1, 1, 6, 0x0FF8, round(lat * 1e7), round(lon * 1e7), 5, 0, 0, 0, 0, 0, 0, 0, 0
            )
            v.link.send(msg)  # on the ground, disarmed: nothing happens
            await asyncio.sleep(0.1)
            assert mock.state.alt_rel_m == 0 and mock.state.speed_m_s == 0
            await fly_up(v, 4.0)
            v.link.send(msg)
            await v.link.wait_for(lambda m: m.get_type() == "GLOBAL_POSITION_INT", timeout_s=2)
            await asyncio.sleep(0.3)
            assert mock.state.speed_m_s > 0.5


async def test_reposition_flies_in_guided():
    async with vehicle_and_mock() as (v, mock):
        async with asyncio.timeout(20):
            await fly_up(v, 4.0)
            await v.action.set_mode("LOITER")
            lat, lon = offset(v, -20.0, 10.0)
            v.target_component = 1
            await v.commands.run(
                "reposition", M.MAV_CMD_DO_REPOSITION, -1, 1, 0, math.nan, lat, lon, 6
            )
            assert mock.state.mode == "GUIDED"
            await v.action.goto(lat, lon, 6.0)


async def test_disarm_refused_in_flight_unless_forced():
    async with vehicle_and_mock() as (v, mock):
        async with asyncio.timeout(20):
            await fly_up(v, 4.0)
            from uavfleet.mavlink import CommandError

            with pytest.raises(CommandError, match="disarm"):
                await v.action.disarm()
            await v.action.disarm(force=True)
            assert not mock.state.armed and mock.state.alt_rel_m == 0


def test_config_validation():
    with pytest.raises(MockVehicleError, match="exactly one"):
        MockVehicleConfig()
    with pytest.raises(MockVehicleError, match="exactly one"):
        MockVehicleConfig(out="udpout:127.0.0.1:1", listen="udpin:127.0.0.1:2")
    with pytest.raises(MockVehicleError, match="unknown kind"):
        MockVehicleConfig(out="bogus:1")
    with pytest.raises(MockVehicleError, match="sysid"):
        MockVehicleConfig(out="udpout:127.0.0.1:1", sysid=0)
    for scale in (0, 1e300):  # 1e300: one turn of its loop integrated forever
        with pytest.raises(MockVehicleError, match=r"time_scale must be in \(0, 1000\]"):
            MockVehicleConfig(out="udpout:127.0.0.1:1", time_scale=scale)
    with pytest.raises(MockVehicleError, match="latitude"):
        MockVehicleConfig(out="udpout:127.0.0.1:1", home=(95.0, 0.0, 0.0))
    with pytest.raises(MockVehicleError, match="rates_hz"):
        MockVehicleConfig(out="udpout:127.0.0.1:1", rates_hz={"WARP": 1.0})
