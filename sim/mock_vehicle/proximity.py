"""The mock's proximity sensor and collision guard, over obstacles the agents are not given.

The obstacles are polygons (GeoJSON, ``[lon, lat]``), seen by the vehicle as walls of unlimited
height. The sensor is a 360-degree scanner: every reading is one OBSTACLE_DISTANCE message of 72
sectors of 5 degrees, north-aligned (``MAV_FRAME_LOCAL_NED``), each the distance (cm) to the
nearest obstacle along the sector's centre bearing, ``max_distance + 1`` where there is none
within range. That is the message both autopilots consume from a companion-side scanner
(ArduPilot's AP_Proximity with ``PRX1_TYPE = 2``, PX4's collision prevention) and the one PX4
streams back out; one message gives the whole picture, where DISTANCE_SENSOR needs one message
per direction. docs/mavlink.md has the field conventions.

The guard is the autopilot's: a move whose straight path would enter an obstacle (closer than
:data:`GUARD_MARGIN_M`) is refused, and a vehicle that would enter one anyway (a target given
before the obstacle was in the way, a position stream) stops at the margin and holds.
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from sim.mock_vehicle.errors import MockVehicleError
from uavfleet.geo.polygon import points_in_any
from uavfleet.mavlink.local_frame import LocalFrame

#: One polygon as (lon, lat) rings, exterior first (what the file holds).
LonLatPolygon = tuple[tuple[tuple[float, float], ...], ...]

SECTORS = 72
SECTOR_DEG = 360.0 / SECTORS
#: The guard keeps the vehicle this far from an obstacle's face (metres).
GUARD_MARGIN_M = 0.5
#: Ray-march step before the bisection that places each return to the centimetre.
_MARCH_M = 0.25
_BISECT = 6


def load_obstacles(path: str | Path) -> tuple[LonLatPolygon, ...]:
    """The Polygon and MultiPolygon geometries of a GeoJSON file (a FeatureCollection, a
    Feature or a bare geometry); raises :class:`MockVehicleError` with the reason."""
    try:
        data = json.loads(Path(path).read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise MockVehicleError(f"cannot read obstacles from {path}: {exc}") from None
    geometries: list[Any]
    if isinstance(data, dict) and data.get("type") == "FeatureCollection":
        geometries = [f.get("geometry") for f in data.get("features") or [] if isinstance(f, dict)]
    elif isinstance(data, dict) and data.get("type") == "Feature":
        geometries = [data.get("geometry")]
    else:
        geometries = [data]
    polygons: list[LonLatPolygon] = []
    for geometry in geometries:
        kind = geometry.get("type") if isinstance(geometry, dict) else None
        coords = geometry.get("coordinates") if isinstance(geometry, dict) else None
        if kind not in ("Polygon", "MultiPolygon") or not isinstance(coords, list):
            raise MockVehicleError(f"{path}: obstacles must be Polygons, got a {kind}")
        for part in coords if kind == "MultiPolygon" else [coords]:
            try:
                rings = tuple(tuple((float(p[0]), float(p[1])) for p in ring) for ring in part)
            except (TypeError, ValueError, IndexError):
                raise MockVehicleError(
                    f"{path}: a polygon ring is not a list of [lon, lat]"
                ) from None
            if not rings or any(len(r) < 4 or r[0] != r[-1] for r in rings):
                raise MockVehicleError(f"{path}: every ring needs 4+ positions, first = last")
            polygons.append(rings)
    return tuple(polygons)


class Surroundings:
    """The obstacles in the vehicle's east/north frame (metres from home): what the sensor
    sees and what the guard keeps the vehicle out of."""

    def __init__(
        self, polygons: Sequence[LonLatPolygon], frame: LocalFrame, range_m: float
    ) -> None:
        self.range_m = range_m
        self._polygons = [
            [np.array([frame.to_en(lat, lon) for lon, lat in ring]) for ring in polygon]
            for polygon in polygons
        ]
        angles = np.radians(np.arange(SECTORS) * SECTOR_DEG)
        self._dirs = np.stack([np.sin(angles), np.cos(angles)], axis=1)  # east, north

    def inside(self, points: npt.ArrayLike) -> npt.NDArray[np.bool_]:
        """``bool [K]``: which east/north points lie in an obstacle."""
        pts = np.asarray(points, dtype=np.float64).reshape(-1, 2)
        if not self._polygons:
            return np.zeros(len(pts), dtype=bool)
        return points_in_any(pts, self._polygons)

    def ranges_m(self, east: float, north: float) -> npt.NDArray[np.float64]:
        """``float [72]``: the distance to the nearest obstacle along each sector's bearing
        (clockwise from north), ``inf`` where none lies within range."""
        steps = np.arange(1, math.ceil(self.range_m / _MARCH_M) + 1) * _MARCH_M
        here = np.array([east, north])
        pts = here + self._dirs[:, None, :] * steps[None, :, None]  # [72, S, 2]
        hit = self.inside(pts.reshape(-1, 2)).reshape(SECTORS, len(steps))
        found = hit.any(axis=1)
        out = np.full(SECTORS, np.inf)
        if not found.any():
            return out
        first = hit.argmax(axis=1)[found]
        hi = steps[first]
        lo = hi - _MARCH_M
        dirs = self._dirs[found]
        for _ in range(_BISECT):  # the face lies between lo (outside) and hi (inside)
            mid = (lo + hi) / 2
            inside = self.inside(here + dirs * mid[:, None])
            hi = np.where(inside, mid, hi)
            lo = np.where(inside, lo, mid)
        out[found] = np.where(hi <= self.range_m, hi, np.inf)
        return out

    def path_blocked(self, start: tuple[float, float], end: tuple[float, float]) -> bool:
        """Whether the straight path from ``start`` to ``end`` comes within the guard margin of
        an obstacle (sampled every few centimetres, and around the end point)."""
        (x0, y0), (x1, y1) = start, end
        n = max(2, math.ceil(math.hypot(x1 - x0, y1 - y0) / 0.05) + 1)
        t = np.linspace(0.0, 1.0, n)[:, None]
        line = np.array([x0, y0]) + t * np.array([x1 - x0, y1 - y0])
        ring = np.array(end) + GUARD_MARGIN_M * self._dirs[:: SECTORS // 8]
        return bool(self.inside(np.vstack([line, ring])).any())

    def encode(self, mav: Any, time_usec: int, east: float, north: float) -> Any:
        """One OBSTACLE_DISTANCE reading at ``(east, north)``."""
        max_cm = min(65534, round(self.range_m * 100))
        distances = [
            max_cm + 1 if math.isinf(d) else min(max_cm, round(d * 100))
            for d in self.ranges_m(east, north)
        ]
        return mav.obstacle_distance_encode(
            time_usec,
            0,  # MAV_DISTANCE_SENSOR_LASER
            distances,
            round(SECTOR_DEG),
            10,
            max_cm,
            SECTOR_DEG,
            0.0,
            1,  # MAV_FRAME_LOCAL_NED: sector 0 is north whatever the heading
        )
