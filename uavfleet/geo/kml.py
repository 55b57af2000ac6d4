"""The KML and KMZ forms of an area file, as Google Earth saves them (docs/geo.md).

One polygon placemark is the area: its outer boundary the area, its inner boundaries no-fly
zones (cells whose centre lies in one are obstacles). More polygon placemarks whose name starts
with a no-fly role (``no-fly``, ``exclusion``, ...) are no-fly zones too. A point placemark named
``base`` (or ``home``) is the base; without one the base goes to the free cell nearest the
area's first corner, and a warning says which. The cell size is an option (``cell_size_m`` or
``camera``, the CLI's ``--cell-size-m``), else :data:`DEFAULT_CELL_SIZE_M`; the heading is 0
unless given. Altitudes in the coordinates are ignored: an area is flat.

fastkml reads the file into its KML model; the coordinates are taken from that model as written
(fastkml's geometry view silently drops a ``nan`` position) and checked here. Anything else a
file holds, a path, an overlay, a network link, a point not named ``base``, is refused by name.
"""

from __future__ import annotations

import io
import zipfile
from collections.abc import Iterator, Mapping, Sequence
from typing import Any, Unpack

import numpy as np
from fastkml import config, containers, features
from fastkml import geometry as kml_geometry
from fastkml.exceptions import FastKMLError
from fastkml.kml import KML
from lxml import etree

from uavfleet.geo.area import Area
from uavfleet.geo.drawing import (
    BASE_ROLES,
    NO_FLY_ROLES,
    Drawing,
    DrawnOptions,
    DrawnPolygon,
    normal_role,
)
from uavfleet.geo.errors import AreaError, lonlat
from uavfleet.geo.gridding import grid_drawing
from uavfleet.geo.validity import FloatArray, check_ring, check_ring_length

#: Metres; the cell size of a KML area when no option gives one (KML has no field for it).
DEFAULT_CELL_SIZE_M = 10.0
#: Bytes; a larger .kml (or one inside a .kmz) is refused, so a zip bomb cannot fill memory.
MAX_KML_BYTES = 16 * 1024 * 1024
ZIP_MAGIC = b"PK\x03\x04"
#: No entities, no DTD, no network, libxml2's size limits on: an area file is plain KML.
_PARSER = etree.XMLParser(resolve_entities=False, load_dtd=False, no_network=True)


def kml_document(data: bytes) -> bytes:
    """The KML text of a .kml file, or of a .kmz archive's main document: ``doc.kml``, else the
    first ``.kml`` at the archive's root, else the first anywhere (as Google Earth reads it)."""
    if not data.startswith(ZIP_MAGIC):
        text = data
    else:
        try:
            with zipfile.ZipFile(io.BytesIO(data)) as archive:
                docs = [i for i in archive.infolist() if i.filename.lower().endswith(".kml")]
                at_root = [i for i in docs if "/" not in i.filename]
                named = [i for i in at_root if i.filename.lower() == "doc.kml"]
                if not docs:
                    raise AreaError("the KMZ archive holds no .kml document")
                info = (named or at_root or docs)[0]
                if info.file_size > MAX_KML_BYTES:
                    raise AreaError(f"{info.filename} in the KMZ is over {MAX_KML_BYTES} bytes")
                with archive.open(info) as member:
                    text = member.read(MAX_KML_BYTES + 1)
        except (zipfile.BadZipFile, RuntimeError, NotImplementedError, OSError, EOFError) as exc:
            raise AreaError(f"not a KMZ archive that can be read: {exc}") from None
    if len(text) > MAX_KML_BYTES:
        raise AreaError(f"the KML document is over {MAX_KML_BYTES} bytes")
    return text


def _parse(text: bytes) -> KML:
    try:
        root = etree.fromstring(text, _PARSER)
    except etree.XMLSyntaxError as exc:
        raise AreaError(f"not a KML file: broken XML ({exc})") from None
    tag = etree.QName(root).localname
    if tag != "kml":
        raise AreaError(f"not a KML file: its root element is <{tag}>, not <kml>")
    ns = f"{{{etree.QName(root).namespace}}}" if etree.QName(root).namespace else ""
    try:
        return KML.class_from_element(
            ns=ns, name_spaces={**config.NAME_SPACES, "kml": ns}, element=root, strict=True
        )
    except (FastKMLError, ValueError, TypeError, AttributeError) as exc:
        raise AreaError(f"KML that fastkml cannot read: {exc}") from None


def _placemarks(items: Sequence[Any]) -> Iterator[features.Placemark]:
    """Every placemark, through Documents and Folders; anything else is refused."""
    for item in items:
        if isinstance(item, containers.Document | containers.Folder):
            yield from _placemarks(item.features)
        elif isinstance(item, features.Placemark):
            yield item
        else:
            raise AreaError(
                f"KML {type(item).__name__} {getattr(item, 'name', None)!r} is not understood; "
                "an area file holds polygon placemarks and a point placemark named 'base'"
            )


def _shapes(geom: Any, where: str) -> list[Any]:
    """A placemark's geometry as its points and polygons (MultiGeometry flattened)."""
    if geom is None:
        raise AreaError(f"{where}: the placemark has no geometry fastkml can read")
    if isinstance(geom, kml_geometry.MultiGeometry):
        return [s for part in geom.kml_geometries for s in _shapes(part, where)]
    if isinstance(geom, kml_geometry.Point | kml_geometry.Polygon):
        return [geom]
    raise AreaError(
        f"{where}: a {type(geom).__name__} is not understood; draw the area and no-fly zones "
        "as polygons and the base as a point"
    )


def _coords(line: Any, where: str) -> list[tuple[float, float]]:
    coords = getattr(getattr(line, "kml_coordinates", None), "coords", None) or []
    for position in coords:
        if len(position) not in (2, 3):
            raise AreaError(f"{where}: a position must be lon,lat[,alt], got {position!r}")
    return [lonlat(position, where) for position in coords]


def _ring(boundary: Any, where: str) -> FloatArray:
    ring = getattr(boundary, "kml_geometry", None)
    if not isinstance(ring, kml_geometry.LinearRing):
        raise AreaError(f"{where}: the boundary holds no LinearRing")
    positions = _coords(ring, where)
    check_ring_length(len(positions), where)
    array = np.array(positions, dtype=np.float64)
    check_ring(array, where)
    return array


def _polygon(polygon: kml_geometry.Polygon, where: str) -> DrawnPolygon:
    if polygon.outer_boundary is None:
        raise AreaError(f"{where}: the polygon has no outer boundary")
    rings = [_ring(polygon.outer_boundary, f"{where}, outer boundary")]
    for k, inner in enumerate(polygon.inner_boundaries or ()):
        rings.append(_ring(inner, f"{where}, inner boundary {k}"))
    return DrawnPolygon(where, rings)


def _is(role: str, roles: frozenset[str]) -> bool:
    """``no-fly barn`` has the no-fly role: a name says its role first."""
    return any(role == r or role.startswith((f"{r}-", f"{r}:")) for r in roles)


def drawing_from_kml(data: bytes) -> Drawing:
    """The area, no-fly zones and base of a KML or KMZ file's bytes."""
    document = _parse(kml_document(data))
    areas: list[tuple[str | None, list[DrawnPolygon]]] = []
    no_fly: list[DrawnPolygon] = []
    bases: list[tuple[float, float]] = []
    for i, placemark in enumerate(_placemarks(document.features)):
        name = placemark.name
        role = normal_role(name or "")
        where = f"KML placemark {i} {name!r}"
        shapes = _shapes(placemark.kml_geometry, where)
        points = [s for s in shapes if isinstance(s, kml_geometry.Point)]
        kml_polygons = [s for s in shapes if isinstance(s, kml_geometry.Polygon)]
        if points and (kml_polygons or not _is(role, BASE_ROLES)):
            raise AreaError(
                f"{where}: a point is only understood as the base, alone in a placemark "
                "named 'base'"
            )
        for point in points:
            positions = _coords(point, where)
            if len(positions) != 1:
                raise AreaError(f"{where}: the point needs one lon,lat position")
            lon, lat = positions[0]
            bases.append((lat, lon))
        labelled = [
            _polygon(p, f"{where}, polygon {j}" if len(kml_polygons) > 1 else where)
            for j, p in enumerate(kml_polygons)
        ]
        if labelled and _is(role, NO_FLY_ROLES):
            no_fly.extend(labelled)
        elif labelled:
            areas.append((name, labelled))
    if len(areas) != 1:
        names = [name for name, _ in areas]
        raise AreaError(
            f"KML has {len(areas)} area polygon placemarks {names}; keep one for the area and "
            "name the no-fly ones 'no-fly ...'"
            if areas
            else "KML has no polygon placemark for the area"
        )
    name, polygons = areas[0]
    properties: Mapping[str, Any] = {"cell_size_m": DEFAULT_CELL_SIZE_M}
    if name:
        properties = {**properties, "name": name}
    return Drawing(
        polygons, no_fly, bases, properties, "point placemark named 'base'", base_optional=True
    )


def area_from_kml(
    data: bytes, *, default_name: str = "area", **options: Unpack[DrawnOptions]
) -> Area:
    """Grid the area of a KML or KMZ file (its bytes); options override as for GeoJSON."""
    return grid_drawing(drawing_from_kml(data), options, default_name)
