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
from uavfleet.geo.kml import ZIP_MAGIC, area_from_kml
from uavfleet.geo.origin import area_from_dict

KML_SUFFIXES = frozenset({".kml", ".kmz"})


def _is_kml(path: Path, raw: bytes) -> bool:
    """By suffix, or by content for a file named otherwise: a zip is a KMZ, XML is KML."""
    head = raw[:64].lstrip(b"\xef\xbb\xbf \t\r\n")
    return path.suffix.lower() in KML_SUFFIXES or raw.startswith(ZIP_MAGIC) or head[:1] == b"<"


def load_area(path: str | Path, **options: Unpack[DrawnOptions]) -> Area:
    """Load an area file: KML or KMZ (Google Earth), GeoJSON, or the origin form (a GeoJSON
    ``type`` tells the two JSON forms apart). ``options``
    (:class:`~uavfleet.geo.drawing.DrawnOptions`) override a drawn area's own settings; the
    origin form has no use for them and refuses them. Every error is an :class:`AreaError`
    naming the file."""
    path = Path(path)
    try:
        raw = path.read_bytes()
    except OSError as exc:
        raise AreaError(f"cannot read area file {path}: {exc.strerror or exc}") from None
    try:
        if _is_kml(path, raw):
            return area_from_kml(raw, default_name=path.stem, **options)
        return _load_json(path, raw, options)
    except AreaError as exc:
        raise AreaError(f"{path}: {exc}") from None


def _load_json(path: Path, raw: bytes, options: DrawnOptions) -> Area:
    try:
        data = json.loads(raw.decode("utf-8"))
    except UnicodeDecodeError:
        raise AreaError("not a UTF-8 text file") from None
    except json.JSONDecodeError as exc:
        raise AreaError(f"not valid JSON ({exc.msg} at line {exc.lineno})") from None
    if isinstance(data, Mapping) and data.get("type") in GEOJSON_TYPES:
        return area_from_geojson(data, default_name=path.stem, **options)
    if given(options):
        raise AreaError(
            f"{sorted(given(options))} apply to drawn areas (GeoJSON, KML); an origin-form area "
            "gives its own cell size, heading and base"
        )
    return area_from_dict(data, default_name=path.stem)
