"""Flown tracks and covered cells as KML: read back with fastkml, the cells are exactly the
covered free ones in their vehicle's style, the tracks pass through the flown cell centres."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from fastkml import KML, containers, features

from uavfleet.geo import load_area
from uavfleet.geo.kml_export import flight_kml

AREA = Path(__file__).resolve().parents[2] / "examples" / "areas" / "demo-field.json"


def _placemarks(node) -> list[features.Placemark]:
    found = []
    for child in getattr(node, "features", []):
        if isinstance(child, features.Placemark):
            found.append(child)
        elif isinstance(child, containers.Folder | containers.Document):
            found.extend(_placemarks(child))
    return found


def test_the_kml_holds_each_covered_cell_in_its_vehicles_style_and_each_track():
    area = load_area(AREA)
    owner = np.full(area.shape, -1)
    owner[7, 0:3] = 0
    owner[6, 0] = 1
    owner[2, 3] = 1  # an obstacle cell: never drawn as covered
    tracks = {0: [(7, 0), (7, 1), (7, 2)], 1: [(7, 0), (6, 0)]}
    text = flight_kml(area, owner, tracks)
    assert text.startswith('<?xml version="1.0" encoding="UTF-8"?>')
    doc = KML.from_string(text.split("\n", 1)[1].encode()).features[0]
    assert {s.id for s in doc.styles} == {"uav0", "uav1"}
    marks = _placemarks(doc)
    cells = {m.name: m.style_url.url for m in marks if m.name.startswith("cell ")}
    assert cells == {"cell 7,0": "#uav0", "cell 7,1": "#uav0", "cell 7,2": "#uav0",
                     "cell 6,0": "#uav1"}  # fmt: skip
    track = next(m for m in marks if m.name == "uav0 track")
    coords = np.array(track.geometry.coords)  # [lon, lat]
    expected = area.cells_to_latlon(tracks[0])[:, ::-1]
    assert np.allclose(coords, expected, atol=1e-7)
    base = next(m for m in marks if m.name == "base")
    assert np.allclose(base.geometry.coords[0], area.cell_to_latlon(area.base_cell)[::-1])
