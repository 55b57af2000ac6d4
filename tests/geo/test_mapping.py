"""Cell <-> WGS84 against pyproj's Geod: distances, bearings, round trips, antimeridian, ±78°."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from tests.geo.helpers import GEOD, offset
from uavfleet.core import Cell
from uavfleet.geo import Area, AreaError, area_geojson

ROWS, COLS = 8, 11  # non-square on purpose: a swapped axis shows up as an off-grid cell
LATITUDES = [0.0, 45.0, 60.0, 78.0, -78.0]
HEADINGS = [0.0, 37.5, 90.0, 211.0]


def make_area(lat, lon, heading=0.0, size=10.0, rows=ROWS, cols=COLS) -> Area:
    return Area(lat, lon, size, rows, cols, heading, np.zeros((rows, cols), bool), (0, 0))


def all_cells(area: Area) -> np.ndarray:
    return np.argwhere(np.ones(area.shape, dtype=bool))


def angle_diff(a: float, b: float) -> float:
    """a - b wrapped to [-180, 180)."""
    return (a - b + 180.0) % 360.0 - 180.0


def geodesic(a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Forward azimuth and distance from latlon a [K, 2] to b [K, 2]."""
    az, _, dist = GEOD.inv(a[:, 1], a[:, 0], b[:, 1], b[:, 0])
    return np.asarray(az), np.asarray(dist)


@pytest.mark.parametrize("heading", HEADINGS)
@pytest.mark.parametrize("lat", LATITUDES)
def test_distances_between_cell_centres_match_the_geodesic(lat, heading):
    area = make_area(lat, 7.25, heading)
    cells = all_cells(area)
    latlon = area.cells_to_latlon(cells)
    pairs = np.array(list(itertools.combinations(range(len(cells)), 2)))
    _, true = geodesic(latlon[pairs[:, 0]], latlon[pairs[:, 1]])
    ours = np.array([area.distance_m(cells[i], cells[j]) for i, j in pairs])
    assert np.abs(ours - true).max() < 0.005  # metres; measured: well under a millimetre


def test_distances_hold_across_a_large_grid():
    area = make_area(52.1, -1.3, heading=12.0, size=20.0, rows=200, cols=150)  # 4 km x 3 km
    rng = np.random.default_rng(5)
    a = np.stack([rng.integers(0, 200, 2000), rng.integers(0, 150, 2000)], axis=1)
    b = np.stack([rng.integers(0, 200, 2000), rng.integers(0, 150, 2000)], axis=1)
    _, true = geodesic(area.cells_to_latlon(a), area.cells_to_latlon(b))
    ours = area.cell_size_m * np.hypot(*(a - b).T)
    assert np.abs(ours - true).max() < 0.01


@pytest.mark.parametrize("heading", HEADINGS)
@pytest.mark.parametrize("lat", LATITUDES)
def test_grid_axes_follow_the_heading_from_the_north_west_origin(lat, heading):
    area = make_area(lat, -3.0, heading)
    origin = np.array([[area.origin_lat_deg, area.origin_lon_deg]])
    c00, c01, c10 = area.cells_to_latlon([(0, 0), (0, 1), (1, 0)])
    # The origin is the NW corner of cell (0, 0): its centre is half a diagonal away.
    az, dist = geodesic(origin, c00[None])
    assert dist[0] == pytest.approx(10 * np.sqrt(0.5), abs=1e-6)
    assert angle_diff(az[0], heading + 135) == pytest.approx(0, abs=1e-3)
    # Columns run at heading + 90 (east when heading is 0), UP (row - 1) runs at the heading.
    az, dist = geodesic(c00[None], c01[None])
    assert dist[0] == pytest.approx(10.0, abs=1e-6)
    assert angle_diff(az[0], heading + 90) == pytest.approx(0, abs=0.01)
    az, _ = geodesic(c10[None], c00[None])
    assert angle_diff(az[0], heading) == pytest.approx(0, abs=0.01)


@pytest.mark.parametrize("heading", [0.0, 37.5])
@pytest.mark.parametrize("lat", LATITUDES)
def test_round_trips_cell_latlon_cell(lat, heading):
    area = make_area(lat, 100.0, heading)
    cells = all_cells(area)
    latlon = area.cells_to_latlon(cells)
    assert np.array_equal(area.latlons_to_cells(latlon), cells)
    for cell, (la, lo) in zip(cells[::7], latlon[::7], strict=True):
        assert area.latlon_to_cell(la, lo) == Cell(*cell)
        assert area.cell_to_latlon(tuple(cell)) == pytest.approx((la, lo), abs=0)


@pytest.mark.parametrize("heading", [0.0, 37.5, 300.0])
@pytest.mark.parametrize("lat", LATITUDES)
def test_points_map_to_the_cell_they_lie_in(lat, heading):
    area = make_area(lat, -60.0, heading)
    rng = np.random.default_rng([int(lat + 90), int(heading)])
    for r, c in all_cells(area)[::3]:
        lat_c, lon_c = area.cell_to_latlon((r, c))
        # Anywhere within the inscribed circle of a cell stays in that cell...
        bearing = rng.uniform(0, 360)
        d = rng.uniform(0, 0.45) * area.cell_size_m
        x, y = d * np.sin(np.radians(bearing)), d * np.cos(np.radians(bearing))
        assert area.latlon_to_cell(*offset(lat_c, lon_c, x, y)) == (r, c)
        # ...and one cell size towards grid north (the heading) is the cell above, or off-grid.
        t = np.radians(heading)
        up = offset(lat_c, lon_c, 10 * np.sin(t), 10 * np.cos(t))
        assert area.latlon_to_cell(*up) == (None if r == 0 else (r - 1, c))
        east = offset(lat_c, lon_c, 10 * np.cos(t), -10 * np.sin(t))
        assert area.latlon_to_cell(*east) == (None if c == COLS - 1 else (r, c + 1))


def test_points_outside_the_grid_are_none():
    area = make_area(45.0, 7.0)
    assert area.latlon_to_cell(area.origin_lat_deg + 1e-6, area.origin_lon_deg + 1e-5) is None
    assert area.latlon_to_cell(area.origin_lat_deg - 1e-6, area.origin_lon_deg - 1e-5) is None
    assert area.latlon_to_cell(-45.0, -173.0) is None  # the antipode
    assert area.latlon_to_cell(area.origin_lat_deg - 1e-6, area.origin_lon_deg + 1e-6) == (0, 0)
    lats = area.latlons_to_cells([(46.0, 7.0), area.cell_to_latlon((3, 4))])
    assert lats.tolist() == [[-1, -1], [3, 4]]


@pytest.mark.parametrize(
    ("origin_lon", "heading"),
    [(179.9995, 0.0), (179.9999, 30.0), (-179.9995, 180.0), (-179.9998, 250.0)],
)
def test_grid_across_the_antimeridian(origin_lon, heading):
    area = make_area(-16.5, origin_lon, heading, rows=6, cols=30)  # 300 m: crosses +-180
    cells = all_cells(area)
    latlon = area.cells_to_latlon(cells)
    lons = latlon[:, 1]
    assert (lons > 179.99).any() and (lons < -179.99).any()
    assert ((lons >= -180) & (lons <= 180)).all()
    assert np.array_equal(area.latlons_to_cells(latlon), cells)
    far = area.cell_to_latlon((5, 29))
    _, dist = geodesic(latlon[:1], np.array([far]))
    assert dist[0] == pytest.approx(area.distance_m((0, 0), (5, 29)), abs=0.005)
    # The same place written with the other sign of longitude is the same cell.
    lat, lon = area.cell_to_latlon((2, 20))
    assert area.latlon_to_cell(lat, lon + 360 if lon < 0 else lon - 360) == (2, 20)


def test_an_origin_on_the_antimeridian_reads_as_minus_180():
    area = make_area(10.0, 180.0, rows=3, cols=4)
    assert area.origin_lon_deg == -180.0
    assert area.cell_to_latlon((0, 0))[1] == pytest.approx(-180 + 5 / 109_640, abs=1e-5)


def test_xy_metres_are_east_and_north_of_the_origin():
    area = make_area(45.0, 7.0, heading=90.0)
    # Heading 90: UP points east and columns run south; rows are counted westward from the
    # origin, so cell (r, c) has its centre (r + 0.5) cells west and (c + 0.5) cells south.
    assert area.cell_to_xy_m((0, 0)) == pytest.approx((-5.0, -5.0))
    assert area.cell_to_xy_m((2, 3)) == pytest.approx((-25.0, -35.0))
    lat, lon = area.cell_to_latlon((2, 3))
    assert area.latlon_to_xy_m(lat, lon) == pytest.approx(area.cell_to_xy_m((2, 3)), abs=1e-6)


def test_off_grid_cells_are_refused():
    area = make_area(45.0, 7.0)
    for cell in [(-1, 0), (0, COLS), (ROWS, 0)]:
        with pytest.raises(AreaError, match="off the 8x11 grid"):
            area.cell_to_latlon(cell)
    with pytest.raises(AreaError, match="integer"):
        area.cells_to_latlon(np.array([[0.5, 1.0]]))


def test_one_transformer_is_built_and_reused(monkeypatch):
    import uavfleet.geo.frame as frame_module

    built = []
    real = frame_module.Transformer.from_crs

    def counting(*args, **kwargs):
        built.append(1)
        return real(*args, **kwargs)

    monkeypatch.setattr(frame_module.Transformer, "from_crs", counting)
    area = make_area(45.0, 7.0, heading=20.0)
    assert not built  # lazily, on first use
    for cell in all_cells(area):
        area.latlon_to_cell(*area.cell_to_latlon(tuple(cell)))
    area_geojson(area)
    assert len(built) == 1
    assert area.transformer is area.transformer
