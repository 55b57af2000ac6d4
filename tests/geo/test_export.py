"""Areas out: origin-form round trip, scenarios, GeoJSON for QGIS / geojson.io, example files."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from uavfleet.core import Scenario, distance_from
from uavfleet.geo import (
    Area,
    AreaError,
    area_from_dict,
    area_geojson,
    area_to_dict,
    cells_geojson,
    load_area,
)

EXAMPLES = Path(__file__).resolve().parents[2] / "examples" / "areas"


def paddock(heading=20.0, lat=51.5, lon=-0.12) -> Area:
    obstacles = np.zeros((5, 7), dtype=bool)
    obstacles[1:3, 3] = True
    return Area(lat, lon, 12.5, 5, 7, heading, obstacles, (4, 0), name="paddock")


def ring_area(ring) -> float:
    """Shoelace area of a closed [lon, lat] ring: positive when counter-clockwise."""
    xy = np.asarray(ring)
    return 0.5 * float(np.sum(xy[:-1, 0] * xy[1:, 1] - xy[1:, 0] * xy[:-1, 1]))


# --------------------------------------------------------------------------- origin form


@pytest.mark.parametrize("path", sorted(EXAMPLES.glob("*")), ids=lambda p: p.name)
def test_example_areas_load_and_round_trip(path):
    area = load_area(path)
    assert area.free_cells > 0
    again = area_from_dict(json.loads(json.dumps(area_to_dict(area))))
    assert area_to_dict(again) == area_to_dict(area)
    for field in ("origin_lat_deg", "origin_lon_deg", "cell_size_m", "heading_deg", "base_cell"):
        assert getattr(again, field) == getattr(area, field)
    assert np.array_equal(again.obstacles, area.obstacles)
    assert again.cell_to_latlon(area.base_cell) == area.cell_to_latlon(area.base_cell)
    scenario = area.to_scenario(num_agents=3)
    assert scenario.shape == area.shape and scenario.num_agents == 3


def test_the_example_field_is_eight_by_ten_with_the_sitl_home_as_base():
    area = load_area(EXAMPLES / "field_8x10.json")
    assert (area.rows, area.cols, area.cell_size_m) == (8, 10, 10.0)
    assert area.latlon_to_cell(-35.363261, 149.165230) == area.base_cell  # ArduPilot SITL home


def test_the_example_farm_has_no_fly_zones_and_a_camera_cell():
    area = load_area(EXAMPLES / "farm.geojson")
    assert area.altitude_m == 12 and area.cell_size_m == pytest.approx(
        2 * 12 * np.tan(np.radians(31))
    )
    assert area.latlon_to_cell(47.397742, 8.545594) == area.base_cell  # PX4 SITL home
    interior = area.obstacles[2:-2, 2:-2]
    assert interior.any() and not interior.all()  # the barn and the pond


def test_altitude_round_trips():
    data = area_to_dict(paddock()) | {"altitude_m": 25.0}
    area = area_from_dict(data)
    assert area.altitude_m == 25.0 and area_to_dict(area)["altitude_m"] == 25.0


# --------------------------------------------------------------------------- scenarios


def test_to_scenario_clusters_the_starts_at_the_base():
    area = paddock()
    scn = area.to_scenario(num_agents=4, max_steps=99, name="sweep")
    assert isinstance(scn, Scenario)
    assert (scn.name, scn.max_steps, scn.base) == ("sweep", 99, (4, 0))
    assert np.array_equal(scn.obstacles, area.obstacles)
    assert scn.starts[0] == area.base_cell and len(set(scn.starts)) == 4
    dist = distance_from(area.obstacles, area.base_cell)
    assert sorted(int(dist[s]) for s in scn.starts) == [0, 1, 1, 2]
    default = area.to_scenario()
    assert default.starts == (area.base_cell,) and default.name == "paddock"
    assert default.max_steps == 2 * area.free_cells + 5 + 7


def test_to_scenario_errors():
    area = paddock()
    with pytest.raises(AreaError, match="only 33 free cells"):
        area.to_scenario(num_agents=34)
    with pytest.raises(AreaError, match="on an obstacle"):
        area.to_scenario(starts=[(1, 3)])
    with pytest.raises(AreaError, match="max_steps must be positive"):
        area.to_scenario(max_steps=0)


# --------------------------------------------------------------------------- GeoJSON out


@pytest.mark.parametrize(
    ("heading", "lon"), [(0.0, -0.12), (20.0, -0.12), (0.0, 179.9995), (200.0, -179.9995)]
)
def test_area_geojson_cells_sit_on_the_grid(heading, lon):
    area = paddock(heading, lon=lon)
    data = json.loads(json.dumps(area_geojson(area)))  # plain JSON types only
    assert data["type"] == "FeatureCollection"
    roles = [f["properties"]["role"] for f in data["features"]]
    assert roles == ["grid"] + ["cell"] * 35 + ["base"]
    outline = data["features"][0]["geometry"]["coordinates"][0]
    assert ring_area(outline) > 0 and outline[0] == outline[-1]
    for feature in data["features"][1:-1]:
        props = feature["properties"]
        ring = feature["geometry"]["coordinates"][0]
        assert len(ring) == 5 and ring[0] == ring[-1] and ring_area(ring) > 0
        lons = [p[0] for p in ring]
        assert max(lons) - min(lons) < 0.01  # one small polygon, also across the antimeridian
        centre_lon, centre_lat = np.mean(ring[:4], axis=0)
        assert area.latlon_to_cell(centre_lat, centre_lon) == (props["row"], props["col"])
        assert props["obstacle"] == bool(area.obstacles[props["row"], props["col"]])
    base = data["features"][-1]
    lat, lon_base = area.cell_to_latlon(area.base_cell)
    unwrapped = area.origin_lon_deg + (lon_base - area.origin_lon_deg + 180) % 360 - 180
    assert base["geometry"]["coordinates"] == pytest.approx([unwrapped, lat], abs=1e-7)
    all_lons = [p[0] for f in data["features"][1:-1] for p in f["geometry"]["coordinates"][0]]
    crosses = max(all_lons) > 180 or min(all_lons) < -180
    assert crosses == (abs(lon) > 179)


def test_cells_geojson_colours_cells_by_owner_and_draws_tracks():
    area = paddock()
    owner = np.full((6, 9), -1, dtype=np.int64)  # padded to a policy grid: cropped
    owner[4, 0:3] = 0
    owner[0:4, 0] = 1
    tracks = [[(4, 0), (4, 1), (4, 2)], [(4, 0), (3, 0), (2, 0), (1, 0), (0, 0)], [(4, 0)]]
    data = json.loads(json.dumps(cells_geojson(area, owner, tracks)))
    cells = {
        (f["properties"]["row"], f["properties"]["col"]): f["properties"]
        for f in data["features"]
        if f["properties"]["role"] == "cell"
    }
    assert len(cells) == 35
    assert cells[4, 1]["owner"] == 0 and cells[2, 0]["owner"] == 1 and cells[0, 6]["owner"] == -1
    assert cells[4, 1]["fill"] != cells[2, 0]["fill"]
    assert cells[4, 1]["fill"] == cells[4, 2]["fill"]
    lines = [f for f in data["features"] if f["properties"]["role"] == "track"]
    assert [f["geometry"]["type"] for f in lines] == ["LineString", "LineString", "Point"]
    assert len(lines[1]["geometry"]["coordinates"]) == 5
    first = lines[0]["geometry"]["coordinates"][1]
    assert area.latlon_to_cell(first[1], first[0]) == (4, 1)
    by_agent = cells_geojson(area, owner[:5, :7], {2: [(0, 0), (0, 1)]})
    assert [
        f["properties"]["agent"] for f in by_agent["features"] if f["properties"]["role"] == "track"
    ] == [2]


def test_cells_geojson_errors():
    area = paddock()
    with pytest.raises(AreaError, match="smaller than the 5x7 grid"):
        cells_geojson(area, np.zeros((5, 6), dtype=int))
    with pytest.raises(AreaError, match="integer"):
        cells_geojson(area, np.zeros((5, 7)))
    with pytest.raises(AreaError, match="off the 5x7 grid"):
        cells_geojson(area, np.zeros((5, 7), dtype=int), [[(0, 0), (0, 7)]])
