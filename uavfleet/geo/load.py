"""Area files: the one way to load an area, whatever form the file is in."""

from __future__ import annotations

import json
from collections.abc import Mapping
from pathlib import Path

from uavfleet.geo.area import Area
from uavfleet.geo.errors import AreaError
from uavfleet.geo.geojson import GEOJSON_TYPES, area_from_geojson
from uavfleet.geo.origin import area_from_dict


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
        if isinstance(data, Mapping) and data.get("type") in GEOJSON_TYPES:
            return area_from_geojson(data, default_name=path.stem)
        return area_from_dict(data, default_name=path.stem)
    except AreaError as exc:
        raise AreaError(f"{path}: {exc}") from None
