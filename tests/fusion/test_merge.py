"""The CRDT through the wire: deltas and snapshots merge commutatively, associatively and
idempotently, so duplicated, reordered and replayed messages change nothing they should not."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from uavfleet.core.fusion import FusionMap
from uavfleet.fusion.codec import DecodeError, Delta, decode, delta_cells, encode
from uavfleet.fusion.merge import apply_delta, would_change

SHAPE, AGENTS, M = (4, 6), 3, "crdt"

visit = st.tuples(
    st.integers(0, AGENTS - 1), st.integers(0, SHAPE[0] - 1), st.integers(0, SHAPE[1] - 1)
)


def map_of(visits) -> FusionMap:
    fmap = FusionMap.empty(SHAPE, AGENTS)
    for a, r, c in visits:
        fmap.visit(a, (r, c))
    return fmap


def merged(*maps: FusionMap) -> FusionMap:
    out = FusionMap.empty(SHAPE, AGENTS)
    for m in maps:
        out.merge(m)
    return out


def wire(fmap: FusionMap) -> FusionMap:
    return decode(encode(M, 0xFFFF, 1, fmap), M).body


@settings(max_examples=150, deadline=None, database=None)
@given(st.lists(visit, max_size=30), st.lists(visit, max_size=30), st.lists(visit, max_size=30))
def test_snapshot_merge_is_a_semilattice(xs, ys, zs):
    a, b, c = (wire(map_of(v)) for v in (xs, ys, zs))
    assert merged(a, b).same_as(merged(b, a))
    ab_c = merged(merged(a, b), c)
    a_bc = merged(a, merged(b, c))
    assert ab_c.same_as(a_bc)
    assert merged(a, a).same_as(merged(a)) and not would_change(ab_c, a)


def deltas_of(visits) -> list[tuple[int, Delta]]:
    """What each vehicle publishes: after each visit, the cell with its own new counter."""
    fmap = FusionMap.empty(SHAPE, AGENTS)
    out = []
    for a, r, c in visits:
        fmap.visit(a, (r, c))
        d = Delta(SHAPE, AGENTS, delta_cells([(r, c, int(fmap.visits[a, r, c]))]))
        out.append((a, decode(encode(M, a, len(out), d), M).body))
    return out


@settings(max_examples=150, deadline=None, database=None)
@given(st.lists(visit, min_size=1, max_size=40), st.randoms(use_true_random=False))
def test_deltas_in_any_order_with_duplicates_give_the_same_map(visits, rnd):
    want = map_of(visits)
    msgs = deltas_of(visits)
    shuffled = msgs + [rnd.choice(msgs) for _ in range(len(msgs) // 2 + 1)]  # replays
    rnd.shuffle(shuffled)
    got = FusionMap.empty(SHAPE, AGENTS)
    for sender, delta in shuffled:
        apply_delta(got, sender, delta)
    assert got.same_as(want)
    # Mixing in a snapshot of a prefix, before or after, changes nothing either.
    prefix = map_of(visits[: len(visits) // 2])
    got.merge(prefix)
    assert got.same_as(want)


def test_apply_delta_reports_change_only_when_something_changed():
    fmap = FusionMap.empty(SHAPE, AGENTS)
    d = Delta(SHAPE, AGENTS, delta_cells([(1, 1, 2)]))
    assert apply_delta(fmap, 2, d) is True
    assert apply_delta(fmap, 2, d) is False
    assert int(fmap.visits[2, 1, 1]) == 2 and bool(fmap.explored[1, 1])
    assert not fmap.visits[:2].any()


def test_apply_delta_rejects_misfits():
    fmap = FusionMap.empty(SHAPE, AGENTS)
    with pytest.raises(DecodeError, match="shape"):
        apply_delta(fmap, 0, Delta((5, 6), AGENTS, delta_cells([(1, 1, 1)])))
    with pytest.raises(DecodeError, match="sender"):
        apply_delta(fmap, 3, Delta(SHAPE, AGENTS, delta_cells([(1, 1, 1)])))
    assert not fmap.explored.any() and np.all(fmap.visits == 0)


cell = st.tuples(st.integers(0, SHAPE[0] - 1), st.integers(0, SHAPE[1] - 1))


@settings(max_examples=100, deadline=None, database=None)
@given(st.lists(st.tuples(st.integers(0, AGENTS - 1), st.lists(cell, max_size=4)), max_size=6))
def test_sensed_obstacles_merge_by_or_through_deltas_and_snapshots(reports):
    """Obstacles arrive in deltas (any order, twice) and in snapshots: the same layer, the OR."""
    from uavfleet.fusion.codec import obstacle_cells

    want = np.zeros(SHAPE, dtype=bool)
    deltas = []
    for sender, cells in reports:
        for r, c in cells:
            want[r, c] = True
        if cells:
            deltas.append((sender, Delta(SHAPE, AGENTS, delta_cells([]), obstacle_cells(cells))))
    fmap = FusionMap.empty(SHAPE, AGENTS)
    for sender, delta in [*deltas, *reversed(deltas)]:
        apply_delta(fmap, sender, decode(encode(M, sender, 1, delta), M).body)
    assert np.array_equal(fmap.obstacles, want)
    snap = FusionMap.empty(SHAPE, AGENTS)
    assert would_change(snap, fmap) == bool(want.any())
    snap.merge(wire(fmap))
    assert snap.same_as(fmap) and not would_change(snap, fmap)


def test_the_daemon_store_keeps_the_sensed_obstacles(tmp_path):
    from uavfleet.fusion.daemon import MapStore

    fmap = map_of([(0, 1, 1)])
    fmap.obstacles[2, 3] = True
    store = MapStore(tmp_path, "crdt")
    store.save(fmap)
    loaded = store.load()
    assert loaded is not None and loaded.same_as(fmap) and loaded.obstacles[2, 3]
