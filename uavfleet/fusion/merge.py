"""Folding mesh messages into a fused map, and this vehicle's own changes into deltas: pure
functions over :class:`FusionMap`.

A delta carries, for cells its sender visited, the sender's own visit counter (its row of the
grow-only counters), and the obstacles it sensed; applying it sets those cells explored, takes the
element-wise max and ORs the obstacles in. That is the same OR / max / OR join as
:meth:`FusionMap.merge`, so applying deltas and snapshots in any order, any number of times, gives
the same map.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from uavfleet.core.fusion import FusionMap
from uavfleet.core.grid import in_bounds
from uavfleet.fusion import codec
from uavfleet.fusion.codec import DecodeError, Delta
from uavfleet.fusion.config import MeshError


def would_change(fmap: FusionMap, other: FusionMap) -> bool:
    """True if merging ``other`` into ``fmap`` would change it."""
    return bool(
        (other.explored & ~fmap.explored).any()
        or (other.visits > fmap.visits).any()
        or (other.obstacles & ~fmap.obstacles).any()
    )


def apply_delta(fmap: FusionMap, sender: int, delta: Delta) -> bool:
    """Fold ``sender``'s delta into ``fmap``; True if it changed. Raises :class:`DecodeError`
    (``shape``, ``sender``) for a delta that does not fit this map."""
    if delta.shape != fmap.shape or delta.num_agents != fmap.num_agents:
        raise DecodeError("shape", f"delta for {delta.shape}x{delta.num_agents}")
    if not 0 <= sender < fmap.num_agents:
        raise DecodeError("sender", f"delta from vehicle {sender} of {fmap.num_agents}")
    rows = delta.cells["row"].astype(np.intp)
    cols = delta.cells["col"].astype(np.intp)
    counts = delta.cells["count"].astype(np.uint16)
    row = fmap.visits[sender]
    found = (delta.obstacles["row"].astype(np.intp), delta.obstacles["col"].astype(np.intp))
    changed = bool(
        (~fmap.explored[rows, cols]).any()
        or (counts > row[rows, cols]).any()
        or (~fmap.obstacles[found]).any()
    )
    fmap.explored[rows, cols] = True
    np.maximum.at(row, (rows, cols), counts)
    fmap.obstacles[found] = True
    return changed


def _check_cell(fmap: FusionMap, cell: tuple[int, int]) -> None:
    if not in_bounds(fmap.shape, cell):
        raise MeshError(f"cell {tuple(cell)} is outside the {fmap.shape} grid")


def record_visits(
    fmap: FusionMap, vid: int, cells: Sequence[tuple[int, int]]
) -> tuple[int, Delta | None]:
    """Visit ``cells`` as vehicle ``vid``: how many were new, and the delta to publish (None for
    no cells). A cell off the grid raises :class:`MeshError` (the cells before it stay visited)."""
    new, triples = 0, []
    for cell in cells:
        _check_cell(fmap, cell)
        new += fmap.visit(vid, (int(cell[0]), int(cell[1])))
        triples.append((int(cell[0]), int(cell[1]), int(fmap.visits[vid][cell[0], cell[1]])))
    if not triples:
        return new, None
    return new, Delta(fmap.shape, fmap.num_agents, codec.delta_cells(triples))


def record_obstacles(fmap: FusionMap, cells: Sequence[tuple[int, int]]) -> tuple[int, Delta | None]:
    """OR sensed obstacles into ``fmap``: how many were new, and the delta carrying the new ones
    (None when none was new). A cell off the grid raises :class:`MeshError`."""
    new = []
    for cell in cells:
        _check_cell(fmap, cell)
        if not fmap.obstacles[cell[0], cell[1]]:
            fmap.obstacles[cell[0], cell[1]] = True
            new.append((int(cell[0]), int(cell[1])))
    if not new:
        return 0, None
    body = Delta(fmap.shape, fmap.num_agents, codec.delta_cells([]), codec.obstacle_cells(new))
    return len(new), body
