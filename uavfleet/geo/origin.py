"""The origin form of an area file (docs/geo.md has the full schema and examples)::

    {"version": 1, "name": "field", "origin": {"lat_deg": -35.362, "lon_deg": 149.164},
     "cell_size_m": 10, "rows": 8, "cols": 10, "heading_deg": 0, "base": [7, 0],
     "obstacles": ["..........", "...##....."]}

``camera: {"hfov_deg", "vfov_deg", "altitude_m"[, "overlap"]}`` may replace ``cell_size_m``;
``base_latlon: [lat, lon]`` may replace ``base``; ``obstacles`` (row strings of ``.`` and ``#``)
is optional.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
import numpy.typing as npt

from uavfleet.core.grid import Cell
from uavfleet.core.scenario import FREE_CHAR, OBSTACLE_CHAR
from uavfleet.geo.area import Area
from uavfleet.geo.camera import cell_size
from uavfleet.geo.errors import AreaError, check_grid_size, finite, integer, latlon_pair
from uavfleet.geo.frame import GridFrame
from uavfleet.geo.gridding import locate_base

AREA_FORMAT_VERSION = 1
ORIGIN_KEYS = frozenset(
    {
        "version",
        "name",
        "origin",
        "cell_size_m",
        "camera",
        "altitude_m",
        "rows",
        "cols",
        "heading_deg",
        "base",
        "base_latlon",
        "obstacles",
    }
)


def _obstacle_rows(value: Any, rows: int, cols: int, where: str) -> npt.NDArray[np.bool_]:
    if not isinstance(value, list) or not all(isinstance(r, str) for r in value):
        raise AreaError(f"{where}: obstacles must be a list of row strings of '.' and '#'")
    if len(value) != rows:
        raise AreaError(f"{where}: obstacles has {len(value)} rows, the grid has {rows}")
    for i, row in enumerate(value):
        if len(row) != cols:
            raise AreaError(f"{where}: obstacles row {i} has {len(row)} cells, the grid has {cols}")
        bad = set(row) - {OBSTACLE_CHAR, FREE_CHAR}
        if bad:
            raise AreaError(
                f"{where}: unknown character(s) {sorted(bad)} in obstacles row {i}; use "
                f"'{OBSTACLE_CHAR}' for obstacles and '{FREE_CHAR}' for free cells"
            )
    return np.array([[ch == OBSTACLE_CHAR for ch in row] for row in value], dtype=bool).reshape(
        rows, cols
    )


def area_from_dict(data: Mapping[str, Any], default_name: str = "area") -> Area:
    """Parse the origin form; raises :class:`AreaError` naming the problem."""
    if not isinstance(data, Mapping):
        raise AreaError(f"an area must be a JSON object, got {type(data).__name__}")
    name = data.get("name", default_name)
    if not isinstance(name, str) or not name:
        raise AreaError(f"area name must be a non-empty string, got {name!r}")
    where = f"area {name!r}"
    unknown = set(data) - ORIGIN_KEYS
    if unknown:
        raise AreaError(f"{where}: unknown keys {sorted(unknown)}")
    version = data.get("version", AREA_FORMAT_VERSION)
    if version != AREA_FORMAT_VERSION:
        raise AreaError(f"{where}: area format version {version!r} is not supported (want 1)")
    for key in ("origin", "rows", "cols"):
        if key not in data:
            raise AreaError(f"{where}: missing key {key!r}")
    origin = data["origin"]
    if not isinstance(origin, Mapping) or set(origin) != {"lat_deg", "lon_deg"}:
        raise AreaError(
            f'{where}: origin must be {{"lat_deg": .., "lon_deg": ..}} (the grid\'s north-west '
            f"corner), got {origin!r}"
        )
    lat = finite(origin["lat_deg"], "origin lat_deg", where)
    lon = finite(origin["lon_deg"], "origin lon_deg", where)
    size, altitude = cell_size(data.get("cell_size_m"), data.get("camera"), where)
    if "altitude_m" in data:
        if altitude is not None:
            raise AreaError(f"{where}: give the altitude once, in camera.altitude_m")
        altitude = finite(data["altitude_m"], "altitude_m", where)
    rows = integer(data["rows"], "rows", where)
    cols = integer(data["cols"], "cols", where)
    if rows < 1 or cols < 1:
        raise AreaError(f"{where}: rows and cols must be positive, got {rows}x{cols}")
    check_grid_size(rows, cols, size, where)
    heading = finite(data.get("heading_deg", 0.0), "heading_deg", where)
    if "obstacles" in data:
        obstacles = _obstacle_rows(data["obstacles"], rows, cols, where)
    else:
        obstacles = np.zeros((rows, cols), dtype=bool)
    has_base, has_latlon = "base" in data, "base_latlon" in data
    if has_base == has_latlon:
        raise AreaError(f"{where}: give the base as exactly one of base [row, col] or base_latlon")
    if has_base:
        raw = data["base"]
        if (
            not isinstance(raw, list)
            or len(raw) != 2
            or not all(isinstance(v, int) and not isinstance(v, bool) for v in raw)
        ):
            raise AreaError(f"{where}: base must be [row, col] integers, got {raw!r}")
        base = Cell(raw[0], raw[1])
    else:
        point = latlon_pair(data["base_latlon"], "base_latlon", where)
        base = locate_base(GridFrame(lat, lon, size, heading), point, rows, cols, where)
    return Area(lat, lon, size, rows, cols, heading, obstacles, base, name, altitude)


def area_to_dict(area: Area) -> dict[str, Any]:
    data: dict[str, Any] = {
        "version": AREA_FORMAT_VERSION,
        "name": area.name,
        "origin": {"lat_deg": area.origin_lat_deg, "lon_deg": area.origin_lon_deg},
        "cell_size_m": area.cell_size_m,
        "rows": area.rows,
        "cols": area.cols,
        "heading_deg": area.heading_deg,
        "base": list(area.base_cell),
        "obstacles": [
            "".join(OBSTACLE_CHAR if blocked else FREE_CHAR for blocked in row)
            for row in area.obstacles
        ],
    }
    if area.altitude_m is not None:
        data["altitude_m"] = area.altitude_m
    return data
