"""Baselines under unknown terrain and lost UAVs: the pieces that do not need the simulator."""

import itertools

import numpy as np

from tests.baselines.conftest import grid, observe_all
from uavfleet.baselines import make_baseline
from uavfleet.baselines._view import vanished
from uavfleet.baselines.partition import PartitionPlanner, plan_coverage
from uavfleet.core import Cell, Scenario


def test_a_uav_no_teammate_sees_has_vanished():
    obstacles = grid(["....", "....", "...."])
    obs = observe_all(obstacles, [(0, 0), (1, 2), (2, 3)])
    assert vanished(obs) == set()
    obs[0, 2][2, 3] = obs[1, 2][2, 3] = 0.0  # nobody shows agent 2 any more
    assert vanished(obs) == {2}
    assert vanished(obs[:1]) == set()  # alone, nobody to miss


def test_the_planners_see_only_declared_obstacles():
    obstacles = grid(["....", ".##.", "...."])
    declared = np.zeros_like(obstacles)
    scn = Scenario("h", obstacles, ((0, 0), (2, 3)), (0, 0), 50, declared)
    plan = plan_coverage(scn)
    assert (plan.owner[1, 1:3] >= 0).all()  # the hidden block is planned as free
    assert sum(len(p) for p in plan.paths) >= 12


def test_a_static_route_is_repaired_around_a_found_obstacle():
    obstacles = grid(["......", "......", "......"])
    scn = Scenario("r", obstacles, ((0, 0),), (0, 0), 50)
    planner = make_baseline("partition-static")
    assert isinstance(planner, PartitionPlanner) and not planner.replan
    planner.reset(scn, 0)
    before = list(planner._paths[0])
    known = np.zeros_like(obstacles)
    blocked = before[3]
    known[blocked] = True
    planner._repair(0, known)
    after = planner._paths[0]
    assert blocked not in after
    # every other route cell still comes, in order, and each step is one cell
    rest = iter(after)
    assert all(any(cell == c for c in rest) for cell in before if cell != blocked)
    assert all(abs(a.row - b.row) + abs(a.col - b.col) == 1 for a, b in itertools.pairwise(after))
    assert not any(known[c] for c in after)


def test_partition_replans_for_the_survivors_when_a_uav_vanishes():
    obstacles = grid(["......", "......", "......", "......"])
    scn = Scenario("l", obstacles, ((0, 0), (3, 5)), (0, 0), 80)
    planner = make_baseline("partition")
    planner.reset(scn, 0)
    obs = observe_all(obstacles, [(0, 0), (3, 5)])
    obs[0, 2][3, 5] = 0.0  # agent 1's liveliness lapsed
    masks = np.ones((2, 5), dtype=bool)
    planner.act(obs, masks)
    assert planner._lost == {1}
    survivor = {Cell(int(r), int(c)) for r, c in planner._paths[0]}
    assert len(survivor) == 23  # every cell but its own start, which is explored
    assert planner._paths[1] == [Cell(3, 5)]
