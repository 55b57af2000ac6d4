"""A node's copy of the fused map, without Zenoh: seeding, recording, merging, its version."""

import pytest

from uavfleet.core.fusion import FusionMap
from uavfleet.fusion.codec import DecodeError
from uavfleet.fusion.config import MeshError
from uavfleet.fusion.replica import MapReplica


def test_a_vehicle_replica_starts_empty_and_versions_only_changes():
    replica = MapReplica(None, (3, 4), 2)
    assert replica.has_map and replica.fusion.shape == (3, 4) and replica.version == 0
    new, delta = replica.record_visits(1, [(0, 0), (2, 3)])
    assert new == 2 and delta is not None and replica.version == 1
    assert replica.fusion.explored[0, 0] and replica.fusion.visits[1, 2, 3] == 1
    new, delta = replica.record_obstacles([(1, 1)])
    assert (new, replica.version) == (1, 2) and replica.fusion.obstacles[1, 1]
    new, delta = replica.record_obstacles([(1, 1)])  # known already: nothing to publish
    assert (new, delta, replica.version) == (0, None, 2)


def test_an_observer_learns_the_grid_from_the_first_delta_or_snapshot():
    source = MapReplica(None, (2, 5), 3)
    _, delta = source.record_visits(2, [(1, 4)])
    observer = MapReplica(None, None, None)
    assert not observer.has_map
    with pytest.raises(MeshError, match="not learnt the grid"):
        _ = observer.fusion
    assert observer.merge_delta(2, delta) and observer.fusion.shape == (2, 5)
    assert not observer.merge_delta(2, delta)  # a duplicate changes nothing
    assert observer.version == 1
    other = MapReplica(None, None, None)
    assert other.merge_snapshot(source.fusion)
    assert (other.fusion.visits == source.fusion.visits).all()
    assert other.fusion is not source.fusion  # a copy, not the sender's map


def test_a_snapshot_or_seed_of_another_grid_is_refused():
    replica = MapReplica(None, (3, 3), 2)
    with pytest.raises(DecodeError, match="snapshot"):
        replica.merge_snapshot(FusionMap.empty((3, 4), 2))
    with pytest.raises(DecodeError):
        replica.merge_snapshot(FusionMap.empty((3, 3), 3))
    assert replica.version == 0
    with pytest.raises(MeshError, match="initial map is"):
        MapReplica(FusionMap.empty((3, 3), 2), (4, 4), 2)
