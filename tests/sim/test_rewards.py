"""Each reward term on its own (the others switched off), on a 2 x 4 map."""

import pytest

import sim
from sim.rewards import RewardConfig, RewardConfigError
from uavfleet.core.grid import Action

W, U, D, L, R = (int(a) for a in Action)


def run(make_scenario, terms, script, grid=("....", "...."), starts=((0, 0),), base=(1, 0)):
    cfg = RewardConfig().only(*terms)
    env = sim.make_env(make_scenario(list(grid), list(starts), base), rewards=cfg)
    env.reset(seed=0)
    out = []
    for step in script:
        _, rewards, *_ = env.step(dict(zip(env.possible_agents, step, strict=False)))
        out.append([rewards[a] for a in env.possible_agents])
    return out


def test_all_terms_off_gives_zero(make_scenario):
    cfg = RewardConfig().only()
    assert all(getattr(cfg, t) == 0.0 for t in RewardConfig.terms())
    assert run(make_scenario, (), [[R], [L], [U], [W]]) == [[0.0]] * 4


def test_new_cell_and_revisit(make_scenario):
    assert run(make_scenario, ("new_cell",), [[R], [L], [R], [R]]) == [[2.0], [0.0], [0.0], [2.0]]
    assert run(make_scenario, ("revisit",), [[R], [L], [R], [R]]) == [[0.0], [-0.5], [-0.5], [0.0]]


def test_rescaling_a_term(make_scenario):
    cfg = RewardConfig(new_cell=5.0).only("new_cell")
    env = sim.make_env(make_scenario(["...."], [(0, 0)], (0, 0)), rewards=cfg)
    env.reset(seed=0)
    assert env.step({"uav_0": R})[1]["uav_0"] == 5.0


def test_illegal_and_lazy(make_scenario):
    assert run(make_scenario, ("illegal",), [[U], [L], [R]]) == [[-1.0], [-1.0], [0.0]]
    assert run(make_scenario, ("lazy",), [[W], [R], [W]]) == [[-1.0], [0.0], [-1.0]]


def test_frontier_approach_rewards_moves_towards_unexplored_cells(make_scenario):
    # 1 x 6 corridor, start in the middle; unexplored on both sides.
    grid, starts = ["......"], [(0, 2)]
    got = run(make_scenario, ("frontier_approach",), [[R], [L], [L], [L]], grid, starts, (0, 2))
    # R: distance 1 -> 0 (enters unexplored): bonus. L from (0,3): the nearest unexplored is
    # (0,4) at 1 step, moving west goes to distance 2: none. Then L from (0,2): (0,1) is at 1,
    # (0,1) unexplored at 0: bonus. Then L from (0,1) into (0,0): bonus.
    assert got == [[pytest.approx(0.1)], [0.0], [pytest.approx(0.1)], [pytest.approx(0.1)]]


def test_lfusion_penalty_scales_with_visits_of_the_entered_cell(make_scenario):
    got = run(make_scenario, ("lfusion_lambda",), [[R], [L], [R], [L]])
    # entering (0,1) new: L=0; back to the start (0,0): L=1; (0,1) again: L=1; start: L=2.
    assert [g[0] for g in got] == pytest.approx([0.0, -0.05, -0.05, -0.1])


def test_completion_goes_to_every_agent_once(make_scenario):
    got = run(
        make_scenario, ("completion",), [[R, W], [R, W], [W, W]], ["...."], [(0, 0), (0, 3)], (0, 0)
    )
    assert got == [[0.0, 0.0], [100.0, 100.0], [0.0, 0.0]]


def test_makespan_term_is_paid_each_step_until_full_coverage(make_scenario):
    # 1 x 4, two UAVs at the ends: the second step covers the last cell; after it, nothing.
    cfg = RewardConfig(makespan=-1.0).only("makespan")
    env = sim.make_env(make_scenario(["...."], [(0, 0), (0, 3)], (0, 0)), rewards=cfg)
    env.reset(seed=0)
    got = [env.step(dict(zip(env.possible_agents, s, strict=True)))[1] for s in ([W, W], [R, L])]
    got.append(env.step({"uav_0": W, "uav_1": W})[1])
    assert [list(g.values()) for g in got] == [[-1.0, -1.0], [-1.0, -1.0], [0.0, 0.0]]
    assert RewardConfig().makespan == 0.0  # off by default: the paper has no such term


def test_return_home_bonus_on_reaching_base(make_scenario):
    # 1 x 3: cover by going east twice, then auto-return flies home in two steps.
    got = run(make_scenario, ("return_home",), [[R], [R], [W], [W]], ["..."], [(0, 0)], (0, 0))
    assert got[:3] == [[0.0], [0.0], [0.0]] and got[3] == [10.0]


def test_unknown_terms_are_named():
    with pytest.raises(RewardConfigError, match="novelty"):
        RewardConfig().without("novelty")
    assert RewardConfig().without("lazy").lazy == 0.0
    assert RewardConfig.from_dict({"lazy": -2}).lazy == -2.0
