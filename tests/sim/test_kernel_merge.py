"""The compiled kernel's map merges are ``FusionMap.merge``: one CRDT, three places it runs.

``FusionMap.merge`` (uavfleet.core) is the definition; the flight side applies deltas through it
(uavfleet.fusion.merge) and the simulator's numba kernel merges whole snapshots and one-cell
deltas inline. Both kernel merges are pinned to the core merge here, together with the L-fusion
totals and unexplored-cell counts the kernel keeps beside the maps (and, for snapshots, the
sensed-obstacle layer; what a delta sensed is merged by the compiled sensing, tested in
tests/sim/test_terrain.py against uavfleet.core.sensing.sense). A snapshot step merges only the
cells a sender changed since its last snapshot got through: merging those is the whole merge,
and in a stepped world every copy a snapshot reached holds at least what its sender held.
"""

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

import sim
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


def merge_listed(ours: FusionMap, other: FusionMap, cells) -> tuple:
    """The kernel's snapshot merge of ``other`` at ``cells`` into a kernel copy of ``ours``."""
    arrays = kernel_copy(ours)
    known = ours.obstacles.reshape(1, 1, HW).copy()
    # nothing reachable: the reachable set and its count are tests/sim/test_terrain.py's
    reach = np.zeros_like(known)
    scratch = np.empty(HW, dtype=np.int64), np.zeros(HW, dtype=np.int64)
    notes = np.zeros((1, 1, HW), np.uint8), np.zeros((1, 1, HW), np.int32), np.zeros((1, 1), int)
    changed = np.full((1, 1, HW), -1, dtype=np.int32)
    cells = np.asarray(cells, dtype=np.int64)
    kernels.merge_cells(
        0, 0, cells, len(cells), other.explored.reshape(HW)[cells],
        other.visits.reshape(N, HW)[:, cells], other.obstacles.reshape(HW)[cells], *arrays, known,
        reach, 0, SHAPE[1], *scratch, 1, *notes, changed, 7,
    )  # fmt: skip
    return arrays, known, changed


@settings(max_examples=150, deadline=None)
@given(mine=maps, theirs=maps)
def test_the_kernel_snapshot_merge_is_the_core_merge(mine, theirs):
    ours, other = fusion_map(*mine), fusion_map(*theirs)
    before = ours.copy()
    arrays, known, changed = merge_listed(ours, other, np.arange(HW))
    ours.merge(other)
    assert_same(ours, *arrays)
    np.testing.assert_array_equal(known[0, 0].reshape(SHAPE), ours.obstacles)
    # the cells it stamped as changed are the ones whose content changed
    differs = (
        (ours.explored != before.explored)
        | (ours.visits != before.visits).any(axis=0)
        | (ours.obstacles != before.obstacles)
    )
    np.testing.assert_array_equal(changed[0, 0].reshape(SHAPE) == 7, differs)


@settings(max_examples=150, deadline=None)
@given(mine=maps, theirs=maps)
def test_merging_only_the_cells_where_the_sender_differs_is_the_whole_merge(mine, theirs):
    ours, other = fusion_map(*mine), fusion_map(*theirs)
    differs = (
        (other.explored != ours.explored)
        | (other.visits != ours.visits).any(axis=0)
        | (other.obstacles != ours.obstacles)
    )
    arrays, known, _ = merge_listed(ours, other, np.flatnonzero(differs))
    ours.merge(other)
    assert_same(ours, *arrays)
    np.testing.assert_array_equal(known[0, 0].reshape(SHAPE), ours.obstacles)


def test_every_snapshot_that_arrives_brings_all_its_sender_had():
    """With lossy snapshots, a sender's changes must reach a receiver at its next snapshot that
    gets through, however many were lost before: after each snapshot step, a copy that received
    one holds at least the sender's map of before that step (maps only grow)."""
    venv = sim.make_vector_env(
        "random:10x10:0.15:3:steps=200", num_envs=8, comm="per-agent", comm_loss=0.6,
        snapshot_every=3, hidden_obstacles=1.0,
    )  # fmt: skip
    venv.reset(seed=4)
    world, rng = venv.world, np.random.default_rng(4)
    checked = 0
    for _ in range(150):
        before = [world.explored.copy(), world.visits.copy(), world.known.copy()]
        world.step(rng.integers(0, 5, (8, 3)), venv._rngs)
        for b, s, d in zip(*np.nonzero(world._keep), strict=True):
            if not world.alive[b, s] or not world.alive[b, d]:
                continue
            assert (world.explored[b, d] >= before[0][b, s]).all()
            assert (world.visits[b, d] >= before[1][b, s]).all()
            assert (world.known[b, d] >= before[2][b, s]).all()
            checked += 1
    assert checked > 500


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
