import numpy as np
import pytest

from uavfleet.core import OBS_CHANNELS, Action, Cell, FusionMap, Phase, Scenario
from uavfleet.onboard.area_grid import make_grid
from uavfleet.onboard.decide import Decider


class FixedPolicy:
    """Always asks for one action; records what it was shown."""

    name = "fixed"

    def __init__(self, action: int) -> None:
        self.action = action
        self.seen: list[tuple[np.ndarray, np.ndarray]] = []
        self.scenario: Scenario | None = None

    def reset(self, scenario, seed):
        self.scenario = scenario

    def act(self, obs, masks):
        self.seen.append((obs.copy(), masks.copy()))
        return np.full(len(obs), self.action, dtype=np.int64)


def grid_3x5(policy_grid=(6, 7)):
    obstacles = np.zeros((3, 5), bool)
    obstacles[1, 2] = True
    return make_grid(obstacles, (0, 0), policy_grid)


def decider(action: int, fallback=None, policy_grid=(6, 7), num_agents=3):
    policy = FixedPolicy(action)
    d = Decider(grid_3x5(policy_grid), policy, fallback, num_agents)
    d.reset([(0, 0)])
    return d, policy


def test_observation_is_padded_to_the_policy_grid_with_obstacles():
    d, policy = decider(Action.RIGHT)
    fusion = FusionMap.empty((3, 5), 3)
    fusion.visit(0, (0, 0))
    fusion.visit(1, (2, 4))
    d.decide(fusion, (0, 0), teammates=[(2, 4)])
    obs, _ = policy.seen[-1]
    assert obs.shape == (1, len(OBS_CHANNELS), 6, 7)
    ch = dict(zip(OBS_CHANNELS, obs[0], strict=True))
    assert ch["obstacle"][3:, :].all() and ch["obstacle"][:, 5:].all()
    assert ch["obstacle"][1, 2] == 1 and ch["obstacle"][:3, :5].sum() == 1
    assert ch["self"][0, 0] == 1 and ch["self"].sum() == 1
    assert ch["teammates"][2, 4] == 1 and ch["teammates"].sum() == 1
    assert ch["explored"].sum() == 2
    assert policy.scenario is not None and policy.scenario.shape == (6, 7)


def test_mask_blocks_obstacles_edges_and_teammate_cells_but_never_the_base():
    d, _ = decider(Action.WAIT)
    fusion = FusionMap.empty((3, 5), 3)
    # From (0, 2): north is off the grid, south is the obstacle, east held, west claimed.
    dec = d.decide(fusion, (0, 2), teammates=[(0, 3)], claimed=[(0, 1)])
    assert dec.mask == (True, False, False, False, False)
    # The base (0, 0) stays enterable even when a teammate sits on it.
    dec = d.decide(fusion, (0, 1), teammates=[(0, 0)])
    assert dec.mask[Action.LEFT]


def test_sensed_obstacles_are_masked_shown_and_rerouted_around_on_the_way_home():
    d, policy = decider(Action.RIGHT)
    fusion = FusionMap.empty((3, 5), 3)
    assert d.decide(fusion, (0, 3)).action == Action.RIGHT  # (0, 4) looks free
    assert d.home_distance((2, 4)) == 6
    fusion.obstacles[0, 4] = fusion.obstacles[1, 3] = True  # a teammate found them
    dec = d.decide(fusion, (0, 3))
    assert not dec.mask[Action.RIGHT] and not dec.mask[Action.DOWN]
    assert dec.illegal and dec.action == Action.WAIT
    obstacle = policy.seen[-1][0][0, OBS_CHANNELS.index("obstacle")]
    assert obstacle[0, 4] == 1 and obstacle[1, 3] == 1 and obstacle[1, 2] == 1
    # (2, 4) home: (1, 3) is walled off now, so the way runs along the south row.
    assert d.home_distance((2, 4)) == 6 and d.home_distance((1, 4)) == 7
    assert d.decide(fusion, (2, 3), phase=Phase.RETURNING).target == Cell(2, 2)


def test_a_masked_policy_action_becomes_wait_and_is_flagged():
    d, _ = decider(Action.UP)  # north of row 0 is off the grid
    dec = d.decide(FusionMap.empty((3, 5), 3), (0, 3))
    assert dec.illegal and dec.action == Action.WAIT and dec.target == Cell(0, 3)
    d, _ = decider(Action.RIGHT)
    dec = d.decide(FusionMap.empty((3, 5), 3), (0, 3))
    assert not dec.illegal and dec.target == Cell(0, 4) and not dec.fallback


def test_the_planner_fallback_takes_over_after_patience_decisions_without_progress():
    from uavfleet.baselines.fallback import FrontierFallback

    d, _ = decider(Action.WAIT, fallback=FrontierFallback(patience=2))
    fusion = FusionMap.empty((3, 5), 3)
    fusion.visit(0, (0, 0))
    fusion.visit(0, (0, 1))
    decisions = [d.decide(fusion, (0, 1)) for _ in range(3)]
    assert [x.fallback for x in decisions] == [False, False, True]
    # Nearest unexplored from (0, 1): (0, 2) east or (1, 1) south, one step away.
    dec = decisions[-1]
    assert dec.policy_action == Action.WAIT and dec.action != Action.WAIT
    assert not fusion.explored[dec.target]
    # A teammate on every way forward: the fallback holds rather than collide.
    d, _ = decider(Action.WAIT, fallback=FrontierFallback(patience=0))
    dec = d.decide(fusion, (0, 1), teammates=[(0, 2), (1, 1)])
    assert dec.fallback and dec.action == Action.WAIT


def test_returning_follows_the_shortest_path_home_around_obstacles():
    d, policy = decider(Action.RIGHT)
    fusion = FusionMap.empty((3, 5), 3)
    cell, path = Cell(2, 2), []
    for _ in range(10):
        dec = d.decide(fusion, cell, phase=Phase.RETURNING)
        if dec.action == Action.WAIT:
            break
        cell = dec.target
        path.append(cell)
    assert cell == Cell(0, 0)
    assert len(path) == d.home_distance((2, 2)) == 4
    assert not policy.seen  # the policy is not asked on the way home


def test_returning_waits_when_the_only_way_home_is_held():
    d, _ = decider(Action.RIGHT)
    # (2, 0) -> (1, 0) is the only downhill step; a teammate holds (1, 0).
    dec = d.decide(FusionMap.empty((3, 5), 3), (2, 0), teammates=[(1, 0)], phase=Phase.RETURNING)
    assert dec.action == Action.WAIT


def test_unreachable_free_cells_and_oversized_areas_are_refused():
    from uavfleet.onboard.area_grid import GridMismatch

    obstacles = np.zeros((4, 4), bool)
    obstacles[1, :] = True
    with pytest.raises(GridMismatch, match="cannot be reached"):
        make_grid(obstacles, (0, 0), None)
    with pytest.raises(GridMismatch, match="at least 25x4"):
        make_grid(np.zeros((25, 4), bool), (0, 0), (20, 20), policy_name="policy p")
