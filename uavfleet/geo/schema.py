"""The two area file forms (docs/geo.md has the full schema and examples).

Origin form (JSON)::

    {"version": 1, "name": "field", "origin": {"lat_deg": -35.362, "lon_deg": 149.164},
     "cell_size_m": 10, "rows": 8, "cols": 10, "heading_deg": 0, "base": [7, 0],
     "obstacles": ["..........", "...##....."]}

``camera: {"hfov_deg", "vfov_deg", "altitude_m"[, "overlap"]}`` may replace ``cell_size_m``;
``base_latlon: [lat, lon]`` may replace ``base``; ``obstacles`` (row strings of ``.`` and ``#``)
is optional.

GeoJSON form: a FeatureCollection (or one Feature, or a bare Polygon/MultiPolygon) with one area
polygon (``"role": "area"``, or the only polygon without a role), any number of no-fly polygons
(``"role": "no-fly"``) and a base Point (``"role": "base"``, or the only point). The area
feature's properties may hold ``name``, ``cell_size_m`` or ``camera``, and ``heading_deg``.
Coordinates are ``[lon, lat]`` as RFC 7946 says.
"""

from __future__ import annotations

import json
import logging
import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from uavfleet.core.grid import Cell
from uavfleet.core.planning import distance_from
from uavfleet.core.scenario import FREE_CHAR, OBSTACLE_CHAR
from uavfleet.geo.area import Area
from uavfleet.geo.errors import (
    AreaError,
    check_grid_size,
    check_latlon,
    finite,
    integer,
    latlon_pair,
    positive,
)
from uavfleet.geo.frame import GridFrame
from uavfleet.geo.polygon import points_in_any

log = logging.getLogger(__name__)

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
CAMERA_KEYS = frozenset({"hfov_deg", "vfov_deg", "altitude_m", "overlap"})
#: Feature roles understood in the GeoJSON form (case-insensitive; ``_`` and spaces read as ``-``).
AREA_ROLES = frozenset({"area"})
NO_FLY_ROLES = frozenset({"no-fly", "nofly", "exclusion", "obstacle"})
BASE_ROLES = frozenset({"base", "home"})
_GEOJSON_TYPES = frozenset({"FeatureCollection", "Feature", "Polygon", "MultiPolygon"})

#: One polygon as read from GeoJSON: its (lon, lat) rings ``float64 [M, 2]``, exterior first.
PolygonRings = list[npt.NDArray[np.float64]]

# --------------------------------------------------------------------------- cell size


def camera_cell_size_m(
    hfov_deg: float, vfov_deg: float, altitude_m: float, overlap: float = 0.0
) -> float:
    """The largest square cell that fits a nadir camera's ground footprint at ``altitude_m``:
    ``min(2 h tan(hfov / 2), 2 h tan(vfov / 2))``, shrunk by ``overlap`` (a fraction in [0, 1))."""
    where = "camera"
    hfov = finite(hfov_deg, "hfov_deg", where)
    vfov = finite(vfov_deg, "vfov_deg", where)
    alt = finite(altitude_m, "altitude_m", where)
    lap = finite(overlap, "overlap", where)
    for label, fov in (("hfov_deg", hfov), ("vfov_deg", vfov)):
        if not 0.0 < fov < 180.0:
            raise AreaError(f"{where}: {label} must be between 0 and 180 degrees, got {fov}")
    if alt <= 0:
        raise AreaError(f"{where}: altitude_m must be positive, got {alt}")
    if not 0.0 <= lap < 1.0:
        raise AreaError(f"{where}: overlap must be a fraction in [0, 1), got {lap}")
    footprint = 2.0 * alt * min(math.tan(math.radians(hfov) / 2), math.tan(math.radians(vfov) / 2))
    return footprint * (1.0 - lap)


def _cell_size(cell_size_m: Any, camera: Any, where: str) -> tuple[float, float | None]:
    """(cell size, survey altitude or None) from exactly one of the two ways to give it."""
    if cell_size_m is not None and camera is not None:
        raise AreaError(f"{where}: give either cell_size_m or camera, not both")
    if cell_size_m is not None:
        return positive(cell_size_m, "cell_size_m", where), None
    if camera is None:
        raise AreaError(
            f"{where}: missing the cell size: give cell_size_m, or camera "
            '{"hfov_deg": .., "vfov_deg": .., "altitude_m": ..}'
        )
    if not isinstance(camera, Mapping):
        raise AreaError(f"{where}: camera must be an object, got {camera!r}")
    unknown = set(camera) - CAMERA_KEYS
    if unknown:
        raise AreaError(f"{where}: unknown camera keys {sorted(unknown)}")
    missing = [k for k in ("hfov_deg", "vfov_deg", "altitude_m") if k not in camera]
    if missing:
        raise AreaError(f"{where}: camera is missing {missing}")
    try:
        size = camera_cell_size_m(
            camera["hfov_deg"], camera["vfov_deg"], camera["altitude_m"], camera.get("overlap", 0.0)
        )
    except AreaError as exc:
        raise AreaError(f"{where}: {exc}") from None
    return size, float(camera["altitude_m"])


# --------------------------------------------------------------------------- origin form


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
    size, altitude = _cell_size(data.get("cell_size_m"), data.get("camera"), where)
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
        base = _locate_base(GridFrame(lat, lon, size, heading), point, rows, cols, where)
    return Area(lat, lon, size, rows, cols, heading, obstacles, base, name, altitude)


def _locate_base(
    frame: GridFrame, point: tuple[float, float], rows: int, cols: int, where: str
) -> Cell:
    row, col = np.floor(frame.latlon_to_rc([point])[0])
    if not (0 <= row < rows and 0 <= col < cols):
        raise AreaError(f"{where}: the base point {list(point)} is outside the {rows}x{cols} grid")
    return Cell(int(row), int(col))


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


# --------------------------------------------------------------------------- GeoJSON form


def _role(properties: Mapping[str, Any]) -> str | None:
    role = properties.get("role")
    if role is None:
        return None
    if not isinstance(role, str):
        raise AreaError(f"a feature's role must be a string, got {role!r}")
    return role.strip().lower().replace("_", "-").replace(" ", "-")


#: Names an old-style (pre RFC 7946) ``crs`` member may carry for plain WGS84 lon/lat.
_WGS84_NAMES = ("CRS84", "EPSG::4326", "EPSG:4326", "4326")


def _check_crs(data: Mapping[str, Any]) -> None:
    """Refuse files exported in a projected CRS: their positions are not degrees."""
    crs = data.get("crs")
    if crs is None:
        return
    name = crs.get("properties", {}).get("name") if isinstance(crs, Mapping) else None
    if not isinstance(name, str) or not name.upper().endswith(_WGS84_NAMES):
        raise AreaError(
            f"GeoJSON crs {name or crs!r} is not WGS84 longitude/latitude; export the file as "
            "EPSG:4326 (RFC 7946 GeoJSON)"
        )


def _features(data: Any) -> list[tuple[Mapping[str, Any], Mapping[str, Any]]]:
    """(geometry, properties) of every feature in a FeatureCollection, Feature or geometry."""
    if not isinstance(data, Mapping):
        raise AreaError(f"GeoJSON must be an object, got {type(data).__name__}")
    _check_crs(data)
    kind = data.get("type")
    if kind == "FeatureCollection":
        items = data.get("features")
        if not isinstance(items, list):
            raise AreaError("GeoJSON FeatureCollection has no 'features' list")
    elif kind == "Feature":
        items = [data]
    elif kind in ("Polygon", "MultiPolygon"):
        return [(data, {})]
    else:
        raise AreaError(
            f"GeoJSON type {kind!r} is not usable; give a FeatureCollection, a Feature or a Polygon"
        )
    out = []
    for i, item in enumerate(items):
        if not isinstance(item, Mapping) or item.get("type") != "Feature":
            raise AreaError(f"GeoJSON feature {i} is not a Feature object")
        geometry = item.get("geometry")
        properties = item.get("properties") or {}
        if not isinstance(geometry, Mapping) or not isinstance(properties, Mapping):
            raise AreaError(f"GeoJSON feature {i} needs a geometry object and properties object")
        out.append((geometry, properties))
    return out


def _position(value: Any, where: str) -> tuple[float, float]:
    if not isinstance(value, list | tuple) or len(value) < 2:
        raise AreaError(f"{where}: a position must be [lon, lat], got {value!r}")
    lon = finite(value[0], "longitude", where)
    lat = finite(value[1], "latitude", where)
    check_latlon(lat, lon, "position", where)
    return lon, lat


def _ring(value: Any, where: str) -> npt.NDArray[np.float64]:
    """One linear ring as ``float64 [M, 2]`` of (lon, lat), checked closed with 3+ corners."""
    if not isinstance(value, list) or len(value) < 4:
        count = len(value) if isinstance(value, list) else 0
        raise AreaError(
            f"{where}: a ring needs at least 4 positions (3 corners and the first repeated), "
            f"got {count}"
        )
    ring = np.array([_position(p, where) for p in value], dtype=np.float64)
    if not np.array_equal(ring[0], ring[-1]):
        raise AreaError(
            f"{where}: the ring is not closed; its last position must repeat the first "
            f"{list(ring[0])}"
        )
    if len(np.unique(ring[:-1], axis=0)) < 3:
        raise AreaError(f"{where}: the ring has fewer than 3 distinct corners")
    return ring


def _polygons(geometry: Mapping[str, Any], where: str) -> list[PolygonRings]:
    """A Polygon or MultiPolygon as a list of polygons, each a list of (lon, lat) rings."""
    kind = geometry.get("type")
    coords = geometry.get("coordinates")
    if kind == "Polygon":
        parts = [coords]
    elif kind == "MultiPolygon":
        if not isinstance(coords, list) or not coords:
            raise AreaError(f"{where}: MultiPolygon coordinates must be a non-empty list")
        parts = coords
    else:
        raise AreaError(f"{where}: expected a Polygon or MultiPolygon, got {kind!r}")
    polygons = []
    for j, part in enumerate(parts):
        if not isinstance(part, list) or not part:
            raise AreaError(f"{where}: polygon {j} has no rings")
        polygons.append([_ring(ring, f"{where}, ring {k}") for k, ring in enumerate(part)])
    return polygons


def _classify(
    data: Any,
) -> tuple[
    list[tuple[list[PolygonRings], Mapping[str, Any]]],
    list[PolygonRings],
    list[tuple[float, float]],
]:
    """Area polygons (with their properties), no-fly polygons and base points (lat, lon)."""
    areas: list[tuple[list[PolygonRings], Mapping[str, Any]]] = []
    no_fly: list[PolygonRings] = []
    bases: list[tuple[float, float]] = []
    for i, (geometry, props) in enumerate(_features(data)):
        where = f"GeoJSON feature {i}"
        role = _role(props)
        kind = geometry.get("type")
        if kind == "Point" and (role is None or role in BASE_ROLES):
            lon, lat = _position(geometry.get("coordinates"), where)
            bases.append((lat, lon))
        elif kind in ("Polygon", "MultiPolygon") and (role is None or role in AREA_ROLES):
            areas.append((_polygons(geometry, where), props))
        elif kind in ("Polygon", "MultiPolygon") and role in NO_FLY_ROLES:
            no_fly.extend(_polygons(geometry, where))
        else:
            raise AreaError(
                f"{where}: a {kind} with role {role!r} is not understood; use a Polygon with "
                '"role": "area" or "no-fly", and a Point with "role": "base"'
            )
    return areas, no_fly, bases


def _fit_grid(
    polygons: list[PolygonRings], size: float, heading: float, where: str
) -> tuple[GridFrame, int, int]:
    """The grid frame and size that cover ``polygons``: their bounding box in the grid's own
    rotated frame, whose north-west corner becomes the origin."""
    # Measured on a provisional projection around the first corner; the area's own projection
    # is then centred on the grid origin.
    first_lon, first_lat = polygons[0][0][0]
    provisional = GridFrame(float(first_lat), float(first_lon), size, heading)
    corners = np.concatenate([ring for polygon in polygons for ring in polygon])
    rc = provisional.latlon_to_rc(corners[:, ::-1])
    low, high = rc.min(axis=0), rc.max(axis=0)
    # A tolerance so a polygon drawn exactly n cells wide gives n, not n + 1, cells.
    rows, cols = (max(1, math.ceil(extent - 1e-6)) for extent in high - low)
    check_grid_size(rows, cols, size, where)
    origin_lat, origin_lon = provisional.rc_to_latlon(low[None])[0]
    return GridFrame(float(origin_lat), float(origin_lon), size, heading), rows, cols


def _centres_in(
    frame: GridFrame, rows: int, cols: int, polygons: list[PolygonRings]
) -> npt.NDArray[np.bool_]:
    """``bool [rows, cols]``: cells whose centre lies in any of ``polygons``."""
    if not polygons:
        return np.zeros((rows, cols), dtype=bool)
    centres_rc = np.stack(np.meshgrid(np.arange(rows), np.arange(cols), indexing="ij"), -1)
    centres_xy = frame.rc_to_xy(centres_rc.reshape(-1, 2) + 0.5)
    projected = [[frame.latlon_to_xy(ring[:, ::-1]) for ring in poly] for poly in polygons]
    return points_in_any(centres_xy, projected).reshape(rows, cols)


def area_from_geojson(
    data: Mapping[str, Any],
    *,
    cell_size_m: float | None = None,
    camera: Mapping[str, Any] | None = None,
    heading_deg: float | None = None,
    base_latlon: tuple[float, float] | None = None,
    name: str | None = None,
    default_name: str = "area",
    drop_unreachable: bool = False,
) -> Area:
    """Grid an area polygon: cells whose centre is outside it or inside a no-fly polygon become
    obstacles. Keyword arguments override the area feature's properties."""
    areas, no_fly, bases = _classify(data)
    if not areas:
        raise AreaError('GeoJSON has no area polygon (a Polygon feature with "role": "area")')
    if len(areas) > 1:
        raise AreaError(
            f"GeoJSON has {len(areas)} area polygons; mark the one area with "
            '"role": "area" and no-fly zones with "role": "no-fly" (or use one MultiPolygon)'
        )
    polygons, props = areas[0]
    if name is None:
        name = props.get("name", default_name)
    if not isinstance(name, str) or not name:
        raise AreaError(f"area name must be a non-empty string, got {name!r}")
    where = f"area {name!r}"
    if cell_size_m is None and camera is None:
        cell_size_m, camera = props.get("cell_size_m"), props.get("camera")
    size, altitude = _cell_size(cell_size_m, camera, where)
    if heading_deg is None:
        heading_deg = props.get("heading_deg", 0.0)
    heading = finite(heading_deg, "heading_deg", where) % 360.0
    if base_latlon is not None:
        base_point = latlon_pair(list(base_latlon), "base_latlon", where)
    elif len(bases) == 1:
        base_point = bases[0]
    else:
        raise AreaError(
            f'{where}: need exactly one base Point feature ("role": "base"), found '
            f"{len(bases)}; or pass base_latlon"
        )

    frame, rows, cols = _fit_grid(polygons, size, heading, where)
    blocked = _centres_in(frame, rows, cols, no_fly)
    obstacles = ~_centres_in(frame, rows, cols, polygons) | blocked
    if obstacles.all():
        raise AreaError(
            f"{where}: no cell centre lies inside the area and outside the no-fly zones; "
            f"the cells ({size:g} m) may be too large for the polygon"
        )
    base = _locate_base(frame, base_point, rows, cols, where)
    if obstacles[base]:
        why = "inside a no-fly zone" if blocked[base] else "outside the area polygon"
        raise AreaError(
            f"{where}: the base point {list(base_point)} falls in cell {list(base)}, whose centre "
            f"is {why}"
        )
    if drop_unreachable:
        unreachable = ~obstacles & (distance_from(obstacles, base) < 0)
        if unreachable.any():
            count = int(unreachable.sum())
            log.warning(
                "%s: %d free cells cut off from the base become obstacles",
                where,
                count,
                extra={"event": {"area": name, "dropped_cells": count}},
            )
            obstacles |= unreachable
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
        altitude,
    )


# --------------------------------------------------------------------------- files


def load_area(path: str | Path) -> Area:
    """Load an area file in either form (a GeoJSON ``type`` tells them apart)."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise AreaError(f"cannot read area file {path}: {exc.strerror or exc}") from None
    except UnicodeDecodeError:
        raise AreaError(f"{path}: not a UTF-8 text file") from None
    try:
        data = json.loads(text)
    except json.JSONDecodeError as exc:
        raise AreaError(f"{path}: not valid JSON ({exc.msg} at line {exc.lineno})") from None
    try:
        if isinstance(data, Mapping) and data.get("type") in _GEOJSON_TYPES:
            return area_from_geojson(data, default_name=path.stem)
        return area_from_dict(data, default_name=path.stem)
    except AreaError as exc:
        raise AreaError(f"{path}: {exc}") from None
