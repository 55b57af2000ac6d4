"""One node's copy of the fused map: seeded, folded into, recorded into, versioned.

It starts as the daemon's stored copy, as an empty map of the mission's grid, or (an observer
that was given no grid) as nothing until the first delta or snapshot tells it the grid.
``version`` moves on every change, so the daemon persists only when it moved. Plain state, no
I/O: the :class:`~uavfleet.fusion.mesh.Mesh` owns one and publishes what it records.
"""

from __future__ import annotations

from collections.abc import Sequence

from uavfleet.core.fusion import FusionMap
from uavfleet.fusion import merge as maps
from uavfleet.fusion.codec import DecodeError, Delta
from uavfleet.fusion.config import MeshError


class MapReplica:
    """The fused map of one node and its version (all changes on the event-loop thread)."""

    def __init__(
        self,
        initial: FusionMap | None,
        shape: tuple[int, int] | None,
        num_agents: int | None,
    ) -> None:
        if initial is None and shape is not None and num_agents is not None:
            initial = FusionMap.empty(shape, num_agents)
        if initial is not None and (
            (shape is not None and initial.shape != shape)
            or (num_agents is not None and initial.num_agents != num_agents)
        ):
            raise MeshError(
                f"initial map is {initial.shape} for {initial.num_agents} agents; the mission is "
                f"{shape} for {num_agents}"
            )
        self._fusion = initial
        #: Bumped on every change to the fused map.
        self.version = 0

    @property
    def has_map(self) -> bool:
        return self._fusion is not None

    @property
    def fusion(self) -> FusionMap:
        if self._fusion is None:
            raise MeshError("this observer has not learnt the grid yet (no map received)")
        return self._fusion

    def record_visits(self, vid: int, cells: Sequence[tuple[int, int]]) -> tuple[int, Delta | None]:
        """Vehicle ``vid``'s visits: how many cells were new, and the delta to publish (None:
        nothing changed)."""
        return self._recorded(maps.record_visits(self.fusion, vid, cells))

    def record_obstacles(self, cells: Sequence[tuple[int, int]]) -> tuple[int, Delta | None]:
        """Sensed obstacles: how many were new, and the delta to publish (None: none)."""
        return self._recorded(maps.record_obstacles(self.fusion, cells))

    def _recorded(self, result: tuple[int, Delta | None]) -> tuple[int, Delta | None]:
        if result[1] is not None:
            self.version += 1
        return result

    def merge(self, other: FusionMap) -> bool:
        """Fold a whole map in; True if anything changed (an observer without a map copies it)."""
        if self._fusion is None:
            self._fusion = other.copy()
            self.version += 1
            return True
        changed = maps.would_change(self._fusion, other)
        if changed:
            self._fusion.merge(other)
            self.version += 1
        return changed

    def merge_snapshot(self, snapshot: FusionMap) -> bool:
        """A received snapshot; one of another grid or fleet size is a :class:`DecodeError`."""
        if self._fusion is not None and (
            snapshot.shape != self._fusion.shape or snapshot.num_agents != self._fusion.num_agents
        ):
            raise DecodeError("shape", f"snapshot {snapshot.shape}x{snapshot.num_agents}")
        return self.merge(snapshot)

    def merge_delta(self, sender: int, delta: Delta) -> bool:
        """A received delta of vehicle ``sender``; True if it changed the map."""
        if self._fusion is None:  # an observer learns the grid from the first message
            self._fusion = FusionMap.empty(delta.shape, delta.num_agents)
        changed = maps.apply_delta(self._fusion, sender, delta)
        if changed:
            self.version += 1
        return changed
