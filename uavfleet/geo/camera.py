"""The cell size, given in metres or derived from a nadir camera's footprint."""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

from uavfleet.geo.errors import AreaError, finite, positive

CAMERA_KEYS = frozenset({"hfov_deg", "vfov_deg", "altitude_m", "overlap"})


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


def cell_size(cell_size_m: Any, camera: Any, where: str) -> tuple[float, float | None]:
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
