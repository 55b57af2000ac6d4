"""The compiled kernel's map merges are ``FusionMap.merge``: one CRDT, three places it runs.

``FusionMap.merge`` (uavfleet.core) is the definition; the flight side applies deltas through it
(uavfleet.fusion.merge) and the simulator's numba kernel merges whole snapshots and one-cell
deltas inline. Both kernel merges are pinned to the core merge here, together with the L-fusion
totals and unexplored-cell counts the kernel keeps beside the maps (and, for snapshots, the
sensed-obstacle layer; what a delta sensed is merged by the compiled sensing, tested in
tests/sim/test_terrain.py against uavfleet.core.sensing.sense).
"""

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from sim import kernels
from uavfleet.core.fusion import FusionMap

SHAPE, N = (3, 4), 3
HW = SHAPE[0] * SHAPE[1]

maps = st.tuples(
    st.lists(st.booleans(), min_size=HW, max_size=HW),
    st.lists(st.integers(0, 5), min_size=N * HW, max_size=N * HW),
    st.lists(st.booleans(), min_size=HW, max_size=HW),
)


def fusion_map(explored, visits, obstacles=None) -> FusionMap:
    fmap = FusionMap(
        np.array(explored, dtype=bool).reshape(SHAPE),
        np.array(visits, dtype=np.uint16).reshape(N, *SHAPE),
    )
    if obstacles is not None:  # sensed obstacles are never explored cells
        fmap.obstacles[:] = np.array(obstacles, dtype=bool).reshape(SHAPE) & ~fmap.explored
    return fmap


def kernel_copy(fmap: FusionMap):
    """One env, one map copy, laid out as the world lays it out."""
    explored = fmap.explored.reshape(1, 1, HW).copy()
    visits = fmap.visits.reshape(1, 1, N, HW).copy()
    lfusion = fmap.lfusion().reshape(1, 1, HW).astype(np.int32)
    left = np.array([[HW - int(fmap.explored.sum())]], dtype=np.int64)
    return explored, visits, lfusion, left


def assert_same(fmap: FusionMap, explored, visits, lfusion, left) -> None:
    np.testing.assert_array_equal(explored[0, 0].reshape(SHAPE), fmap.explored)
    np.testing.assert_array_equal(visits[0, 0].reshape(N, *SHAPE), fmap.visits)
    np.testing.assert_array_equal(lfusion[0, 0].reshape(SHAPE), fmap.lfusion())
    assert left[0, 0] == HW - int(fmap.explored.sum())


@settings(max_examples=150, deadline=None)
@given(mine=maps, theirs=maps)
def test_the_kernel_snapshot_merge_is_the_core_merge(mine, theirs):
    ours, other = fusion_map(*mine), fusion_map(*theirs)
    arrays = kernel_copy(ours)
    known = ours.obstacles.reshape(1, 1, HW).copy()
    # nothing reachable: the reachable set and its count are tests/sim/test_terrain.py's
    reach = np.zeros_like(known)
    scratch = np.empty(HW, dtype=np.int64), np.zeros(HW, dtype=np.int64)
    kernels.merge_snapshot(
        0, 0, other.explored.reshape(HW), other.visits.reshape(N, HW),
        other.obstacles.reshape(HW), *arrays, known, reach, 0, SHAPE[1], *scratch, 1,
    )  # fmt: skip
    ours.merge(other)
    assert_same(ours, *arrays)
    np.testing.assert_array_equal(known[0, 0].reshape(SHAPE), ours.obstacles)


@settings(max_examples=150, deadline=None)
@given(
    mine=maps,
    sender=st.integers(0, N - 1),
    cell=st.integers(0, HW - 1),
    count=st.integers(1, 9),
)
def test_the_kernel_one_cell_delta_is_the_core_merge_of_that_cell(mine, sender, cell, count):
    ours = fusion_map(*mine[:2])
    arrays = kernel_copy(ours)
    kernels.deliver(0, 0, sender, cell, count, *arrays)
    delta = FusionMap.empty(SHAPE, N)
    rc = divmod(cell, SHAPE[1])
    delta.explored[rc] = True
    delta.visits[sender][rc] = count
    ours.merge(delta)
    assert_same(ours, *arrays)
