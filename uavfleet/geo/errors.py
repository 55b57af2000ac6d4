"""The area error and the checks every part of :mod:`uavfleet.geo` shares.

Each check takes ``what`` (the value's name) and ``where`` (the area or file it belongs to), so
that a message reads ``area 'farm': cell_size_m must be positive, got -1``. This module imports
nothing else from the package: the rest of it imports this.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from uavfleet.core.errors import UavfleetError
from uavfleet.core.scenario import MAX_GRID_SIDE as MAX_GRID_SIDE  # one limit with spec strings

#: Largest grid side in metres; up to it grid distances stay within 0.5 m of the geodesic (4 mm
#: at 10 km, see docs/geo.md), and a cell size in the wrong unit is caught.
MAX_EXTENT_M = 50_000.0


class AreaError(UavfleetError, ValueError):
    """An area definition that cannot be used, with the reason in the message."""


def finite(value: Any, what: str, where: str) -> float:
    """``value`` as a finite float; booleans and strings are refused, not converted."""
    if isinstance(value, bool) or not isinstance(value, int | float | np.integer | np.floating):
        raise AreaError(f"{where}: {what} must be a number, got {value!r}")
    number = float(value)
    if not math.isfinite(number):
        raise AreaError(f"{where}: {what} must be finite, got {value!r}")
    return number


def integer(value: Any, what: str, where: str) -> int:
    """``value`` as an int; booleans and floats (even 3.0) are refused."""
    if isinstance(value, bool) or not isinstance(value, int | np.integer):
        raise AreaError(f"{where}: {what} must be an integer, got {value!r}")
    return int(value)


def positive(value: Any, what: str, where: str) -> float:
    """``value`` as a finite float above zero."""
    number = finite(value, what, where)
    if number <= 0:
        raise AreaError(f"{where}: {what} must be positive, got {number}")
    return number


def check_latlon(lat: float, lon: float, what: str, where: str) -> None:
    """Refuse a point off the WGS84 ranges, hinting at the swapped-axis slip."""
    if not -90.0 <= lat <= 90.0 or not -180.0 <= lon <= 180.0:
        raise AreaError(
            f"{where}: {what} ({lat}, {lon}) is not a latitude in [-90, 90] and a longitude in "
            "[-180, 180] (GeoJSON positions are [lon, lat]; origin-form ones are lat first)"
        )


def latlon_pair(value: Any, what: str, where: str) -> tuple[float, float]:
    """A ``[lat_deg, lon_deg]`` pair, checked."""
    if not isinstance(value, list | tuple) or len(value) != 2:
        raise AreaError(f"{where}: {what} must be [lat_deg, lon_deg], got {value!r}")
    lat = finite(value[0], f"{what} latitude", where)
    lon = finite(value[1], f"{what} longitude", where)
    check_latlon(lat, lon, what, where)
    return lat, lon


def lonlat(value: Any, where: str) -> tuple[float, float]:
    """A ``[lon, lat, ...]`` position as GeoJSON and KML write them (an altitude is ignored)."""
    if not isinstance(value, list | tuple) or len(value) < 2:
        raise AreaError(f"{where}: a position must be [lon, lat], got {value!r}")
    lon = finite(value[0], "longitude", where)
    lat = finite(value[1], "latitude", where)
    check_latlon(lat, lon, "position", where)
    return lon, lat


def check_grid_size(rows: int, cols: int, cell_size_m: float, where: str) -> None:
    """Raise :class:`AreaError` for a grid over :data:`MAX_GRID_SIDE` cells or
    :data:`MAX_EXTENT_M` metres a side."""
    if rows > MAX_GRID_SIDE or cols > MAX_GRID_SIDE:
        raise AreaError(
            f"{where}: the grid would be {rows}x{cols} cells of {cell_size_m:g} m, over the "
            f"{MAX_GRID_SIDE}x{MAX_GRID_SIDE} limit; use larger cells or split the area"
        )
    extent = max(rows, cols) * cell_size_m
    if extent > MAX_EXTENT_M:
        raise AreaError(
            f"{where}: the grid would span {extent / 1000:.1f} km, over the "
            f"{MAX_EXTENT_M / 1000:g} km limit of the local projection; check the cell size unit"
        )
