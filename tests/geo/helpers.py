"""Helpers that place points on the ellipsoid with pyproj's Geod only, independently of geo, and
one small area the tests share."""

from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

import numpy as np
from pyproj import Geod

from uavfleet.geo import Area

GEOD = Geod(ellps="WGS84")


def offset(lat: float, lon: float, x_east_m: float, y_north_m: float) -> tuple[float, float]:
    """(lat, lon) of the point x m east and y m north of (lat, lon), along the geodesic with that
    initial bearing (the azimuthal-equidistant meaning of local metres)."""
    dist = math.hypot(x_east_m, y_north_m)
    if dist == 0:
        return lat, lon
    az = math.degrees(math.atan2(x_east_m, y_north_m))
    lon2, lat2, _ = GEOD.fwd(lon, lat, az, dist)
    return lat2, lon2


def rotate(x: float, y: float, heading_deg: float) -> tuple[float, float]:
    """(x, y) turned clockwise (seen from above) by heading_deg."""
    t = math.radians(heading_deg)
    return x * math.cos(t) + y * math.sin(t), -x * math.sin(t) + y * math.cos(t)


def paddock(heading=20.0, lat=51.5, lon=-0.12) -> Area:
    obstacles = np.zeros((5, 7), dtype=bool)
    obstacles[1:3, 3] = True
    return Area(lat, lon, 12.5, 5, 7, heading, obstacles, (4, 0), name="paddock")


#: ``uavfleet fly`` but for its area: bad input must stop it before it connects to anything.
FLY = "fly --vehicle udpin:127.0.0.1:14999 --id 0 --uavs 1 --mission m --policy baseline:greedy"


def uavfleet(*args: str, cwd: Path) -> subprocess.CompletedProcess[str]:
    """The CLI in a fresh interpreter, as a user runs it from ``cwd``."""
    return subprocess.run(
        [sys.executable, "-m", "uavfleet", *args],
        cwd=cwd,
        capture_output=True,
        text=True,
        timeout=180,
    )
