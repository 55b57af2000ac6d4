"""load_area: the one way to load an area file; errors name the file; the example files."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from tests.geo.test_geojson import collection, poly, square
from tests.geo.test_origin import with_
from uavfleet.geo import AreaError, area_from_dict, area_to_dict, load_area

EXAMPLES = Path(__file__).resolve().parents[2] / "examples" / "areas"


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


def test_options_override_a_drawn_area_and_are_refused_by_the_origin_form(tmp_path):
    farm = load_area(EXAMPLES / "farm.geojson")
    coarse = load_area(EXAMPLES / "farm.geojson", cell_size_m=20, name="coarse", heading_deg=0)
    assert farm.cell_size_m != 20 and farm.heading_deg == 10
    assert (coarse.cell_size_m, coarse.name, coarse.heading_deg) == (20, "coarse", 0)
    assert coarse.altitude_m is None and coarse.rows < farm.rows
    field = EXAMPLES / "field_8x10.json"
    assert load_area(field, cell_size_m=None, drop_unreachable=False) == load_area(field)
    with pytest.raises(AreaError, match=r"field_8x10.json: \['cell_size_m'\] apply to drawn"):
        load_area(field, cell_size_m=5)
    with pytest.raises(TypeError, match=r"unknown area option\(s\) \['cellsize_m'\]"):
        load_area(EXAMPLES / "farm.geojson", cellsize_m=5)  # type: ignore[call-arg]
