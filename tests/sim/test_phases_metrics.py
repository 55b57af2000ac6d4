"""Return to base, termination, truncation and the episode metrics on hand-made maps."""

import numpy as np

import sim
from sim.world import DONE, EXPLORING, RETURNING
from uavfleet.core.grid import Action

W, U, D, L, R = (int(a) for a in Action)


def test_full_coverage_then_auto_return_then_termination(make_scenario):
    env = sim.make_env(make_scenario(["....."], [(0, 0)], (0, 0), max_steps=50))
    env.reset(seed=0)
    for _ in range(3):
        _, _, term, _, infos = env.step({"uav_0": R})
        assert infos["uav_0"]["phase"] == EXPLORING and not term["uav_0"]
    env.step({"uav_0": R})  # last cell: coverage complete -> returning
    assert env.world.phase[0, 0] == RETURNING
    for _ in range(3):
        env.step({"uav_0": R})  # ignored: the autopilot flies home
    assert env.world.phase[0, 0] == RETURNING
    _, _, term, trunc, _ = env.step({"uav_0": R})
    assert term == {"uav_0": True} and trunc == {"uav_0": False} and env.agents == []
    m = env.last_metrics
    assert m["makespan"] == 4 and m["steps"] == 8 and m["coverage"] == 1.0
    assert m["returned"] == 1 and m["all_returned"] and m["returned_agents"] == [0]


def test_turns_home_when_the_budget_only_covers_the_way_back(make_scenario):
    # 1 x 8 corridor, budget 10, margin 2: after k steps east the agent is k from home and has
    # 10 - k steps left; it turns when 10 - k <= k + 2, i.e. at k = 4.
    env = sim.make_env(make_scenario(["........"], [(0, 0)], (0, 0), max_steps=10))
    env.reset(seed=0)
    for k in range(1, 5):
        env.step({"uav_0": R})
        assert env.world.phase[0, 0] == (RETURNING if k == 4 else EXPLORING), k
    for _ in range(4):
        _, _, term, trunc, _ = env.step({"uav_0": W})
    assert term["uav_0"] and not trunc["uav_0"]
    m = env.last_metrics
    assert m["makespan"] is None and m["coverage"] == 5 / 8 and m["all_returned"]


def test_without_auto_return_the_policy_flies_home_and_budget_truncates(make_scenario):
    env = sim.make_env(make_scenario(["..."], [(0, 0)], (0, 0), max_steps=6), auto_return=False)
    env.reset(seed=0)
    env.step({"uav_0": R})
    env.step({"uav_0": R})
    assert env.world.phase[0, 0] == RETURNING
    env.step({"uav_0": W})  # not overridden
    assert env.world.positions_rc()[0].tolist() == [[0, 2]]
    env.step({"uav_0": L})
    env.step({"uav_0": W})
    _, _, term, trunc, _ = env.step({"uav_0": W})
    assert trunc["uav_0"] and not term["uav_0"]
    assert env.last_metrics["returned"] == 0
    assert not env.last_metrics["all_returned"]


def test_metrics_on_a_tiny_map(make_scenario):
    # 2 x 3, one obstacle: free cells F = 5, N = 2 -> lower bound ceil(3 / 2) = 2.
    scn = make_scenario(["..#", "..."], [(0, 0), (1, 2)], (1, 0), max_steps=20)
    env = sim.make_env(scn)
    env.reset(seed=0)
    assert scn.lower_bound == 2
    env.step({"uav_0": R, "uav_1": L})  # uav_0 -> (0,1) new, uav_1 -> (1,1) new
    env.step({"uav_0": D, "uav_1": L})  # uav_0 -> (1,1) refused (occupied); uav_1 -> (1,0)
    # covered all 5 at step 2; uav_1 is at base (1,0) -> done; uav_0 returns: (0,1)->(0,0)...
    assert env.world.makespan[0] == 2
    metrics = None
    for _ in range(5):
        _, _, term, _, _ = env.step({"uav_0": W, "uav_1": W})
        if term["uav_0"]:
            metrics = env.last_metrics
            break
    assert metrics is not None
    assert metrics["coverage"] == 1.0 and metrics["makespan"] == 2
    assert metrics["lower_bound"] == 2 and metrics["illegal_moves"] == 1
    # uav_0 visited (0,0),(0,1), then flies home (0,1)->(1,1)->(1,0); uav_1 visited
    # (1,2),(1,1),(1,0): cells seen by both are (1,1) and (1,0) -> overlap 2 / 5.
    assert metrics["overlap"] == 2 / 5
    owner = metrics["owner"]
    assert owner.tolist() == [[0, 0, -1], [1, 1, 1]]
    assert metrics["cells_per_agent"] == [2, 3]
    assert metrics["all_returned"] and metrics["returned"] == 2
    assert env.world.phase[0].tolist() == [DONE, DONE]


def test_episode_stats_match_between_infos_and_vector_env(make_scenario):
    scn = make_scenario(["..#", "..."], [(0, 0), (1, 2)], (1, 0), max_steps=20)
    venv = sim.make_vector_env([scn], num_envs=1)
    venv.reset(seed=0)
    script = [[R, L], [D, L], [W, W], [W, W], [W, W], [W, W]]
    eps = []
    for a in script:
        eps += venv.step(np.array([a])).episodes
    assert len(eps) == 1
    assert eps[0].overlap == 2 / 5 and eps[0].makespan == 2 and eps[0].cells_per_agent == [2, 3]


def test_two_uavs_flying_home_into_one_cell_take_turns_instead_of_deadlocking(make_scenario):
    # After one step both turn home (4 steps left = the way home plus the margin). Their BFS
    # steps home both enter (0, 1), the only way down to the base: the lower id goes first.
    env = sim.make_env(make_scenario(["...", "#.#"], [(0, 0), (0, 2)], (1, 1), max_steps=5))
    env.reset(seed=0)
    env.step({"uav_0": W, "uav_1": W})
    assert (env.world.phase[0] == RETURNING).all()
    env.step({"uav_0": W, "uav_1": W})
    assert env.world.positions_rc()[0].tolist() == [[0, 1], [0, 2]]
    for _ in range(2):  # uav_0 lands on the base; uav_1 follows into the cell it left
        env.step({"uav_0": W, "uav_1": W})
    assert env.world.positions_rc()[0].tolist() == [[1, 1], [0, 1]]
    _, _, term, _, _ = env.step({"uav_0": W, "uav_1": W})
    assert term == {"uav_0": True, "uav_1": True}
    assert env.last_metrics["all_returned"]
