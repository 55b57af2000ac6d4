"""The autopilot's own geofence, facade and mock together over real MAVLink/UDP: the fence is
uploaded as MAV_MISSION_TYPE_FENCE (through packet loss too), read back, enabled; the mock
enforces it (a breach while flying switches to RTL and shows in FENCE_STATUS and SYS_STATUS)."""

from __future__ import annotations

import asyncio

import pytest

from sim.mock_vehicle.faults import Faults
from sim.mock_vehicle.fence import BREACH_BOUNDARY, BREACH_MAXALT, BREACH_NONE, Geofence
from tests.mavlink.helpers import fly_up, offset, vehicle_and_mock
from uavfleet.mavlink.errors import FlightInterrupted
from uavfleet.mavlink.fence import FenceError, FencePolygon
from uavfleet.mavlink.link import dialect as M
from uavfleet.mavlink.local_frame import LocalFrame


def _square(vehicle, half_m: float, *, centre=(0.0, 0.0), inclusion=True) -> FencePolygon:
    e, n = centre
    corners = [(e - half_m, n + half_m), (e + half_m, n + half_m), (e + half_m, n - half_m),
               (e - half_m, n - half_m)]  # fmt: skip
    return FencePolygon(inclusion, tuple(offset(vehicle, x, y) for x, y in corners))


async def test_a_fence_is_uploaded_read_back_and_enabled_through_packet_loss():
    faults = Faults(loss_in=0.2, loss_out=0.2)
    # As uavfleet fly sets it: no attempt limit per step (the fence plugin then tries 10 times).
    options = {"command_attempts": None}
    async with vehicle_and_mock(faults=faults, seed=3, vehicle_options=options) as (vehicle, mock):
        async with asyncio.timeout(30):
            await vehicle.wait_ready()
            fence = [
                _square(vehicle, 40.0),
                _square(vehicle, 5.0, centre=(20, 20), inclusion=False),
            ]
            await vehicle.fence.install(fence, alt_max_m=35.0)
            held = await vehicle.fence.download()
    assert [p.inclusion for p in held] == [True, False]
    for sent, got in zip(fence, held, strict=True):
        assert all(
            abs(a - b) < 1e-7 for va, vb in zip(sent.vertices, got.vertices, strict=True)
            for a, b in zip(va, vb, strict=True)
        )  # fmt: skip
    g = mock.copter.fence
    assert g.enabled and g.alt_max_m == 35.0 and len(g.items) == 8
    assert mock.params["FENCE_ENABLE"] == 1.0 and mock.params["FENCE_ALT_MAX"] == 35.0


async def test_a_polygon_of_two_vertices_is_refused_before_anything_is_sent():
    async with vehicle_and_mock() as (vehicle, mock):
        await vehicle.wait_ready()
        bad = FencePolygon(True, (offset(vehicle, 0, 0), offset(vehicle, 10, 0)))
        with pytest.raises(FenceError, match="at least 3"):
            await vehicle.fence.upload([bad])
        assert mock.copter.fence.items == []


async def _breach(vehicle, mock, east_m: float, north_m: float, alt_m: float) -> None:
    """Fly somewhere the fence forbids, bypassing any agent: the autopilot takes over."""
    lat, lon = offset(vehicle, east_m, north_m)
    with pytest.raises(FlightInterrupted) as caught:
        await vehicle.action.goto(lat, lon, alt_m)
    assert caught.value.mode == "RTL"
    status = await vehicle.link.wait_for(
        lambda m: m.get_type() == "FENCE_STATUS" and m.breach_status == 1, timeout_s=5
    )
    assert status.breach_count == 1
    sys_status = await vehicle.link.wait_for(lambda m: m.get_type() == "SYS_STATUS", timeout_s=5)
    assert sys_status.onboard_control_sensors_enabled & M.MAV_SYS_STATUS_GEOFENCE
    await vehicle.action.wait_landed()
    state = mock.state
    east, north = LocalFrame(*mock.config.home[:2]).to_en(state.lat_deg, state.lon_deg)
    assert abs(east) < 1.0 and abs(north) < 1.0 and not state.armed  # home, landed


@pytest.mark.parametrize(
    ("alt_max_m", "north_m", "alt_m", "breach"),
    [(40.0, 80.0, 10.0, BREACH_BOUNDARY), (12.0, 0.0, 20.0, BREACH_MAXALT)],
    ids=["out-of-the-area", "through-the-ceiling"],
)
async def test_a_breach_is_caught_by_the_fence_and_the_vehicle_comes_home(
    alt_max_m, north_m, alt_m, breach
):
    async with vehicle_and_mock() as (vehicle, mock):
        async with asyncio.timeout(60):
            await vehicle.wait_ready()
            await vehicle.fence.install([_square(vehicle, 30.0)], alt_max_m=alt_max_m)
            await fly_up(vehicle, 8.0)
            await _breach(vehicle, mock, 0.0, north_m, alt_m)
            assert mock.copter.fence.breach_type == breach


def test_the_mock_fence_rules_inclusion_exclusion_and_ceiling():
    g = Geofence(alt_max_m=50.0)
    g.inclusions = [[(-10, -10), (10, -10), (10, 10), (-10, 10)]]
    g.exclusions = [[(0, 0), (5, 0), (5, 5), (0, 5)]]
    assert g.breach(-5, -5, 10) == BREACH_NONE
    assert g.breach(2, 2, 10) == BREACH_BOUNDARY  # in the no-fly block
    assert g.breach(15, 0, 10) == BREACH_BOUNDARY  # outside the area
    assert g.breach(-5, -5, 60) == BREACH_MAXALT
