"""Laying a grid on drawn polygons: the shared back end of the drawn-area readers.

The grid is the bounding box of the area polygons in the grid's own rotated frame; a cell is an
obstacle when its centre lies outside the area or inside a no-fly polygon.
"""

from __future__ import annotations

import logging
import math

import numpy as np
import numpy.typing as npt

from uavfleet.core.grid import Cell
from uavfleet.core.planning import distance_from
from uavfleet.geo.area import Area
from uavfleet.geo.drawing import Drawing, DrawnOptions, DrawnPolygon, settings
from uavfleet.geo.errors import AreaError, check_grid_size
from uavfleet.geo.frame import GridFrame
from uavfleet.geo.polygon import points_in_any
from uavfleet.geo.validity import check_no_fly_inside, valid_polygon

log = logging.getLogger(__name__)

FloatArray = npt.NDArray[np.float64]


def fit_grid(
    polygons: list[DrawnPolygon], size: float, heading: float, where: str
) -> tuple[GridFrame, int, int]:
    """The grid frame and size that cover ``polygons``: their bounding box in the grid's own
    rotated frame, whose north-west corner becomes the origin."""
    # Measured on a provisional projection around the first corner; the area's own projection
    # is then centred on the grid origin.
    first_lon, first_lat = polygons[0].rings[0][0]
    provisional = GridFrame(float(first_lat), float(first_lon), size, heading)
    corners = np.concatenate([ring for polygon in polygons for ring in polygon.rings])
    rc = provisional.latlon_to_rc(corners[:, ::-1])
    low, high = rc.min(axis=0), rc.max(axis=0)
    # A tolerance so a polygon drawn exactly n cells wide gives n, not n + 1, cells.
    rows, cols = (max(1, math.ceil(extent - 1e-6)) for extent in high - low)
    check_grid_size(rows, cols, size, where)
    origin_lat, origin_lon = provisional.rc_to_latlon(low[None])[0]
    return GridFrame(float(origin_lat), float(origin_lon), size, heading), rows, cols


def project(frame: GridFrame, polygon: DrawnPolygon) -> list[FloatArray]:
    """A polygon's rings in the frame's local metres."""
    return [frame.latlon_to_xy(ring[:, ::-1]) for ring in polygon.rings]


def centres_in(
    frame: GridFrame, rows: int, cols: int, polygons_xy: list[list[FloatArray]]
) -> npt.NDArray[np.bool_]:
    """``bool [rows, cols]``: cells whose centre lies in any of the projected polygons."""
    if not polygons_xy:
        return np.zeros((rows, cols), dtype=bool)
    centres_rc = np.stack(np.meshgrid(np.arange(rows), np.arange(cols), indexing="ij"), -1)
    centres_xy = frame.rc_to_xy(centres_rc.reshape(-1, 2) + 0.5)
    return points_in_any(centres_xy, polygons_xy).reshape(rows, cols)


def locate_base(
    frame: GridFrame, point: tuple[float, float], rows: int, cols: int, where: str
) -> Cell:
    """The cell holding ``point`` (lat, lon); refused when off the grid."""
    row, col = np.floor(frame.latlon_to_rc([point])[0])
    if not (0 <= row < rows and 0 <= col < cols):
        raise AreaError(f"{where}: the base point {list(point)} is outside the {rows}x{cols} grid")
    return Cell(int(row), int(col))


def default_base(
    frame: GridFrame, obstacles: npt.NDArray[np.bool_], corner: FloatArray, name: str
) -> Cell:
    """The base of a drawing that has none: the free cell whose centre is nearest ``corner``
    (lon, lat; the first corner of the area's outer boundary), row-major on ties. A warning
    says which cell it is and where."""
    free = np.argwhere(~obstacles)
    rc = frame.latlon_to_rc([(float(corner[1]), float(corner[0]))])[0]
    row, col = free[int(np.argmin(np.hypot(*(free + 0.5 - rc).T)))]
    base = Cell(int(row), int(col))
    lat, lon = frame.rc_to_latlon([(base.row + 0.5, base.col + 0.5)])[0]
    log.warning(
        "area %r: no base in the file; the base is cell [%d, %d] at lat %.7f, lon %.7f, the free "
        "cell nearest the area's first corner",
        name,
        base.row,
        base.col,
        lat,
        lon,
        extra={"event": {"area": name, "base_cell": list(base)}},
    )
    return base


def dropped_unreachable(
    obstacles: npt.NDArray[np.bool_], base: Cell, name: str
) -> npt.NDArray[np.bool_]:
    """``obstacles`` with the free cells cut off from the base turned into obstacles, with a
    warning that counts them."""
    unreachable = ~obstacles & (distance_from(obstacles, base) < 0)
    if unreachable.any():
        count = int(unreachable.sum())
        log.warning(
            "area %r: %d free cells cut off from the base become obstacles",
            name,
            count,
            extra={"event": {"area": name, "dropped_cells": count}},
        )
    return obstacles | unreachable


def grid_drawing(drawing: Drawing, options: DrawnOptions, default_name: str) -> Area:
    """Grid a drawn area: cells whose centre is outside its polygons or inside a no-fly polygon
    become obstacles; the base is the cell holding the base point. Every polygon must be valid
    (:mod:`uavfleet.geo.validity`) and every no-fly zone overlap the area. Without a base (where
    the drawing allows that), the base is the free cell nearest the first corner of the first
    area polygon, and a warning says which."""
    got = settings(drawing, options, default_name)
    name, size, heading = got.name, got.cell_size_m, got.heading_deg
    where = f"area {name!r}"
    polygons, no_fly = drawing.polygons, drawing.no_fly
    frame, rows, cols = fit_grid(polygons, size, heading, where)
    area_xy = [project(frame, polygon) for polygon in polygons]
    no_fly_xy = [project(frame, polygon) for polygon in no_fly]
    check_no_fly_inside(
        [valid_polygon(xy, frame, p.where) for xy, p in zip(area_xy, polygons, strict=True)],
        [valid_polygon(xy, frame, p.where) for xy, p in zip(no_fly_xy, no_fly, strict=True)],
        [p.where for p in no_fly],
    )
    blocked = centres_in(frame, rows, cols, no_fly_xy)
    obstacles = ~centres_in(frame, rows, cols, area_xy) | blocked
    if obstacles.all():
        raise AreaError(
            f"{where}: no cell centre lies inside the area and outside the no-fly zones; "
            f"the cells ({size:g} m) may be too large for the polygon"
        )
    if got.base_point is None:
        base = default_base(frame, obstacles, polygons[0].rings[0][0], name)
    else:
        base = locate_base(frame, got.base_point, rows, cols, where)
    if obstacles[base]:
        why = "inside a no-fly zone" if blocked[base] else "outside the area polygon"
        raise AreaError(
            f"{where}: the base point {list(got.base_point or ())} falls in cell {list(base)}, "
            f"whose centre is {why}"
        )
    if got.drop_unreachable:
        obstacles = dropped_unreachable(obstacles, base, name)
    return Area(
        frame.origin_lat_deg,
        frame.origin_lon_deg,
        size,
        rows,
        cols,
        heading,
        obstacles,
        base,
        name,
        got.altitude_m,
    )
