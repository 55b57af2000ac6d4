"""After a flight: the flown tracks and the covered cells as KML, for Google Earth (the same
content as the GeoJSON that ``geo.export`` writes; built with fastkml, the library KML import
uses too).

One folder of covered cells (each in its vehicle's colour, the tab10 palette of the GeoJSON and
the tracks figure), one of tracks (cell centre to cell centre, in the order flown), the grid
outline and the base.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import numpy.typing as npt
import pygeoif
from fastkml import containers, features, styles
from fastkml.kml import KML

from uavfleet.geo.area import Area
from uavfleet.geo.export import PALETTE


def _kml_colour(hex_rgb: str, alpha: int) -> str:
    """``#rrggbb`` -> KML's ``aabbggrr``."""
    r, g, b = hex_rgb[1:3], hex_rgb[3:5], hex_rgb[5:7]
    return f"{alpha:02x}{b}{g}{r}"


def _style(agent: int) -> styles.Style:
    colour = PALETTE[agent % len(PALETTE)]
    return styles.Style(
        id=f"uav{agent}",
        styles=[
            styles.LineStyle(color=_kml_colour(colour, 0xFF), width=3.0),
            styles.PolyStyle(color=_kml_colour(colour, 0x80), outline=False),
        ],
    )


def _lonlat(area: Area, rc: npt.NDArray[np.float64]) -> list[tuple[float, float]]:
    latlon = area.frame.rc_to_latlon(rc)
    return [(round(float(lon), 8), round(float(lat), 8)) for lat, lon in latlon]


def _cell_polygon(area: Area, r: int, c: int) -> pygeoif.Polygon:
    corners = np.array([[r, c], [r + 1, c], [r + 1, c + 1], [r, c + 1], [r, c]], dtype=np.float64)
    return pygeoif.Polygon(_lonlat(area, corners))


def flight_kml(
    area: Area,
    owner: npt.ArrayLike,
    tracks: Sequence[Sequence[tuple[int, int]]] | Mapping[int, Sequence[tuple[int, int]]],
) -> str:
    """The KML document: ``owner [rows, cols]`` (the covering vehicle, -1 none) and each
    vehicle's flown cells."""
    owner_arr = np.asarray(owner)[: area.rows, : area.cols].astype(np.int64)
    items = list(tracks.items() if isinstance(tracks, Mapping) else enumerate(tracks))
    agents = sorted({int(a) for a in owner_arr[owner_arr >= 0]} | {int(i) for i, _ in items})
    cells = [
        features.Placemark(
            name=f"cell {r},{c}",
            description=f"covered by uav{who}",
            style_url=styles.StyleUrl(url=f"#uav{who}"),
            geometry=_cell_polygon(area, r, c),
        )
        for (r, c), who in np.ndenumerate(owner_arr)
        if who >= 0 and not area.obstacles[r, c]
    ]
    flown = [
        features.Placemark(
            name=f"uav{agent} track",
            style_url=styles.StyleUrl(url=f"#uav{agent}"),
            geometry=pygeoif.LineString(
                _lonlat(area, np.asarray(path, dtype=np.float64).reshape(-1, 2) + 0.5)
            ),
        )
        for agent, path in items
        if len(path) >= 2
    ]
    r, c = float(area.rows), float(area.cols)
    outline = _lonlat(area, np.array([[0, 0], [r, 0], [r, c], [0, c], [0, 0]], dtype=np.float64))
    base = _lonlat(area, np.array([area.base_cell], dtype=np.float64) + 0.5)[0]
    parts: list[Any] = [
        features.Placemark(name=f"{area.name} grid", geometry=pygeoif.LineString(outline)),
        features.Placemark(name="base", geometry=pygeoif.Point(*base)),
        containers.Folder(name="covered cells", features=cells),
        containers.Folder(name="tracks", features=flown),
    ]
    document = containers.Document(
        name=f"{area.name}: flown tracks and covered cells",
        styles=[_style(a) for a in agents],
        features=parts,
    )
    body = KML(features=[document]).to_string(prettyprint=True)
    return '<?xml version="1.0" encoding="UTF-8"?>\n' + str(body)
