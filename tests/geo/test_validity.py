"""Invalid drawn polygons are refused with the reason, the place and the file; the CLI says it on
one line with exit status 2."""

from __future__ import annotations

import json
import re

import pytest

from tests.geo.helpers import FLY, offset, uavfleet
from tests.geo.test_geojson import feature, grid, ring
from uavfleet.geo import AreaError, area_from_geojson, load_area

ORIGIN = (-33.8568, 151.2153)  # the ring() helper's origin
FIELD = [(0, 0), (40, 0), (40, -30), (0, -30), (0, 0)]  # 4 x 3 cells of 10 m
# A bow-tie: its two edges cross at (20, -15), the centre of the field.
BOW_TIE = [(0, 0), (40, -30), (40, 0), (0, -30), (0, 0)]


def area(*rings_, no_fly=(), base=(5, -5)):
    """A FeatureCollection: one area polygon (rings in local metres), no-fly polygons, a base."""
    base_lat, base_lon = offset(*ORIGIN, *base)
    return {
        "type": "FeatureCollection",
        "features": [
            feature("Polygon", [ring(r) for r in rings_], role="area", cell_size_m=10),
            *(feature("Polygon", [ring(r) for r in zone], role="no-fly") for zone in no_fly),
            feature("Point", [base_lon, base_lat], role="base"),
        ],
    }


def test_a_valid_field_still_loads():
    hole = [(21, -11), (29, -11), (29, -19), (21, -19), (21, -11)]
    zone = [(31, -21), (45, -21), (45, -35), (31, -35), (31, -21)]  # past the edge: fine
    got = area_from_geojson(area(FIELD, hole, no_fly=[[zone]]))
    assert grid(got) == ["....", "..#.", "...#"]


def test_a_bow_tie_is_refused_with_where_it_crosses():
    # Before the check, the even-odd fill loaded this and made 4 of its 12 cells obstacles.
    with pytest.raises(AreaError, match="feature 0: not a valid polygon at lat") as caught:
        area_from_geojson(area(BOW_TIE))
    message = str(caught.value)
    assert "crosses itself (a bow-tie?)" in message and "GEOS: Self-intersection" in message
    lat, lon = (float(v) for v in re.search(r"lat (\S+), lon (\S+):", message).groups())
    want_lat, want_lon = offset(*ORIGIN, 20, -15)
    assert lat == pytest.approx(want_lat, abs=2e-7) and lon == pytest.approx(want_lon, abs=2e-7)


@pytest.mark.parametrize(
    ("rings_", "no_fly", "message"),
    [
        # A bow-tie no-fly zone is as wrong as a bow-tie area.
        ([FIELD], [[BOW_TIE]], r"feature 1: not a valid polygon .*Self-intersection"),
        (
            [FIELD, [(50, -5), (60, -5), (60, -15), (50, -15), (50, -5)]],
            [],
            r"a hole \(inner ring\) lies outside the outer ring \(GEOS: Hole lies outside shell\)",
        ),
        (
            [
                FIELD,
                [(5, -5), (35, -5), (35, -25), (5, -25), (5, -5)],
                [(15, -12), (25, -12), (25, -18), (15, -12)],
            ],
            [],
            r"a hole lies inside another hole",
        ),
        (  # a hole crossing the outer ring
            [FIELD, [(30, -10), (50, -10), (50, -20), (30, -20), (30, -10)]],
            [],
            r"Self-intersection",
        ),
        (  # an outer ring that touches itself at one corner: two fields joined at a point
            [
                [
                    (0, 0),
                    (20, 0),
                    (20, -15),
                    (40, -15),
                    (40, -30),
                    (20, -30),
                    (20, -15),
                    (0, -15),
                    (0, 0),
                ]
            ],
            [],
            r"a ring touches itself at a point \(GEOS: Ring Self-intersection\)",
        ),
        ([[(0, 0), (20, 0), (40, 0), (0, 0)]], [], r"ring 0: the ring has zero area"),
        (
            [FIELD, [(10, -10), (20, -10), (30, -10), (10, -10)]],
            [],
            r"ring 1: the ring has zero area",
        ),
        (  # wholly outside the area
            [FIELD],
            [[[(100, 0), (120, 0), (120, -20), (100, -20), (100, 0)]]],
            r"feature 1: the no-fly zone lies outside the area polygon, so it blocks nothing",
        ),
        (  # only touching its edge
            [FIELD],
            [[[(40, 0), (60, 0), (60, -20), (40, -20), (40, 0)]]],
            r"feature 1: the no-fly zone lies outside the area polygon",
        ),
        (  # inside a hole of the area is outside it too
            [FIELD, [(11, -6), (29, -6), (29, -24), (11, -24), (11, -6)]],
            [[[(15, -10), (25, -10), (25, -20), (15, -20), (15, -10)]]],
            r"feature 1: the no-fly zone lies outside the area polygon",
        ),
    ],
)
def test_invalid_polygons_are_refused_with_the_reason(rings_, no_fly, message):
    with pytest.raises(AreaError, match=message):
        area_from_geojson(area(*rings_, no_fly=no_fly))


def test_a_multipolygon_part_is_named():
    data = area(FIELD)
    data["features"][0]["geometry"] = {
        "type": "MultiPolygon",
        "coordinates": [[ring(FIELD)], [ring([(x + 50, y) for x, y in BOW_TIE])]],
    }
    with pytest.raises(AreaError, match="feature 0, polygon 1: not a valid polygon at lat"):
        area_from_geojson(data)


@pytest.mark.parametrize("bad", ["NaN", "Infinity", "-Infinity"])
def test_non_finite_coordinates_are_refused_naming_the_file(tmp_path, bad):
    text = json.dumps(area(FIELD))
    first_lon = json.dumps(area(FIELD)["features"][0]["geometry"]["coordinates"][0][1][0])
    path = tmp_path / "field.geojson"
    path.write_text(text.replace(first_lon, bad, 1))
    with pytest.raises(
        AreaError,
        match=r"field.geojson: GeoJSON feature 0, ring 0: longitude must be finite, got -?(na|in)",
    ):
        load_area(path)


def test_rings_too_short_unclosed_or_degenerate_are_refused_naming_the_file(tmp_path):
    cases = {
        "unclosed": ([*ring(FIELD)[:-1], ring(FIELD)[1]], r"not closed; .* repeat the first \[151"),
        "short": (ring(FIELD)[:3], "a ring needs at least 4 positions"),
        "two-corners": (
            [ring(FIELD)[0], ring(FIELD)[1], ring(FIELD)[1], ring(FIELD)[0]],
            "fewer than 3 distinct corners",
        ),
    }
    for name, (coords, message) in cases.items():
        data = area(FIELD)
        data["features"][0]["geometry"]["coordinates"] = [coords]
        path = tmp_path / f"{name}.geojson"
        path.write_text(json.dumps(data))
        with pytest.raises(
            AreaError,
            match=rf"/{name}.geojson: GeoJSON feature 0, ring 0: "
            rf".*{message}",
        ):
            load_area(path)


@pytest.mark.parametrize(
    "command",
    [[*FLY.split(), "--area", "bad.geojson"], ["demo", "--area", "bad.geojson", "--out", "out"]],
    ids=["fly", "demo"],
)
def test_the_cli_refuses_a_bow_tie_on_one_line_with_exit_2(tmp_path, command):
    (tmp_path / "bad.geojson").write_text(json.dumps(area(BOW_TIE)))
    result = uavfleet(*command, cwd=tmp_path)
    assert result.returncode == 2, result.stderr
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in result.stderr
    assert lines[0].startswith("error: bad.geojson: GeoJSON feature 0: not a valid polygon at")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bad.geojson"]  # nothing written
