"""The GeoJSON polygon form: obstacles from the area outline, holes and no-fly zones."""

from __future__ import annotations

import copy
import math

import pytest

from tests.geo.helpers import offset, rotate
from uavfleet.geo import Area, AreaError, area_from_geojson, camera_cell_size_m

ORIGIN = (-33.8568, 151.2153)

# An L-shaped field in local metres (x east, y north of its NW corner), 60 m x 40 m: 4 x 6 cells
# of 10 m. Cell (r, c) has its centre at x = 10 c + 5, y = -(10 r + 5).
L_SHAPE = [(0, 0), (60, 0), (60, -20), (30, -20), (30, -40), (0, -40), (0, 0)]
# A triangle x >= 0, y <= -20, x - y <= 42 holds the centres (5,-25) (15,-25) (5,-35):
# cells (2, 0), (2, 1), (3, 0). It reaches past the field, which is fine.
TRIANGLE = [(0, -20), (22, -20), (0, -42), (0, -20)]
# A small square around the centre (45, -5) of cell (0, 4).
SQUARE = [(41, -1), (49, -1), (49, -9), (41, -9), (41, -1)]
EXPECTED = [
    "....#.",
    "......",
    "##.###",
    "#..###",
]


def ring(points, heading=0.0, origin=ORIGIN):
    """GeoJSON [lon, lat] ring from local metres, turned clockwise by heading about the origin."""
    out = []
    for x, y in points:
        lat, lon = offset(*origin, *rotate(x, y, heading))
        out.append([lon, lat])
    out[-1] = out[0]
    return out


def feature(geometry_type, coordinates, **properties):
    return {
        "type": "Feature",
        "properties": properties,
        "geometry": {"type": geometry_type, "coordinates": coordinates},
    }


def field(heading=0.0, origin=ORIGIN, **area_props):
    base_lat, base_lon = offset(*origin, *rotate(7, -3, heading))
    return {
        "type": "FeatureCollection",
        "features": [
            feature("Polygon", [ring(L_SHAPE, heading, origin)], role="area", **area_props),
            feature("Polygon", [ring(TRIANGLE, heading, origin)], role="no-fly"),
            feature("Polygon", [ring(SQUARE, heading, origin)], role="No_Fly"),
            feature("Point", [base_lon, base_lat], role="base"),
        ],
    }


def grid(area: Area) -> list[str]:
    return ["".join("#" if b else "." for b in row) for row in area.obstacles]


def test_a_hand_checked_field_with_no_fly_zones():
    area = area_from_geojson(field(name="L-field", cell_size_m=10))
    assert (area.rows, area.cols) == (4, 6)
    assert grid(area) == EXPECTED
    assert area.base_cell == (0, 0)
    assert area.name == "L-field"
    # The origin is the polygon's north-west corner.
    assert (area.origin_lat_deg, area.origin_lon_deg) == pytest.approx(ORIGIN, abs=1e-9)
    assert area.cell_size_m == 10 and area.altitude_m is None


@pytest.mark.parametrize("heading", [30.0, 135.0, 270.0])
def test_a_rotated_field_gives_the_same_grid(heading):
    area = area_from_geojson(field(heading), cell_size_m=10, heading_deg=heading)
    assert area.heading_deg == heading
    assert grid(area) == EXPECTED
    assert (area.origin_lat_deg, area.origin_lon_deg) == pytest.approx(ORIGIN, abs=1e-9)
    # Cell centres sit where the local-metre layout says.
    lat, lon = offset(*ORIGIN, *rotate(25, -15, heading))
    assert area.latlon_to_cell(lat, lon) == (1, 2)


def test_keyword_arguments_override_the_properties():
    data = field(cell_size_m=20, heading_deg=0, name="from-file")
    area = area_from_geojson(data, cell_size_m=10, name="override")
    assert (area.rows, area.cols, area.name) == (4, 6, "override")
    coarse = area_from_geojson(data)
    # 20 m cells: centres at x = 10, 30, 50 and y = -10, -30. Row 1: (10, -30) is in the
    # triangle, (50, -30) outside the L; (30, -30) lies on the L's edge and may go either way.
    assert (coarse.rows, coarse.cols) == (2, 3)
    assert grid(coarse)[0] == "..." and coarse.obstacles[1, 0] and coarse.obstacles[1, 2]


def test_a_hole_in_the_area_is_an_obstacle():
    outer = [(0, 0), (50, 0), (50, -30), (0, -30), (0, 0)]
    hole = [(21, -11), (21, -19), (29, -19), (29, -11), (21, -11)]  # around the centre of (1, 2)
    base_lat, base_lon = offset(*ORIGIN, 5, -5)
    data = {
        "type": "FeatureCollection",
        "features": [
            feature("Polygon", [ring(outer), ring(hole)], cell_size_m=10),
            feature("Point", [base_lon, base_lat]),  # no roles: the only polygon and point
        ],
    }
    area = area_from_geojson(data)
    assert grid(area) == [".....", "..#..", "....."]


def test_multipolygons_for_the_area_and_no_fly():
    west = [(0, 0), (20, 0), (20, -20), (0, -20), (0, 0)]
    east = [(20, 0), (40, 0), (40, -10), (20, -10), (20, 0)]
    spots = [
        [ring([(1, -11), (9, -11), (9, -19), (1, -19), (1, -11)])],
        [ring([(31, -1), (39, -1), (39, -9), (31, -9), (31, -1)])],
    ]
    base_lat, base_lon = offset(*ORIGIN, 5, -5)
    data = {
        "type": "FeatureCollection",
        "features": [
            feature("MultiPolygon", [[ring(west)], [ring(east)]], role="area"),
            feature("MultiPolygon", spots, role="exclusion"),
            feature("Point", [base_lon, base_lat], role="home"),
        ],
    }
    area = area_from_geojson(data, cell_size_m=10)
    assert grid(area) == ["...#", "#.##"]


def test_a_bare_polygon_with_the_base_given_as_an_argument():
    base = offset(*ORIGIN, 55, -5)
    area = area_from_geojson(
        {"type": "Polygon", "coordinates": [ring(L_SHAPE)]}, cell_size_m=10, base_latlon=base
    )
    assert area.base_cell == (0, 5) and area.free_cells == 18


def test_the_cell_size_from_the_camera_footprint():
    # 84 x 62 degrees at 30 m: footprint 54.0 m x 36.05 m, so a 36.05 m cell fits in it.
    size = camera_cell_size_m(84, 62, 30)
    assert size == pytest.approx(2 * 30 * math.tan(math.radians(31)))
    assert camera_cell_size_m(62, 84, 30) == size  # a portrait camera: the same square
    assert camera_cell_size_m(84, 62, 30, overlap=0.25) == pytest.approx(0.75 * size)
    rect = [(0, 0), (200, 0), (200, -120), (0, -120), (0, 0)]
    base_lat, base_lon = offset(*ORIGIN, 10, -10)
    data = {
        "type": "FeatureCollection",
        "features": [
            feature(
                "Polygon",
                [ring(rect)],
                role="area",
                camera={"hfov_deg": 84, "vfov_deg": 62, "altitude_m": 30},
            ),
            feature("Point", [base_lon, base_lat], role="base"),
        ],
    }
    area = area_from_geojson(data)
    assert area.cell_size_m == pytest.approx(size) and area.altitude_m == 30
    # 200 / 36.05 = 5.5 -> 6 columns, all centres inside; 120 / 36.05 = 3.3 -> 4 rows, and the
    # last row's centres (126 m south) fall outside the field.
    assert (area.rows, area.cols) == (4, 6)
    assert grid(area) == ["......"] * 3 + ["######"]


def test_a_field_across_the_antimeridian():
    origin = (-17.0, 179.9990)
    rect = [(0, 0), (250, 0), (250, -60), (0, -60), (0, 0)]  # 250 m east: past +-180
    coords = ring(rect, origin=origin)
    assert any(lon < 0 for lon, _ in coords) and any(lon > 0 for lon, _ in coords)
    base_lat, base_lon = offset(*origin, 245, -55)
    data = {
        "type": "FeatureCollection",
        "features": [
            feature("Polygon", [coords], role="area"),
            feature("Point", [base_lon, base_lat], role="base"),
        ],
    }
    area = area_from_geojson(data, cell_size_m=10)
    assert (area.rows, area.cols) == (6, 25) and not area.obstacles.any()
    assert area.base_cell == (5, 24)
    assert area.cell_to_latlon((5, 24))[1] < -179.99


def test_cut_off_pockets_raise_or_are_dropped(caplog):
    # A no-fly strip across the field leaves the eastern end cut off from the base.
    rect = [(0, 0), (60, 0), (60, -20), (0, -20), (0, 0)]
    strip = [(41, 5), (49, 5), (49, -25), (41, -25), (41, 5)]  # holds the centres at x = 45
    base_lat, base_lon = offset(*ORIGIN, 5, -5)
    data = {
        "type": "FeatureCollection",
        "features": [
            feature("Polygon", [ring(rect)], role="area", cell_size_m=10),
            feature("Polygon", [ring(strip)], role="no-fly"),
            feature("Point", [base_lon, base_lat], role="base"),
        ],
    }
    with pytest.raises(AreaError, match=r"2 free cells cannot be reached from the base"):
        area_from_geojson(data)
    area = area_from_geojson(data, drop_unreachable=True)
    assert grid(area) == ["....##", "....##"]
    assert "cut off from the base" in caplog.text


def test_the_grid_outline_covers_the_polygon_exactly():
    # A polygon exactly n cells wide gives n cells, not n + 1, despite rounding.
    rect = [(0, 0), (80, 0), (80, -30), (0, -30), (0, 0)]
    for heading in (0.0, 33.0):
        data = {
            "type": "FeatureCollection",
            "features": [
                feature("Polygon", [ring(rect, heading)], role="area"),
                feature("Point", list(offset(*ORIGIN, *rotate(5, -5, heading)))[::-1]),
            ],
        }
        area = area_from_geojson(data, cell_size_m=10, heading_deg=heading)
        assert (area.rows, area.cols) == (3, 8) and area.free_cells == 24
        assert area.base_cell == (0, 0)


# --------------------------------------------------------------------------- refused

HELSINKI = (60.17, 24.94)


def square(size_m=40.0):
    pts = [(0, 0), (size_m, 0), (size_m, -size_m), (0, -size_m), (0, 0)]
    return [[lon, lat] for lat, lon in (offset(*HELSINKI, x, y) for x, y in pts)]


def collection(*features):
    return {"type": "FeatureCollection", "features": list(features)}


def poly(coords, **props):
    return {
        "type": "Feature",
        "properties": props,
        "geometry": {"type": "Polygon", "coordinates": coords},
    }


def point(lat, lon, **props):
    return {
        "type": "Feature",
        "properties": props,
        "geometry": {"type": "Point", "coordinates": [lon, lat]},
    }


BASE = point(*offset(*HELSINKI, 5, -5), role="base")


@pytest.mark.parametrize(
    ("data", "message"),
    [
        ({"type": "Point", "coordinates": [0, 0]}, "type 'Point' is not usable"),
        ({"features": []}, "type None is not usable"),
        ({"type": "FeatureCollection"}, "no 'features' list"),
        (collection({"type": "Polygon"}), "feature 0 is not a Feature"),
        (collection(BASE), "no area polygon"),
        (collection(poly([square()]), poly([square(20)]), BASE), "has 2 area polygons"),
        (collection(poly([square()])), "exactly one base Point feature"),
        (collection(poly([square()]), BASE, BASE), "found 2"),
        (collection(poly([square()[:-1]]), BASE), "ring needs at least 4 positions|not closed"),
        (collection(poly([square()[:3]]), BASE), "at least 4 positions"),
        (collection(poly([[*square()[:-1], square()[1]]]), BASE), "ring is not closed"),
        (collection(poly([[[0, 0], [0, 0], [1, 1], [0, 0]]]), BASE), "fewer than 3 distinct"),
        (
            collection(poly([[[60.17, 24.94], [100, 24.94], [100, 95], [60.17, 24.94]]]), BASE),
            "not a latitude in",
        ),
        (collection(poly([square()], role="lake"), BASE), "role 'lake' is not understood"),
        (collection(poly([square()]), point(*HELSINKI, role="no-fly"), BASE), "a Point with role"),
        (collection(poly([]), BASE), "polygon 0 has no rings"),
        (collection(poly([square()], cell_size_m=-1), BASE), "cell_size_m must be positive"),
        (collection(poly([square()], cell_size_m=0.1), BASE), "over the 256x256 limit"),
        (collection(poly([square()], cell_size_m=100), BASE), "no cell centre lies inside"),
        (
            collection(poly([square()]), point(*offset(*HELSINKI, 100, 100), role="base")),
            "outside the 4x4 grid",
        ),
        (
            collection(poly([square()]), poly([square(20)], role="no-fly"), BASE),
            "whose centre is inside a no-fly zone",
        ),
    ],
)
def test_bad_geojson(data, message):
    data = copy.deepcopy(data)
    for feature in data.get("features") or []:
        if isinstance(feature, dict) and feature.get("geometry", {}).get("type") == "Polygon":
            feature["properties"].setdefault("cell_size_m", 10)
    with pytest.raises(AreaError, match=message):
        area_from_geojson(data)


def test_a_base_outside_the_polygon_but_inside_the_grid():
    triangle = [
        [lon, lat]
        for lat, lon in (offset(*HELSINKI, x, y) for x, y in [(0, 0), (40, 0), (0, -40), (0, 0)])
    ]
    far_corner = point(*offset(*HELSINKI, 35, -35), role="base")
    with pytest.raises(AreaError, match="whose centre is outside the area polygon"):
        area_from_geojson(collection(poly([triangle]), far_corner), cell_size_m=10)


def test_projected_crs_files_are_refused():
    data = {
        "type": "FeatureCollection",
        "crs": {"type": "name", "properties": {"name": "urn:ogc:def:crs:EPSG::3857"}},
        "features": [],
    }
    with pytest.raises(AreaError, match=r"EPSG::3857' is not WGS84"):
        area_from_geojson(data, cell_size_m=10)
    data["crs"]["properties"]["name"] = "urn:ogc:def:crs:OGC:1.3:CRS84"
    with pytest.raises(AreaError, match="no area polygon"):
        area_from_geojson(data, cell_size_m=10)
