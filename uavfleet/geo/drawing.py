"""An area as drawn in a GIS tool: the polygons, no-fly zones and base point that the GeoJSON and
KML readers find, and the settings a caller may override (:class:`DrawnOptions`)."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, NamedTuple, TypedDict

import numpy as np
import numpy.typing as npt

from uavfleet.geo.camera import cell_size
from uavfleet.geo.errors import AreaError, finite, latlon_pair

FloatArray = npt.NDArray[np.float64]

#: What a drawn shape is for, by its role (GeoJSON) or name (KML), read by :func:`normal_role`.
AREA_ROLES = frozenset({"area"})
NO_FLY_ROLES = frozenset({"no-fly", "nofly", "exclusion", "obstacle"})
BASE_ROLES = frozenset({"base", "home"})


def normal_role(text: str) -> str:
    """Roles are case-insensitive, and ``_`` or spaces read as ``-``: "No_Fly" is "no-fly"."""
    return text.strip().lower().replace("_", "-").replace(" ", "-")


class DrawnOptions(TypedDict, total=False):
    """Keyword overrides for a drawn area; each one given (not None) wins over the file's own."""

    cell_size_m: float | None
    camera: Mapping[str, Any] | None
    heading_deg: float | None
    base_latlon: tuple[float, float] | None
    name: str | None
    #: Turn free cells cut off from the base into obstacles (with a warning) instead of raising.
    drop_unreachable: bool


def given(options: Mapping[str, Any]) -> dict[str, Any]:
    """The options actually set (None and False are "not given"); a misspelt one is a TypeError,
    as a wrong keyword argument would be."""
    unknown = set(options) - set(DrawnOptions.__annotations__)
    if unknown:
        raise TypeError(f"unknown area option(s) {sorted(unknown)}")
    return {
        key: value for key, value in options.items() if value is not None and value is not False
    }


class DrawnPolygon(NamedTuple):
    """One drawn polygon: its (lon, lat) rings ``float64 [M, 2]``, exterior first, and where it
    came from in the file (for messages)."""

    where: str
    rings: list[FloatArray]


@dataclass(frozen=True)
class Drawing:
    """What a drawn area file holds, in WGS84 degrees."""

    polygons: list[DrawnPolygon]
    no_fly: list[DrawnPolygon]
    #: (lat, lon) of every base point found.
    bases: list[tuple[float, float]]
    #: The file's own settings: ``name``, ``cell_size_m`` or ``camera``, ``heading_deg``.
    properties: Mapping[str, Any]
    #: How this format marks the base, for the message when it is missing or repeated.
    base_help: str
    #: Whether a file without a base is fine (the gridder then places it, see docs/geo.md).
    base_optional: bool = False


@dataclass(frozen=True)
class Settings:
    """A drawing's settings once the options and the file's properties are merged and checked."""

    name: str
    cell_size_m: float
    altitude_m: float | None
    heading_deg: float
    #: (lat, lon), or None for a drawing whose base is optional and not given.
    base_point: tuple[float, float] | None
    drop_unreachable: bool


def settings(drawing: Drawing, options: Mapping[str, Any], default_name: str) -> Settings:
    """Options (:class:`DrawnOptions`) first, then the file's properties, then the defaults;
    raises :class:`AreaError`."""
    options = given(options)
    props = drawing.properties
    name = options.get("name")
    if name is None:
        name = props.get("name", default_name)
    if not isinstance(name, str) or not name:
        raise AreaError(f"area name must be a non-empty string, got {name!r}")
    where = f"area {name!r}"
    size_m, camera = options.get("cell_size_m"), options.get("camera")
    if size_m is None and camera is None:
        size_m, camera = props.get("cell_size_m"), props.get("camera")
    size, altitude = cell_size(size_m, camera, where)
    heading = options.get("heading_deg")
    if heading is None:
        heading = props.get("heading_deg", 0.0)
    heading = finite(heading, "heading_deg", where) % 360.0
    base_latlon = options.get("base_latlon")
    if base_latlon is not None:
        base: tuple[float, float] | None = latlon_pair(list(base_latlon), "base_latlon", where)
    elif len(drawing.bases) == 1 or (drawing.base_optional and not drawing.bases):
        base = drawing.bases[0] if drawing.bases else None
    else:
        need = "at most" if drawing.base_optional else "exactly"
        raise AreaError(
            f"{where}: need {need} one {drawing.base_help}, found {len(drawing.bases)}; "
            "or pass base_latlon"
        )
    return Settings(name, size, altitude, heading, base, bool(options.get("drop_unreachable")))
