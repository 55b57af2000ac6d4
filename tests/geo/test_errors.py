"""Bad area definitions fail with an AreaError that names the problem."""

from __future__ import annotations

import copy
import json
import pickle

import numpy as np
import pytest

from tests.geo.helpers import offset
from uavfleet.core import UavfleetError
from uavfleet.geo import (
    Area,
    AreaError,
    area_from_dict,
    area_from_geojson,
    area_to_dict,
    load_area,
)

GOOD = {
    "name": "paddock",
    "origin": {"lat_deg": 51.5, "lon_deg": -0.12},
    "cell_size_m": 10,
    "rows": 3,
    "cols": 4,
    "heading_deg": 15,
    "base": [2, 0],
    "obstacles": ["....", ".#..", "...."],
}


def with_(**changes):
    data = copy.deepcopy(GOOD)
    for key, value in changes.items():
        if value is None:
            data.pop(key)
        else:
            data[key] = value
    return data


def test_the_good_example_loads():
    area = area_from_dict(GOOD)
    assert area.shape == (3, 4) and area.obstacles[1, 1] and area.free_cells == 11


@pytest.mark.parametrize(
    ("changes", "message"),
    [
        ({"origin": None}, "missing key 'origin'"),
        ({"rows": None}, "missing key 'rows'"),
        ({"cell_size_m": None}, "missing the cell size"),
        ({"base": None}, "exactly one of base"),
        ({"base_latlon": [51.5, -0.12]}, "exactly one of base"),
        ({"cellsize": 3}, r"unknown keys \['cellsize'\]"),
        ({"version": 2}, "version 2 is not supported"),
        ({"origin": {"lat": 51.5, "lon": 0.1}}, "origin must be"),
        ({"origin": {"lat_deg": 95.0, "lon_deg": 0.1}}, "latitude must be strictly between"),
        ({"origin": {"lat_deg": 45.0, "lon_deg": 200.0}}, "longitude must be in"),
        ({"origin": {"lat_deg": "51.5", "lon_deg": 0.1}}, "must be a number"),
        ({"cell_size_m": 0}, "cell_size_m must be positive"),
        ({"cell_size_m": -5}, "cell_size_m must be positive"),
        ({"cell_size_m": "10"}, "cell_size_m must be a number"),
        ({"cell_size_m": True}, "cell_size_m must be a number"),
        ({"cell_size_m": float("nan")}, "must be finite"),
        ({"heading_deg": float("inf")}, "heading_deg must be finite"),
        ({"rows": 0}, "rows and cols must be positive"),
        ({"rows": 2.5}, "rows must be an integer"),
        ({"rows": 300, "obstacles": None}, "over the 256x256 limit"),
        ({"cell_size_m": 1000, "rows": 100, "obstacles": None}, "100.0 km, over the 50 km limit"),
        ({"obstacles": ["....", "...."]}, "obstacles has 2 rows, the grid has 3"),
        ({"obstacles": ["....", ".#.", "...."]}, "row 1 has 3 cells"),
        ({"obstacles": ["....", ".X..", "...."]}, r"unknown character\(s\) \['X'\]"),
        ({"obstacles": "...."}, "list of row strings"),
        ({"base": [3, 0]}, r"base \[3, 0\] is off the 3x4 grid"),
        ({"base": [1, 1]}, r"base \[1, 1\] is on an obstacle"),
        ({"base": [1.0, 1]}, "base must be"),
        ({"obstacles": ["####", "####", "####"]}, "no free cell"),
        (
            {"obstacles": ["..#.", "..##", "..#."]},
            r"2 free cells cannot be reached from the base \[2, 0\], e.g. \[0, 3\]",
        ),
        ({"camera": {"hfov_deg": 80, "vfov_deg": 60, "altitude_m": 20}}, "not both"),
        (
            {"cell_size_m": None, "camera": {"hfov_deg": 180, "vfov_deg": 60, "altitude_m": 20}},
            "hfov_deg must be between 0 and 180",
        ),
        (
            {"cell_size_m": None, "camera": {"hfov_deg": 80, "altitude_m": 20}},
            r"camera is missing \['vfov_deg'\]",
        ),
        (
            {"cell_size_m": None, "camera": {"hfov_deg": 80, "vfov_deg": 60, "altitude_m": -1}},
            "altitude_m must be positive",
        ),
        (
            {"cell_size_m": None, "camera": {"hfov_deg": 80, "vfov_deg": 60, "alt": 20}},
            r"unknown camera keys \['alt'\]",
        ),
    ],
)
def test_bad_origin_form(changes, message):
    with pytest.raises(AreaError, match=message):
        area_from_dict(with_(**changes))


def test_area_errors_are_user_errors():
    assert issubclass(AreaError, UavfleetError)
    with pytest.raises(AreaError, match="must be a JSON object"):
        area_from_dict([1, 2])  # type: ignore[arg-type]


def test_a_base_point_outside_the_grid():
    with pytest.raises(AreaError, match=r"base point \[51.6, -0.12\] is outside the 3x4 grid"):
        area_from_dict(with_(base=None, base_latlon=[51.6, -0.12]))


def test_the_area_is_immutable():
    area = area_from_dict(GOOD)
    with pytest.raises(AttributeError):
        area.rows = 5  # type: ignore[misc]
    with pytest.raises(ValueError, match="read-only"):
        area.obstacles[0, 0] = True


def test_pickled_and_copied_areas_stay_valid_and_read_only():
    area = area_from_dict(GOOD)
    area.cell_to_latlon((0, 0))  # builds the Transformer
    for other in (pickle.loads(pickle.dumps(area)), copy.deepcopy(area)):
        assert area_to_dict(other) == area_to_dict(area)
        assert not other.obstacles.flags.writeable
        assert other.cell_to_latlon((2, 3)) == area.cell_to_latlon((2, 3))


def test_the_constructor_validates_too():
    with pytest.raises(AreaError, match="obstacles are 3x3, the grid is 3x4"):
        Area(0.0, 0.0, 10.0, 3, 4, 0.0, np.zeros((3, 3), bool), (0, 0))
    with pytest.raises(AreaError, match="name must be a non-empty string"):
        Area(0.0, 0.0, 10.0, 3, 4, 0.0, np.zeros((3, 4), bool), (0, 0), name="")


# --------------------------------------------------------------------------- GeoJSON

ORIGIN = (60.17, 24.94)


def square(size_m=40.0):
    pts = [(0, 0), (size_m, 0), (size_m, -size_m), (0, -size_m), (0, 0)]
    return [[lon, lat] for lat, lon in (offset(*ORIGIN, x, y) for x, y in pts)]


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


BASE = point(*offset(*ORIGIN, 5, -5), role="base")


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
        (collection(poly([square()]), point(*ORIGIN, role="no-fly"), BASE), "a Point with role"),
        (collection(poly([]), BASE), "polygon 0 has no rings"),
        (collection(poly([square()], cell_size_m=-1), BASE), "cell_size_m must be positive"),
        (collection(poly([square()], cell_size_m=0.1), BASE), "over the 256x256 limit"),
        (collection(poly([square()], cell_size_m=100), BASE), "no cell centre lies inside"),
        (
            collection(poly([square()]), point(*offset(*ORIGIN, 100, 100), role="base")),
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
        for lat, lon in (offset(*ORIGIN, x, y) for x, y in [(0, 0), (40, 0), (0, -40), (0, 0)])
    ]
    far_corner = point(*offset(*ORIGIN, 35, -35), role="base")
    with pytest.raises(AreaError, match="whose centre is outside the area polygon"):
        area_from_geojson(collection(poly([triangle]), far_corner), cell_size_m=10)


# --------------------------------------------------------------------------- files


def test_file_errors_name_the_file(tmp_path):
    with pytest.raises(AreaError, match=r"cannot read area file .*missing\.json"):
        load_area(tmp_path / "missing.json")
    broken = tmp_path / "broken.json"
    broken.write_text('{"origin": ')
    with pytest.raises(AreaError, match=r"broken.json: not valid JSON"):
        load_area(broken)
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps(with_(rows=None)))
    with pytest.raises(AreaError, match=r"bad.json: area 'paddock': missing key 'rows'"):
        load_area(bad)
    geo = tmp_path / "open.geojson"
    geo.write_text(json.dumps(collection(poly([[*square()[:-1], square()[1]]], cell_size_m=10))))
    with pytest.raises(AreaError, match=r"open.geojson: GeoJSON feature 0, ring 0: .*not closed"):
        load_area(geo)
    binary = tmp_path / "photo.json"
    binary.write_bytes(b"\xff\xd8\xff\xe0")
    with pytest.raises(AreaError, match="not a UTF-8 text file"):
        load_area(binary)
