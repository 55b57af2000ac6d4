"""Sensing: what a UAV learns of the terrain around it, shared by the simulator and the agent.

A UAV at cell ``(r, c)`` senses every cell within ``radius`` of it in the **Chebyshev** metric
(``max(|dr|, |dc|) <= radius``): the square footprint ``(2 * radius + 1)^2`` of a downward or
all-round proximity sensor, clipped at the grid's edge. Sensing tells obstacles from free cells;
the obstacles it finds enter the UAV's fusion map (``FusionMap.obstacles``, merged by OR). Free
cells need no layer of their own: a cell the map does not hold as an obstacle is flown as free,
and "visited" (coverage) stays the explored layer.

Radius 1 covers the four cells a move can enter, so a UAV never moves into an obstacle it has
not sensed; radius 0 would not, and is refused (:func:`check_radius`).
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from uavfleet.core.errors import UavfleetError
from uavfleet.core.planning import distance_from

SENSE_METRIC = "chebyshev"
DEFAULT_SENSE_RADIUS = 1


class SensingError(UavfleetError, ValueError):
    """A sense radius that cannot be used."""


#: A radius this large already covers the largest grid (256 cells a side) from any cell; a
#: larger one is a typo, and past 64 bits it no longer fits the compiled kernels' integers.
MAX_SENSE_RADIUS = 256


def check_radius(radius: int) -> int:
    """``radius`` if it is a usable sense radius (a whole number in 1..MAX_SENSE_RADIUS)."""
    if isinstance(radius, bool) or int(radius) != radius or not 1 <= radius <= MAX_SENSE_RADIUS:
        raise SensingError(
            f"sense radius must be a whole number of cells in 1..{MAX_SENSE_RADIUS} (a UAV "
            f"must sense the cells it can move into), got {radius!r}"
        )
    return int(radius)


def sense_window(cell: tuple[int, int], radius: int, shape: tuple[int, int]) -> tuple[slice, slice]:
    """The rows and columns a sensor at ``cell`` covers, clipped to the grid."""
    r, c = int(cell[0]), int(cell[1])
    return (
        slice(max(0, r - radius), min(shape[0], r + radius + 1)),
        slice(max(0, c - radius), min(shape[1], c + radius + 1)),
    )


def sense(
    known: npt.NDArray[np.bool_],
    truth: npt.NDArray[np.bool_],
    cell: tuple[int, int],
    radius: int,
) -> npt.NDArray[np.intp]:
    """OR the obstacles of ``truth`` within ``radius`` of ``cell`` into ``known`` (in place);
    returns the newly known obstacle cells as ``int [K, 2]`` (row, col), row-major.

    ``truth`` is whatever the sensor reports: the world's obstacle map in the simulator, the
    cells a proximity reading puts an obstacle in, in flight. Only its window is read.
    """
    rows, cols = sense_window(cell, radius, (known.shape[0], known.shape[1]))
    seen = truth[rows, cols]
    window = known[rows, cols]
    new = seen & ~window
    window |= seen
    found: npt.NDArray[np.intp] = np.argwhere(new)
    found += (rows.start, cols.start)
    return found


def sense_cells(
    known: npt.NDArray[np.bool_],
    hits: npt.ArrayLike,
    cell: tuple[int, int],
    radius: int,
) -> npt.NDArray[np.intp]:
    """:func:`sense` for a sensor that reports obstacle cells rather than a map: ``hits``
    ``int [K, 2]`` (row, col) are the cells a reading puts an obstacle in (in flight, the cells
    a proximity message's returns fall in). Hits outside the grid or beyond ``radius`` of
    ``cell`` are not sensed, exactly as :func:`sense` reads only its window of ``truth``."""
    shape = (int(known.shape[0]), int(known.shape[1]))
    truth = np.zeros(shape, dtype=bool)
    hits = np.asarray(hits, dtype=np.intp).reshape(-1, 2)
    inside = (hits >= 0).all(axis=1) & (hits[:, 0] < shape[0]) & (hits[:, 1] < shape[1])
    truth[hits[inside, 0], hits[inside, 1]] = True
    return sense(known, truth, cell, radius)


def reachable(obstacles: npt.NDArray[np.bool_], base: tuple[int, int]) -> npt.NDArray[np.bool_]:
    """Cells reachable from ``base`` through cells not in ``obstacles`` (4-connected)."""
    return distance_from(obstacles, base) >= 0


def cells_left(
    explored: npt.NDArray[np.bool_], known: npt.NDArray[np.bool_], base: tuple[int, int]
) -> int:
    """Cells a map still has to cover: not known as obstacles, reachable from the base over such
    cells, not explored. An unknown cell counts as free until sensed; cells walled in by known
    obstacles (the inside of an obstacle block no sensor reaches) drop out."""
    return int((reachable(known, base) & ~explored).sum())
