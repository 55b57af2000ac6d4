"""Drawn polygons are checked before they are gridded, and refused with the reason.

The even-odd fill of :mod:`uavfleet.geo.polygon` gives *an* answer for any ring, so a bow-tie, a
hole outside its shell or a ring with no area would silently turn cells into obstacles. GEOS
(through shapely) says what is wrong and where; the checks run on the rings projected to the
area's local metres, where the antimeridian does not exist, and the place is reported back in
degrees.
"""

from __future__ import annotations

import re
from collections.abc import Sequence

import numpy as np
import numpy.typing as npt
import shapely

from uavfleet.geo.errors import AreaError
from uavfleet.geo.frame import GridFrame

FloatArray = npt.NDArray[np.float64]

#: GEOS reasons read "Self-intersection[x y]"; these say in words what the user drew.
_HINTS = {
    "Self-intersection": "the boundary crosses itself (a bow-tie?) or a hole crosses it",
    "Ring Self-intersection": "a ring touches itself at a point",
    "Hole lies outside shell": "a hole (inner ring) lies outside the outer ring",
    "Holes are nested": "a hole lies inside another hole",
    "Interior is disconnected": "the holes cut the polygon into pieces",
    "Too few points": "a ring has too few distinct corners",
}
_NUMBER = r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?"
_REASON = re.compile(rf"^(?P<what>[^\[]+)\[(?P<x>{_NUMBER}) (?P<y>{_NUMBER})\]$")
#: Square metres (1 cm²): a ring enclosing less is a line drawn as a polygon (the projection
#: leaves corners that were on one line a nanometre off it), and a no-fly zone overlapping the
#: area by less lies outside it.
_MIN_AREA_M2 = 1e-4


def check_ring_length(count: int, where: str) -> None:
    """A ring has at least 4 positions: 3 corners and the first repeated."""
    if count < 4:
        raise AreaError(
            f"{where}: a ring needs at least 4 positions (3 corners and the first repeated), "
            f"got {count}"
        )


def check_ring(ring: FloatArray, where: str) -> None:
    """A ring ``float64 [M, 2]`` is closed (as RFC 7946 and KML require: the last position
    repeats the first) and has 3 or more distinct corners."""
    if not np.array_equal(ring[0], ring[-1]):
        raise AreaError(
            f"{where}: the ring is not closed; its last position must repeat the first "
            f"{ring[0].tolist()}"
        )
    if len(np.unique(ring[:-1], axis=0)) < 3:
        raise AreaError(f"{where}: the ring has fewer than 3 distinct corners")


def _not_valid(reason: str, frame: GridFrame) -> str:
    """GEOS's reason in words, its place in degrees."""
    match = _REASON.match(reason)
    if match is None:
        return f"not a valid polygon: {reason}"
    what = match["what"].strip()
    lat, lon = frame.xy_to_latlon([(float(match["x"]), float(match["y"]))])[0]
    hint = _HINTS.get(what, what)
    return f"not a valid polygon at lat {lat:.7f}, lon {lon:.7f}: {hint} (GEOS: {what})"


def valid_polygon(rings_xy: Sequence[FloatArray], frame: GridFrame, where: str) -> shapely.Polygon:
    """The projected rings (exterior first) as a shapely polygon; :class:`AreaError` with the
    reason when they do not make one valid polygon of positive area."""
    for k, ring in enumerate(rings_xy):
        if shapely.convex_hull(shapely.MultiPoint(ring)).area < _MIN_AREA_M2:
            raise AreaError(
                f"{where}, ring {k}: the ring has zero area (its corners lie on a line)"
            )
    polygon = shapely.Polygon(rings_xy[0], rings_xy[1:])
    reason = shapely.is_valid_reason(polygon)
    if reason != "Valid Geometry":
        raise AreaError(f"{where}: {_not_valid(reason, frame)}")
    return polygon


def check_no_fly_inside(
    area: Sequence[shapely.Polygon], no_fly: Sequence[shapely.Polygon], wheres: Sequence[str]
) -> None:
    """Every no-fly zone overlaps the area: one wholly outside it (or in a hole of it) blocks
    nothing and is most likely drawn for another area or with swapped coordinates."""
    union = shapely.union_all(list(area))
    for zone, where in zip(no_fly, wheres, strict=True):
        if zone.intersection(union).area < _MIN_AREA_M2:
            raise AreaError(
                f"{where}: the no-fly zone lies outside the area polygon, so it blocks nothing; "
                "remove it or check its coordinates"
            )
