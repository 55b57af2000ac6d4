"""Areas out as GeoJSON for QGIS / geojson.io: cells on the grid, owners, tracks."""

from __future__ import annotations

import json

import numpy as np
import pytest

from tests.geo.helpers import paddock
from uavfleet.geo import AreaError, area_geojson, cells_geojson


def ring_area(ring) -> float:
    """Shoelace area of a closed [lon, lat] ring: positive when counter-clockwise."""
    xy = np.asarray(ring)
    return 0.5 * float(np.sum(xy[:-1, 0] * xy[1:, 1] - xy[1:, 0] * xy[:-1, 1]))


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
