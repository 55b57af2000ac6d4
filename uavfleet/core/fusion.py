"""Fusion maps: what a UAV knows of the area, mergeable as a CRDT.

* ``explored`` ``bool [H, W]``: cells seen by anyone; merged by logical OR.
* ``visits`` ``uint16 [N, H, W]``: per-agent visit counters, each row written only by its agent
  (a grow-only counter); merged by element-wise max. Their sum is the L-fusion map.
* ``obstacles`` ``bool [H, W]``: obstacles some UAV has sensed (:mod:`uavfleet.core.sensing`);
  merged by logical OR. Declared obstacles (the area's no-fly zones) are known from the start and
  are passed beside the map; this layer holds what was found in flight.

OR and max are commutative, associative and idempotent, so merging copies in any order, any
number of times, gives the same map: duplicated, late or reordered messages are harmless.
"""

from __future__ import annotations

import struct
import zlib
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from uavfleet.core.errors import UavfleetError
from uavfleet.core.planning import any_neighbour4
from uavfleet.core.sensing import sense

VISIT_MAX = np.iinfo(np.uint16).max
_MAGIC = b"UFM"
_VERSION = 2  # 2 added the sensed-obstacle bits; version 1 maps decode with none sensed
_HEADER = struct.Struct("<3sBHHB")  # magic, version, rows, cols, agents


#: Marks "no obstacle layer given": the map starts with none sensed.
_NONE_SENSED = np.zeros((0, 0), dtype=bool)


class FusionMapError(UavfleetError, ValueError):
    """A fusion map encoding that cannot be decoded, or maps that do not fit together."""


def frontier_of(
    explored: npt.NDArray[np.bool_], obstacles: npt.NDArray[np.bool_]
) -> npt.NDArray[np.bool_]:
    """Explored free cells with an unexplored free 4-neighbour, over the last two axes."""
    free = ~obstacles
    frontier = any_neighbour4(np.less(explored, free))  # next to an unexplored free cell
    frontier &= explored
    frontier &= free
    return frontier


@dataclass(eq=False)
class FusionMap:
    """One copy of the fused maps (mutable; merge and visit update it in place)."""

    explored: npt.NDArray[np.bool_]
    visits: npt.NDArray[np.uint16]
    obstacles: npt.NDArray[np.bool_] = field(default_factory=lambda: _NONE_SENSED)

    def __post_init__(self) -> None:
        if self.obstacles is _NONE_SENSED:
            self.obstacles = np.zeros(self.explored.shape, dtype=bool)
        elif self.obstacles.shape != self.explored.shape:
            raise FusionMapError(
                f"obstacle layer {self.obstacles.shape} does not fit the {self.explored.shape} map"
            )

    @classmethod
    def empty(cls, shape: tuple[int, int], num_agents: int) -> FusionMap:
        return cls(np.zeros(shape, dtype=bool), np.zeros((num_agents, *shape), dtype=np.uint16))

    @property
    def shape(self) -> tuple[int, int]:
        return (int(self.explored.shape[0]), int(self.explored.shape[1]))

    @property
    def num_agents(self) -> int:
        return int(self.visits.shape[0])

    def copy(self) -> FusionMap:
        return FusionMap(self.explored.copy(), self.visits.copy(), self.obstacles.copy())

    def visit(self, agent: int, cell: tuple[int, int]) -> bool:
        """Record that ``agent`` is at ``cell``; returns True when the cell was new to this map."""
        new = not bool(self.explored[cell])
        self.explored[cell] = True
        if self.visits[agent][cell] < VISIT_MAX:
            self.visits[agent][cell] += 1
        return new

    def sense(
        self, truth: npt.NDArray[np.bool_], cell: tuple[int, int], radius: int
    ) -> npt.NDArray[np.intp]:
        """Record what a sensor at ``cell`` sees of ``truth`` (see :func:`sense`); returns the
        newly known obstacle cells ``[K, 2]``."""
        return sense(self.obstacles, truth, cell, radius)

    def merge(self, other: FusionMap) -> None:
        """Fold ``other`` into this map (OR / element-wise max / OR): the one merge of the CRDT;
        the simulator's compiled merge is tested against it."""
        if other.shape != self.shape or other.num_agents != self.num_agents:
            raise FusionMapError(
                f"cannot merge a {other.shape} map of {other.num_agents} agents into a "
                f"{self.shape} map of {self.num_agents} agents"
            )
        np.logical_or(self.explored, other.explored, out=self.explored)
        np.maximum(self.visits, other.visits, out=self.visits)
        np.logical_or(self.obstacles, other.obstacles, out=self.obstacles)

    def known_obstacles(self, declared: npt.NDArray[np.bool_]) -> npt.NDArray[np.bool_]:
        """Declared obstacles (and padding) together with the sensed ones."""
        return declared | self.obstacles

    def lfusion(self) -> npt.NDArray[np.int32]:
        """The L-fusion map: total visits per cell over all agents, ``int32 [H, W]``."""
        total: npt.NDArray[np.int32] = self.visits.sum(axis=0, dtype=np.int32)
        return total

    def frontier(self, declared: npt.NDArray[np.bool_]) -> npt.NDArray[np.bool_]:
        """The frontier on what this map knows: ``declared`` plus the sensed obstacles."""
        return frontier_of(self.explored, self.known_obstacles(declared))

    def coverage(self, obstacles: npt.NDArray[np.bool_]) -> float:
        free = ~obstacles
        return float((self.explored & free).sum() / max(1, int(free.sum())))

    def same_as(self, other: FusionMap) -> bool:
        return bool(
            np.array_equal(self.explored, other.explored)
            and np.array_equal(self.visits, other.visits)
            and np.array_equal(self.obstacles, other.obstacles)
        )

    # ------------------------------------------------------------------ encoding

    def encode(self) -> bytes:
        """Compact binary form: header, explored then sensed obstacles as packed bits, visits
        zlib-compressed."""
        rows, cols = self.shape
        header = _HEADER.pack(_MAGIC, _VERSION, rows, cols, self.num_agents)
        bits = np.packbits(self.explored, axis=None).tobytes()
        obstacle_bits = np.packbits(self.obstacles, axis=None).tobytes()
        counts = zlib.compress(self.visits.astype("<u2").tobytes(), level=6)
        return header + bits + obstacle_bits + counts

    @classmethod
    def decode(cls, data: bytes, *, max_cells: int = 1 << 20) -> FusionMap:
        """Inverse of :meth:`encode`; raises :class:`FusionMapError` on anything malformed."""
        if len(data) < _HEADER.size:
            raise FusionMapError(f"fusion map truncated: {len(data)} bytes")
        magic, version, rows, cols, agents = _HEADER.unpack_from(data)
        if magic != _MAGIC:
            raise FusionMapError("not a fusion map (bad magic)")
        if version not in (1, _VERSION):
            raise FusionMapError(f"fusion map version {version} is not supported (want {_VERSION})")
        if rows == 0 or cols == 0 or agents == 0 or rows * cols * agents > max_cells:
            raise FusionMapError(f"fusion map size {rows}x{cols}x{agents} out of range")
        n_bits = (rows * cols + 7) // 8
        layers = 1 if version == 1 else 2
        start = _HEADER.size
        if len(data) < start + layers * n_bits:
            raise FusionMapError("fusion map truncated in the explored or obstacle bits")

        def bit_layer(k: int) -> npt.NDArray[np.bool_]:
            bits = np.frombuffer(data, dtype=np.uint8, count=n_bits, offset=start + k * n_bits)
            return np.unpackbits(bits, count=rows * cols).astype(bool).reshape(rows, cols)

        explored = bit_layer(0)
        obstacles = bit_layer(1) if layers == 2 else np.zeros((rows, cols), dtype=bool)
        want = rows * cols * agents * 2
        try:
            inflater = zlib.decompressobj()
            raw = inflater.decompress(data[start + layers * n_bits :], want + 1)
        except zlib.error as exc:
            raise FusionMapError(f"fusion map visit counts corrupt: {exc}") from None
        if len(raw) != want or not inflater.eof or inflater.unused_data:
            raise FusionMapError("fusion map visit counts have the wrong size")
        visits = np.frombuffer(raw, dtype="<u2").astype(np.uint16).reshape(agents, rows, cols)
        return cls(explored, visits, obstacles)
