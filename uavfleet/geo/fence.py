"""An area as a geofence: the grid's outline as the inclusion polygon, its obstacle cells
(no-fly zones, and whatever lies outside a drawn boundary) as exclusion polygons.

One geometry for every consumer: the QGroundControl ``.plan`` export and the fence uploaded to
the autopilot over MAVLink. Exclusions are rectangles of whole cells (runs of a row, merged down
the rows while they keep the same columns), so a fence stays a few polygons, not one per cell.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from uavfleet.geo.area import Area

LatLon = tuple[float, float]


@dataclass(frozen=True, slots=True)
class Fence:
    inclusion: tuple[LatLon, ...]
    """The grid outline, vertices clockwise from the north-west corner (not closed)."""
    exclusions: tuple[tuple[LatLon, ...], ...]
    """One rectangle per block of obstacle cells, each 4 vertices (not closed)."""


def obstacle_rectangles(obstacles: npt.NDArray[np.bool_]) -> list[tuple[int, int, int, int]]:
    """Blocks ``(row0, col0, row1, col1)`` (end exclusive) that cover exactly the True cells."""
    open_runs: dict[tuple[int, int], int] = {}  # (col0, col1) -> first row
    blocks: list[tuple[int, int, int, int]] = []
    rows = obstacles.shape[0]
    for r in range(rows + 1):
        runs = set()
        if r < rows:
            row = np.concatenate([[False], obstacles[r], [False]])
            edges = np.flatnonzero(row[1:] != row[:-1])
            runs = {(int(a), int(b)) for a, b in zip(edges[::2], edges[1::2], strict=True)}
        for span in [s for s in open_runs if s not in runs]:
            blocks.append((open_runs.pop(span), span[0], r, span[1]))
        for span in runs:
            open_runs.setdefault(span, r)
    return sorted(blocks)


def _corners(area: Area, r0: float, c0: float, r1: float, c1: float) -> tuple[LatLon, ...]:
    rc = np.array([[r0, c0], [r0, c1], [r1, c1], [r1, c0]], dtype=np.float64)
    return tuple((float(lat), float(lon)) for lat, lon in area.frame.rc_to_latlon(rc))


def area_fence(area: Area) -> Fence:
    return Fence(
        inclusion=_corners(area, 0, 0, area.rows, area.cols),
        exclusions=tuple(
            _corners(area, r0, c0, r1, c1) for r0, c0, r1, c1 in obstacle_rectangles(area.obstacles)
        ),
    )
