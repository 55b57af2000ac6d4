"""The autopilot's geofence catches what the agent does not: a vehicle commanded out of the
area, bypassing the agent's own checks, is switched to RTL by its (mock) autopilot's fence, the
agent sees the autopilot take over, and the vehicle comes home.

``uavfleet fly`` installs the fence before take-off (the area as the inclusion polygon, its
no-fly block as an exclusion, the ceiling above the fleet's top layer); then every goto target the
agent sends is moved 110 m north on its way into the autopilot (a stand-in for a wrong target,
a bad frame, a bug below the agent's checks), so the very first hop leaves the area.
"""

from __future__ import annotations

import asyncio
import socket

import pytest

from sim.mock_vehicle import MockVehicle, MockVehicleConfig
from tests.onboard.conftest import write_area
from tests.onboard.test_agent import SCALE, options
from uavfleet.core.ports import free_port
from uavfleet.geo import load_area
from uavfleet.mavlink.local_frame import LocalFrame
from uavfleet.onboard.flightlog import read_flight_log
from uavfleet.onboard.runner import fly

pytestmark = [pytest.mark.e2e, pytest.mark.zenoh]


async def test_a_vehicle_sent_out_of_the_area_is_brought_home_by_its_fence(tmp_path):
    path = write_area(tmp_path / "field.json", ["......", "..#...", "......"], (2, 0))
    area = load_area(path)
    lat, lon = area.cell_to_latlon(area.base_cell)
    vport, mport = free_port(socket.SOCK_DGRAM), free_port(socket.SOCK_STREAM)
    mock = MockVehicle(
        MockVehicleConfig(home=(lat, lon, 584.0), out=f"udpout:127.0.0.1:{vport}", time_scale=SCALE)
    )
    aimed = mock.copter._fly_to

    def misdirected(lat_deg: float, lon_deg: float, alt_rel_m: float) -> None:
        aimed(lat_deg + 110.0 / 111_320.0, lon_deg, alt_rel_m)

    mock.copter._fly_to = misdirected  # type: ignore[method-assign]
    await mock.start()
    try:
        async with asyncio.timeout(60):
            summary = await fly(options(path, 0, 1, vport, [mport], tmp_path))
    finally:
        await mock.stop()
    records = list(read_flight_log(tmp_path / "uav_0.jsonl"))
    fence = [r for r in records if r["event"] == "fence"]
    assert fence and fence[0]["polygons"] == 2 and fence[0]["alt_max_m"] == 30.0
    held = mock.copter.fence
    assert held.enabled and held.breach_count == 1
    took_over = [r for r in records if r["event"] == "autopilot" and r["what"] == "took-over"]
    assert took_over and took_over[0]["mode"] == "RTL"
    assert summary.return_reason == "autopilot-rtl" and summary.landed
    state = mock.state
    east, north = LocalFrame(lat, lon).to_en(state.lat_deg, state.lon_deg)
    assert not state.armed and abs(east) < 1.0 and abs(north) < 1.0  # home, at the launch point
    phases = [r["phase"] for r in records if r["event"] == "phase"]
    assert "failsafe" in phases and phases[-1] == "landed"
