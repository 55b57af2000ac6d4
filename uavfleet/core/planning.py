"""BFS planning on the 4-connected grid: distance fields, nearest targets, the way home.

The distance field is computed by wavefront dilation with numpy shifts, which works unchanged on a
single map ``[H, W]`` or a batch ``[..., H, W]`` (one wave per step for all maps at once).
"""

from __future__ import annotations

import functools

import numpy as np
import numpy.typing as npt

from uavfleet.core.grid import ACTION_DELTAS, Action, Cell

UNREACHABLE = -1


@functools.lru_cache(maxsize=64)
def _edges(cells: int, rows: int, cols: int) -> tuple[npt.NDArray[np.bool_], ...]:
    """For ``cells`` flat cells of stacked ``rows x cols`` maps, ``bool [cells]`` each: the cell
    has a neighbour above, below, to the left, to the right (in its own map)."""
    index = np.arange(cells) % (rows * cols)
    col = index % cols
    edges = (index >= cols, index < (rows - 1) * cols, col != 0, col != cols - 1)
    for edge in edges:
        edge.setflags(write=False)
    return edges


def any_neighbour4(mask: npt.NDArray[np.bool_]) -> npt.NDArray[np.bool_]:
    """Cells with a 4-neighbour in ``mask`` (over the last two axes; the cell itself does not
    count)."""
    rows, cols = mask.shape[-2:]
    # Every map's cells in one flat run with a row of padding at both ends, read shifted by a row
    # and by a cell, with the reads that would cross a map or a row edge masked out: a few long
    # runs instead of a strided 2-D slice per map row (which costs twice as much for a batch),
    # and few enough numpy calls for one map.
    size = mask.size
    up, down, left, right = _edges(size, rows, cols)
    padded = np.zeros(size + 2 * cols, dtype=bool)
    padded[cols : cols + size].reshape(mask.shape)[...] = mask
    found = padded[:size] & up
    found |= padded[2 * cols :] & down
    found |= padded[cols - 1 : cols - 1 + size] & left
    found |= padded[cols + 1 : cols + 1 + size] & right
    return found.reshape(mask.shape)


def dilate4(mask: npt.NDArray[np.bool_]) -> npt.NDArray[np.bool_]:
    """``mask`` grown by one cell in the four grid directions (over the last two axes)."""
    grown = any_neighbour4(mask)
    return np.logical_or(grown, mask, out=grown)


def distance_field(
    obstacles: npt.NDArray[np.bool_], sources: npt.NDArray[np.bool_]
) -> npt.NDArray[np.int32]:
    """Steps from the nearest source to every cell through free cells; ``-1`` where unreachable.

    ``obstacles`` and ``sources`` are ``bool [..., H, W]`` (broadcastable). Sources on obstacles
    are ignored.
    """
    free = ~obstacles
    reached = np.asarray(sources, dtype=bool) & free
    if reached.ndim == 2 and free.shape == reached.shape:
        return _distance_field_single(free, reached)
    reached, free = np.broadcast_arrays(reached, free)
    reached = reached.copy()
    dist = np.where(reached, 0, UNREACHABLE).astype(np.int32)
    wave = reached
    step = 0
    while wave.any():
        step += 1
        grown = dilate4(wave) & free & ~reached
        dist[grown] = step
        reached |= grown
        wave = grown
    return dist


def _distance_field_single(
    free: npt.NDArray[np.bool_],
    sources: npt.NDArray[np.bool_],
    until: npt.NDArray[np.bool_] | None = None,
) -> npt.NDArray[np.int32]:
    """:func:`distance_field` of one ``[H, W]`` map as a plain queue BFS over flat cells: one map
    costs a few Python operations per cell, where the wavefront costs a dozen numpy calls per
    wave (about 3x slower at 20x20). With ``until``, the search ends with the first wave that
    reaches one of those cells (see :func:`distance_from`)."""
    rows, cols = free.shape
    size = rows * cols
    open_ = free.ravel().tolist()
    dist = [UNREACHABLE] * size
    wave = np.flatnonzero(sources).tolist()
    for cell in wave:
        dist[cell] = 0
    goal = None if until is None else until.ravel().tolist()
    step = 0
    last_row = size - cols
    while wave and not (goal and any(goal[cell] for cell in wave)):
        step += 1
        grown: list[int] = []
        for cell in wave:  # unrolled over the four neighbours: this loop is the whole cost
            col = cell % cols
            if cell >= cols:
                nxt = cell - cols
                if open_[nxt] and dist[nxt] < 0:
                    dist[nxt] = step
                    grown.append(nxt)
            if cell < last_row:
                nxt = cell + cols
                if open_[nxt] and dist[nxt] < 0:
                    dist[nxt] = step
                    grown.append(nxt)
            if col > 0:
                nxt = cell - 1
                if open_[nxt] and dist[nxt] < 0:
                    dist[nxt] = step
                    grown.append(nxt)
            if col < cols - 1:
                nxt = cell + 1
                if open_[nxt] and dist[nxt] < 0:
                    dist[nxt] = step
                    grown.append(nxt)
        wave = grown
    return np.array(dist, dtype=np.int32).reshape(rows, cols)


def distance_from(
    obstacles: npt.NDArray[np.bool_],
    cell: tuple[int, int],
    until: npt.NDArray[np.bool_] | None = None,
) -> npt.NDArray[np.int32]:
    """Distance field from one cell of a single map ``[H, W]``.

    ``until`` (``bool [H, W]``) stops the search after the first whole wave that reaches one of
    those cells: every cell up to that distance holds its distance, farther ones read ``-1``.
    That is all the nearest target, its ties and the way to it need, for a fraction of the
    cost when the target is near."""
    sources = np.zeros(obstacles.shape, dtype=bool)
    sources[cell] = True
    if until is None:
        return distance_field(obstacles, sources)
    free = ~obstacles
    return _distance_field_single(free, sources & free, until)


def nearest_cell(dist: npt.NDArray[np.int32], targets: npt.NDArray[np.bool_]) -> Cell | None:
    """The reachable target cell with the smallest distance (ties: the first in row-major order),
    or ``None`` when no target is reachable."""
    candidates = targets & (dist >= 0)
    if not candidates.any():
        return None
    masked = np.where(candidates, dist, np.iinfo(np.int32).max)
    flat = int(np.argmin(masked))
    return Cell(*divmod(flat, dist.shape[1]))


def nearest_frontier(
    obstacles: npt.NDArray[np.bool_],
    explored: npt.NDArray[np.bool_],
    cell: tuple[int, int],
) -> Cell | None:
    """The nearest unexplored free cell from ``cell`` (the paper's frontier guidance target)."""
    unexplored = ~explored & ~obstacles
    return nearest_cell(distance_from(obstacles, cell, until=unexplored), unexplored)


def step_downhill(dist: npt.NDArray[np.int32], cell: tuple[int, int]) -> Action:
    """The move from ``cell`` that lowers ``dist`` by one (a distance field *to* a goal); WAIT at
    the goal or where the goal is unreachable. Ties go to the lowest action number."""
    here = int(dist[cell])
    if here <= 0:
        return Action.WAIT
    rows, cols = dist.shape
    for action in (Action.UP, Action.DOWN, Action.LEFT, Action.RIGHT):
        r = cell[0] + int(ACTION_DELTAS[action][0])
        c = cell[1] + int(ACTION_DELTAS[action][1])
        if 0 <= r < rows and 0 <= c < cols and dist[r, c] == here - 1:
            return action
    return Action.WAIT


def shortest_path(
    obstacles: npt.NDArray[np.bool_], start: tuple[int, int], goal: tuple[int, int]
) -> list[Cell] | None:
    """Cells from ``start`` to ``goal`` inclusive along a shortest 4-connected path, or ``None``."""
    dist = distance_from(obstacles, goal)
    if dist[start] < 0:
        return None
    path = [Cell(*start)]
    while path[-1] != tuple(goal):
        action = step_downhill(dist, path[-1])
        r, c = path[-1]
        path.append(Cell(r + int(ACTION_DELTAS[action][0]), c + int(ACTION_DELTAS[action][1])))
    return path
