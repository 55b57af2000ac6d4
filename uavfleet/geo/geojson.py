"""The GeoJSON form of an area file (RFC 7946; docs/geo.md has the schema and examples).

A FeatureCollection (or one Feature, or a bare Polygon/MultiPolygon) with one area polygon
(``"role": "area"``, or the only polygon without a role), any number of no-fly polygons
(``"role": "no-fly"``) and a base Point (``"role": "base"``, or the only point). The area
feature's properties may hold ``name``, ``cell_size_m`` or ``camera``, and ``heading_deg``.
Coordinates are ``[lon, lat]`` as RFC 7946 says.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, Unpack

import numpy as np
import numpy.typing as npt

from uavfleet.geo.area import Area
from uavfleet.geo.drawing import (
    AREA_ROLES,
    BASE_ROLES,
    NO_FLY_ROLES,
    Drawing,
    DrawnOptions,
    DrawnPolygon,
    normal_role,
)
from uavfleet.geo.errors import AreaError, lonlat
from uavfleet.geo.gridding import grid_drawing
from uavfleet.geo.validity import check_ring, check_ring_length

GEOJSON_TYPES = frozenset({"FeatureCollection", "Feature", "Polygon", "MultiPolygon"})


def _role(properties: Mapping[str, Any]) -> str | None:
    role = properties.get("role")
    if role is None:
        return None
    if not isinstance(role, str):
        raise AreaError(f"a feature's role must be a string, got {role!r}")
    return normal_role(role)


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


def _ring(value: Any, where: str) -> npt.NDArray[np.float64]:
    """One linear ring as ``float64 [M, 2]`` of (lon, lat), checked closed with 3+ corners."""
    check_ring_length(len(value) if isinstance(value, list) else 0, where)
    ring = np.array([lonlat(p, where) for p in value], dtype=np.float64)
    check_ring(ring, where)
    return ring


def _polygons(geometry: Mapping[str, Any], where: str) -> list[DrawnPolygon]:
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
        rings = [_ring(ring, f"{where}, ring {k}") for k, ring in enumerate(part)]
        label = f"{where}, polygon {j}" if kind == "MultiPolygon" else where
        polygons.append(DrawnPolygon(label, rings))
    return polygons


def _classify(
    data: Any,
) -> tuple[
    list[tuple[list[DrawnPolygon], Mapping[str, Any]]],
    list[DrawnPolygon],
    list[tuple[float, float]],
]:
    """Area polygons (with their properties), no-fly polygons and base points (lat, lon)."""
    areas: list[tuple[list[DrawnPolygon], Mapping[str, Any]]] = []
    no_fly: list[DrawnPolygon] = []
    bases: list[tuple[float, float]] = []
    for i, (geometry, props) in enumerate(_features(data)):
        where = f"GeoJSON feature {i}"
        role = _role(props)
        kind = geometry.get("type")
        if kind == "Point" and (role is None or role in BASE_ROLES):
            lon, lat = lonlat(geometry.get("coordinates"), where)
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


def area_from_geojson(
    data: Mapping[str, Any], *, default_name: str = "area", **options: Unpack[DrawnOptions]
) -> Area:
    """Grid an area polygon: cells whose centre is outside it or inside a no-fly polygon become
    obstacles. Keyword arguments (:class:`DrawnOptions`) override the area feature's
    properties."""
    areas, no_fly, bases = _classify(data)
    if not areas:
        raise AreaError('GeoJSON has no area polygon (a Polygon feature with "role": "area")')
    if len(areas) > 1:
        raise AreaError(
            f"GeoJSON has {len(areas)} area polygons; mark the one area with "
            '"role": "area" and no-fly zones with "role": "no-fly" (or use one MultiPolygon)'
        )
    polygons, props = areas[0]
    drawing = Drawing(polygons, no_fly, bases, props, 'base Point feature ("role": "base")')
    return grid_drawing(drawing, options, default_name)
