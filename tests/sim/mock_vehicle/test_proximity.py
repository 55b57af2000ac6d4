"""The mock's proximity sensor (OBSTACLE_DISTANCE) and collision guard."""

import asyncio
import json
import math

import numpy as np
import pytest

from sim.mock_vehicle import DEFAULT_HOME, MockVehicleConfig, MockVehicleError
from sim.mock_vehicle.copter import GUIDED, RESULT_DENIED, RTL, Copter
from sim.mock_vehicle.proximity import SECTORS, load_obstacles
from tests.mavlink.helpers import gcs_and_mock
from uavfleet.mavlink.local_frame import LocalFrame

pytestmark = pytest.mark.timeout(60)

FRAME = LocalFrame(DEFAULT_HOME[0], DEFAULT_HOME[1])


def block(east0: float, east1: float, north0: float, north1: float):
    """A rectangle (metres east/north of home) as GeoJSON-style (lon, lat) rings."""
    corners = [(east0, north0), (east1, north0), (east1, north1), (east0, north1), (east0, north0)]
    ring = []
    for e, n in corners:
        lat, lon = FRAME.to_latlon(e, n)
        ring.append((lon, lat))
    return (tuple(ring),)


#: 10 m wide, from 10 m to 20 m north of home.
NORTH_BLOCK = block(-5.0, 5.0, 10.0, 20.0)


def copter(*polygons) -> tuple[Copter, list[str]]:
    said: list[str] = []
    c = Copter(
        MockVehicleConfig(out="udpout:127.0.0.1:1", obstacles=tuple(polygons)),
        say=lambda _severity, text: said.append(text),
        changed=lambda: None,
    )
    c.change_mode(GUIDED)
    c.arm(True, force=False)
    c.takeoff(8.0)
    c.advance(10.0)
    return c, said


def test_the_sensor_ranges_each_sector_to_the_nearest_face_within_range():
    c, _ = copter(NORTH_BLOCK)
    assert c.surroundings is not None
    ranges = c.surroundings.ranges_m(0.0, 0.0)
    assert ranges.shape == (SECTORS,)
    assert ranges[0] == pytest.approx(10.0, abs=0.01)  # due north: the south face
    assert ranges[5] == pytest.approx(10.0 / math.cos(math.radians(25)), abs=0.01)
    assert np.isinf(ranges[18]) and np.isinf(ranges[36])  # east and south: nothing
    far = c.surroundings.ranges_m(0.0, -35.0)  # 45 m away: beyond the 40 m range
    assert np.isinf(far).all()


def test_a_move_through_an_obstacle_is_refused_once_and_a_clear_one_flown():
    c, said = copter(NORTH_BLOCK)
    for _ in range(3):  # a re-sent target is one refusal
        c.follow(*FRAME.to_latlon(0.0, 30.0), 8.0)
    c.advance(20.0)
    assert said.count("Avoid: obstacle in path, move refused") == 1
    assert c.snapshot().guard_stops == 1
    assert math.hypot(c.body.east_m, c.body.north_m) < 0.1  # it held
    c.follow(*FRAME.to_latlon(0.0, 9.0), 8.0)  # up to 1 m short of the face
    c.advance(40.0)
    assert c.body.north_m == pytest.approx(9.0, abs=0.05)
    into = FRAME.to_latlon(0.0, 12.0)
    assert c.reposition(*into, None, speed_m_s=0, may_change_mode=False) == RESULT_DENIED


def test_a_return_across_an_obstacle_halts_at_its_face():
    c, said = copter(block(5.0, 15.0, 10.0, 20.0))
    c.follow(*FRAME.to_latlon(20.0, 0.0), 8.0)
    c.advance(30.0)
    c.follow(*FRAME.to_latlon(20.0, 30.0), 8.0)
    c.advance(50.0)
    assert c.snapshot().guard_stops == 0
    c.change_mode(RTL)  # the straight way home runs through the block
    c.advance(120.0)
    assert said.count("Avoid: obstacle ahead, stopped") == 1
    assert c.mode == RTL and c.armed and c.snapshot().guard_stops == 1
    b = c.body
    assert not c.surroundings.inside((b.east_m, b.north_m))[0]
    assert math.hypot(b.east_m, b.north_m) > 20.0  # it did not get home through the wall


async def test_obstacle_distance_streams_north_aligned_only_with_a_sensor():
    async with gcs_and_mock(time_scale=5.0, obstacles=(NORTH_BLOCK,)) as (gcs, _mock):
        msg = await gcs.wait_for(lambda m: m.get_type() == "OBSTACLE_DISTANCE", timeout_s=2)
        assert msg.frame == 1 and msg.increment_f == 5.0 and msg.angle_offset == 0.0
        assert msg.max_distance == 4000 and len(msg.distances) == 72
        assert abs(msg.distances[0] - 1000) <= 1 and msg.distances[36] == 4001
    async with gcs_and_mock(time_scale=5.0) as (gcs, _mock):
        await gcs.wait_for(lambda m: m.get_type() == "HEARTBEAT", timeout_s=2)
        with pytest.raises(TimeoutError):
            async with asyncio.timeout(0.6):
                await gcs.wait_for(lambda m: m.get_type() == "OBSTACLE_DISTANCE", timeout_s=1)


def test_obstacle_files_load_polygons_and_refuse_anything_else(tmp_path):
    ring = [list(p) for p in NORTH_BLOCK[0]]
    good = tmp_path / "hidden.geojson"
    polygon = {"type": "Polygon", "coordinates": [ring]}
    multi = {"type": "MultiPolygon", "coordinates": [[ring], [ring]]}
    features = [{"type": "Feature", "properties": {}, "geometry": g} for g in (polygon, multi)]
    good.write_text(json.dumps({"type": "FeatureCollection", "features": features}))
    assert len(load_obstacles(good)) == 3
    for bad, why in [
        ({"type": "Point", "coordinates": [149.0, -35.0]}, "must be Polygons"),
        ({"type": "Polygon", "coordinates": [ring[:3]]}, "4\\+ positions"),
        ({"type": "Polygon", "coordinates": [[["a", 1]] * 4]}, "not a list of"),
    ]:
        path = tmp_path / "bad.geojson"
        path.write_text(json.dumps(bad))
        with pytest.raises(MockVehicleError, match=why):
            load_obstacles(path)
    with pytest.raises(MockVehicleError, match="cannot read"):
        load_obstacles(tmp_path / "missing.geojson")
