"""What the vehicle's proximity sensor tells the agent about the area's cells.

A scan (:class:`~uavfleet.mavlink.telemetry.ProximityScan`, from OBSTACLE_DISTANCE) is a set of
returns: along each bearing, the distance to the nearest obstacle face. Each return becomes the
cell a point just behind that face lies in (a hit); the hits are then sensed into the map by
:func:`uavfleet.core.sensing.sense_cells`, the seam of the very function the simulator senses
with, so a UAV learns the obstacles within its Chebyshev sense radius of the cell it entered,
and nothing farther. A cell hidden behind a nearer obstacle returns nothing; it is learnt when
some UAV sees it.
"""

from __future__ import annotations

import time

import numpy as np
import numpy.typing as npt

from uavfleet.core.sensing import sense_cells
from uavfleet.mavlink.telemetry import ProximityScan, Telemetry
from uavfleet.onboard.protocols import AreaLike, TelemetryLike


def hit_cells(
    scan: ProximityScan, lat_deg: float, lon_deg: float, area: AreaLike
) -> list[tuple[int, int]]:
    """The grid cells the scan's returns fall in, read from the vehicle at (lat, lon); returns
    beyond the area's grid are dropped.

    A return lies on an obstacle's face, often on a cell edge, so it counts for the cell a
    point a twentieth of a cell further along the bearing lies in. A return within that
    distance of a cell corner (both grid coordinates near whole numbers) is ambiguous, a ray
    that grazed the corner, and is dropped: the neighbouring bearings place that cell anyway,
    since within a sense radius of a few cells one cell spans several 5-degree sectors."""
    ranges = np.asarray(scan.ranges_m, dtype=np.float64)
    returned = np.flatnonzero(np.isfinite(ranges))
    if len(returned) == 0:
        return []
    bearings = np.radians(scan.offset_deg + returned * scan.increment_deg)
    heading = np.stack([np.sin(bearings), np.cos(bearings)], axis=1)  # x east, y north
    here = area.frame.latlon_to_xy([(lat_deg, lon_deg)])[0]
    beyond = 0.05 * area.cell_size_m
    face = area.frame.xy_to_rc(here + heading * ranges[returned, None])
    past = area.frame.xy_to_rc(here + heading * (ranges[returned, None] + beyond))
    corner = (np.abs(face - np.round(face)) < 0.05).all(axis=1)
    cells = np.floor(past[~corner]).astype(np.int64)
    rows, cols = area.shape
    inside = (cells[:, 0] >= 0) & (cells[:, 0] < rows) & (cells[:, 1] >= 0) & (cells[:, 1] < cols)
    return list(dict.fromkeys((int(r), int(c)) for r, c in cells[inside]))


def sensed_obstacles(
    known: npt.NDArray[np.bool_],
    scan: ProximityScan,
    position: tuple[float, float],
    cell: tuple[int, int],
    area: AreaLike,
    radius: int,
) -> npt.NDArray[np.intp]:
    """The obstacle cells ``int [K, 2]`` a scan taken at ``position`` (lat, lon) over ``cell``
    adds to a map that knows ``known`` (left unchanged: the mesh records and publishes them)."""
    hits = hit_cells(scan, position[0], position[1], area)
    return sense_cells(known.copy(), np.array(hits, dtype=np.intp).reshape(-1, 2), cell, radius)


async def fresh_scan(telemetry: TelemetryLike, timeout_s: float) -> Telemetry | None:
    """The first telemetry whose proximity scan was taken from now on (an older one was taken on
    the way); None for a vehicle that never sent one (it has no sensor). A sensor silent for
    ``timeout_s`` raises the telemetry's wait error."""
    if telemetry.latest.proximity is None:
        return None
    since = time.monotonic()
    return await telemetry.wait_for(
        lambda t: t.proximity is not None and t.proximity.time_s >= since,
        what="a proximity scan",
        timeout_s=timeout_s,
    )
