"""An area as GeoJSON (RFC 7946) for QGIS or geojson.io: grid outline, cells, base, tracks.

Styling uses the simplestyle properties geojson.io draws (``fill``, ``stroke``, ...); QGIS shows
them as attributes. Near the antimeridian longitudes are kept continuous around the origin (they
may run a little past +-180) so each cell stays one small polygon.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import numpy.typing as npt

from uavfleet.geo.area import Area
from uavfleet.geo.errors import AreaError

#: tab10, so figures from sim.render and maps from here tell agents apart the same way.
PALETTE = (
    "#1f77b4",
    "#ff7f0e",
    "#2ca02c",
    "#d62728",
    "#9467bd",
    "#8c564b",
    "#e377c2",
    "#7f7f7f",
    "#bcbd22",
    "#17becf",
)
OBSTACLE_FILL = "#444444"
#: Each agent's flown cells, as a list per agent or a dict agent -> cells.
Tracks = Sequence[Sequence[tuple[int, int]]] | Mapping[int, Sequence[tuple[int, int]]]
_DECIMALS = 8  # about 1 mm


def _lonlat(area: Area, rc: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
    """Grid coordinates ``[..., 2]`` -> ``[lon, lat]`` positions ``[..., 2]``, unwrapped."""
    latlon = area.frame.rc_to_latlon(rc.reshape(-1, 2))
    lon = latlon[:, 1]
    lon = area.origin_lon_deg + (lon - area.origin_lon_deg + 180.0) % 360.0 - 180.0
    out = np.stack([lon, latlon[:, 0]], axis=1).round(_DECIMALS)
    return out.reshape(*rc.shape[:-1], 2)


def _cell_rings(area: Area) -> npt.NDArray[np.float64]:
    """``[rows, cols, 5, 2]``: each cell's closed ring, counter-clockwise (SW, SE, NE, NW, SW)."""
    rows, cols = area.shape
    lattice_rc = np.stack(np.meshgrid(np.arange(rows + 1), np.arange(cols + 1), indexing="ij"), -1)
    lattice = _lonlat(area, lattice_rc.astype(np.float64))  # [rows + 1, cols + 1, 2], once
    sw, se = lattice[1:, :-1], lattice[1:, 1:]
    ne, nw = lattice[:-1, 1:], lattice[:-1, :-1]
    return np.stack([sw, se, ne, nw, sw], axis=2)


def _polygon(ring: npt.NDArray[np.float64], properties: dict[str, Any]) -> dict[str, Any]:
    return {
        "type": "Feature",
        "geometry": {"type": "Polygon", "coordinates": [ring.tolist()]},
        "properties": properties,
    }


def _outline(area: Area) -> dict[str, Any]:
    r, c = float(area.rows), float(area.cols)
    ring = _lonlat(area, np.array([[0, 0], [r, 0], [r, c], [0, c], [0, 0]], dtype=np.float64))
    return _polygon(
        ring,
        {
            "role": "grid",
            "name": area.name,
            "rows": area.rows,
            "cols": area.cols,
            "cell_size_m": area.cell_size_m,
            "heading_deg": area.heading_deg,
            "free_cells": area.free_cells,
            "fill-opacity": 0.0,
            "stroke": "#000000",
            "stroke-width": 2,
        },
    )


def _base(area: Area) -> dict[str, Any]:
    lon, lat = _lonlat(area, np.array([area.base_cell], dtype=np.float64) + 0.5)[0]
    return {
        "type": "Feature",
        "geometry": {"type": "Point", "coordinates": [float(lon), float(lat)]},
        "properties": {
            "role": "base",
            "row": area.base_cell.row,
            "col": area.base_cell.col,
            "marker-color": "#000000",
            "marker-symbol": "heliport",
        },
    }


def _cells(area: Area, owner: npt.NDArray[np.int64] | None) -> list[dict[str, Any]]:
    rings = _cell_rings(area)
    features = []
    for r in range(area.rows):
        for c in range(area.cols):
            blocked = bool(area.obstacles[r, c])
            props: dict[str, Any] = {"role": "cell", "row": r, "col": c, "obstacle": blocked}
            if blocked:
                props.update({"fill": OBSTACLE_FILL, "fill-opacity": 0.6})
            else:
                props.update({"fill": "#ffffff", "fill-opacity": 0.1})
            if owner is not None:
                who = int(owner[r, c])
                props["owner"] = who
                if who >= 0 and not blocked:
                    props.update({"fill": PALETTE[who % len(PALETTE)], "fill-opacity": 0.5})
            props.update({"stroke": "#555555", "stroke-width": 0.5})
            features.append(_polygon(rings[r, c], props))
    return features


def area_geojson(area: Area) -> dict[str, Any]:
    """A FeatureCollection: the grid outline, every cell as a polygon (properties ``row``,
    ``col``, ``obstacle``) and the base point, for QGIS or geojson.io."""
    return {
        "type": "FeatureCollection",
        "features": [_outline(area), *_cells(area, None), _base(area)],
    }


def _track_feature(area: Area, agent: int, cells: Sequence[tuple[int, int]]) -> dict[str, Any]:
    rc = np.asarray(cells, dtype=np.int64).reshape(-1, 2)
    area.cells_to_latlon(rc)  # bounds check with the area's own message
    positions = _lonlat(area, rc.astype(np.float64) + 0.5).tolist()
    colour = PALETTE[agent % len(PALETTE)]
    geometry: dict[str, Any] = (
        {"type": "LineString", "coordinates": positions}
        if len(positions) >= 2
        else {"type": "Point", "coordinates": positions[0]}
    )
    return {
        "type": "Feature",
        "geometry": geometry,
        "properties": {
            "role": "track",
            "agent": agent,
            "cells": len(positions),
            "stroke": colour,
            "stroke-width": 3,
            "marker-color": colour,
        },
    }


def cells_geojson(
    area: Area,
    owner: npt.ArrayLike,
    tracks: Tracks | None = None,
) -> dict[str, Any]:
    """Cells coloured by ``owner int [rows, cols]`` (the agent that covered each cell, < 0 for
    none; a padded larger array is cropped), plus each agent's track as a line of cells: a list
    of cells per agent, or a dict agent -> cells."""
    owner_arr = np.asarray(owner)
    if owner_arr.ndim != 2 or not np.issubdtype(owner_arr.dtype, np.integer):
        raise AreaError(f"area {area.name!r}: owner must be an integer [rows, cols] array")
    if owner_arr.shape[0] < area.rows or owner_arr.shape[1] < area.cols:
        raise AreaError(
            f"area {area.name!r}: owner is {owner_arr.shape[0]}x{owner_arr.shape[1]}, smaller "
            f"than the {area.rows}x{area.cols} grid"
        )
    # A policy grid padded south and east (Scenario.padded) keeps the area in its top-left corner.
    owner_arr = owner_arr[: area.rows, : area.cols].astype(np.int64)
    features = [_outline(area), *_cells(area, owner_arr)]
    if tracks is not None:
        items = tracks.items() if isinstance(tracks, Mapping) else enumerate(tracks)
        features.extend(_track_feature(area, int(i), cells) for i, cells in items if len(cells))
    features.append(_base(area))
    return {"type": "FeatureCollection", "features": features}
