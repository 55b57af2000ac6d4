import itertools

import numpy as np

from uavfleet.core import (
    Action,
    distance_field,
    distance_from,
    nearest_frontier,
    shortest_path,
    step_downhill,
)
from uavfleet.core.grid import action_between, move, static_action_mask

MAZE = np.array([[c == "#" for c in row] for row in ["....#..", ".##.#..", "...#...", "#......"]])


def test_distances_go_around_walls():
    dist = distance_from(MAZE, (0, 0))
    assert dist[0, 0] == 0 and dist[0, 3] == 3
    assert dist[0, 5] == 11  # around both walls through row 3
    assert dist[0, 4] == -1


def test_batched_distance_field_equals_single():
    sources = np.zeros((2, *MAZE.shape), bool)
    sources[0, 0, 0] = True
    sources[1, 3, 6] = True
    batch = distance_field(MAZE[None], sources)
    np.testing.assert_array_equal(batch[0], distance_from(MAZE, (0, 0)))
    np.testing.assert_array_equal(batch[1], distance_from(MAZE, (3, 6)))


def test_a_search_until_targets_stops_at_their_wave_and_agrees_below_it():
    rng = np.random.default_rng(7)
    stopped_early = 0
    for _ in range(300):
        h, w = (int(v) for v in rng.integers(2, 25, 2))
        obstacles = rng.random((h, w)) < 0.3
        free = np.argwhere(~obstacles)
        if not len(free):
            continue
        start = tuple(int(v) for v in free[rng.integers(len(free))])
        targets = (rng.random((h, w)) < 0.1) & ~obstacles
        full = distance_from(obstacles, start)
        cut = distance_from(obstacles, start, until=targets)
        reached = targets & (full >= 0)
        nearest = int(full[reached].min()) if reached.any() else full.max()
        # Every cell up to the nearest target's distance keeps it; nothing farther is searched.
        np.testing.assert_array_equal(cut[full <= nearest], full[full <= nearest])
        assert (cut[full > nearest] == -1).all()
        stopped_early += int((full > nearest).any())
    assert stopped_early > 100
    assert (
        distance_from(MAZE, (0, 0), until=np.zeros_like(MAZE)) == distance_from(MAZE, (0, 0))
    ).all()


def test_shortest_path_and_downhill_steps():
    path = shortest_path(MAZE, (0, 0), (0, 6))
    assert path is not None and path[0] == (0, 0) and path[-1] == (0, 6)
    assert len(path) - 1 == distance_from(MAZE, (0, 6))[0, 0]
    for a, b in itertools.pairwise(path):
        assert not MAZE[b] and abs(a[0] - b[0]) + abs(a[1] - b[1]) == 1
    assert shortest_path(MAZE, (0, 0), (0, 4)) is None
    assert step_downhill(distance_from(MAZE, (0, 6)), (0, 6)) == Action.WAIT


def test_nearest_frontier_prefers_the_closest_unexplored_cell():
    explored = ~MAZE.copy()
    explored[3, 6] = False
    explored[0, 1] = False
    assert nearest_frontier(MAZE, explored, (0, 0)) == (0, 1)
    explored[0, 1] = True
    assert nearest_frontier(MAZE, explored, (0, 0)) == (3, 6)
    explored[3, 6] = True
    assert nearest_frontier(MAZE, explored, (0, 0)) is None


def test_action_table_follows_the_grid_convention():
    assert move((2, 2), Action.UP) == (1, 2)  # north is row - 1
    assert move((2, 2), Action.RIGHT) == (2, 3)  # east is col + 1
    assert action_between((2, 2), (3, 2)) == Action.DOWN
    mask = static_action_mask(MAZE, (0, 3))
    assert mask.tolist() == [True, False, True, True, False]
