"""Area files: the one way to load an area, whatever form the file is in."""

from __future__ import annotations

import json
from collections.abc import Mapping
from pathlib import Path
from typing import Unpack

from uavfleet.geo.area import Area
from uavfleet.geo.drawing import DrawnOptions, given
from uavfleet.geo.errors import AreaError
from uavfleet.geo.geojson import GEOJSON_TYPES, area_from_geojson
from uavfleet.geo.origin import area_from_dict


def load_area(path: str | Path, **options: Unpack[DrawnOptions]) -> Area:
    """Load an area file: an origin-form JSON or a GeoJSON (a GeoJSON ``type`` tells them
    apart). ``options`` (:class:`~uavfleet.geo.drawing.DrawnOptions`) override a drawn area's
    own settings; the origin form has no use for them and refuses them. Every error is an
    :class:`AreaError` naming the file."""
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
        if isinstance(data, Mapping) and data.get("type") in GEOJSON_TYPES:
            return area_from_geojson(data, default_name=path.stem, **options)
        if given(options):
            raise AreaError(
                f"{sorted(given(options))} apply to drawn areas (GeoJSON, KML); an origin-form "
                "area gives its own cell size, heading and base"
            )
        return area_from_dict(data, default_name=path.stem)
    except AreaError as exc:
        raise AreaError(f"{path}: {exc}") from None
