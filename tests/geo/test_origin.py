"""The origin form (a JSON object): what it accepts, what it refuses, and the round trip."""

from __future__ import annotations

import copy

import pytest

from tests.geo.helpers import paddock
from uavfleet.geo import AreaError, area_from_dict, area_to_dict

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


def test_a_base_point_outside_the_grid():
    with pytest.raises(AreaError, match=r"base point \[51.6, -0.12\] is outside the 3x4 grid"):
        area_from_dict(with_(base=None, base_latlon=[51.6, -0.12]))


def test_altitude_round_trips():
    data = area_to_dict(paddock()) | {"altitude_m": 25.0}
    area = area_from_dict(data)
    assert area.altitude_m == 25.0 and area_to_dict(area)["altitude_m"] == 25.0
