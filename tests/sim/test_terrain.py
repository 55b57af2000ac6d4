"""Hidden obstacles, sensing and lost UAVs in the simulated world."""

import numpy as np
import pytest

import sim
from sim import kernels
from uavfleet.core.observation import OBS_CHANNELS
from uavfleet.core.sensing import cells_left, sense

OBST, TEAM = OBS_CHANNELS.index("obstacle"), OBS_CHANNELS.index("teammates")


def run_random(env, steps, seed, check):
    rng = np.random.default_rng(seed)
    obs, infos = env.reset(seed=seed)
    for _ in range(steps):
        check(env, obs)
        masks = env.action_masks()
        acts = {a: int(rng.choice(np.flatnonzero(masks[i]))) for i, a in enumerate(env.agents)}
        obs, _, _, _, infos = env.step(acts)
        if not env.agents:
            obs, infos = env.reset()
    return infos


@pytest.mark.parametrize("comm", [{}, {"comm": "per-agent", "comm_loss": 0.3, "comm_delay": 1}])
def test_each_map_copy_counts_what_it_can_still_reach(comm):
    """The kernel's incremental left count equals the core's BFS count at every step, and the
    known layer only ever holds true obstacles, the declared ones included."""
    env = sim.make_env("random:9x9:0.35:3:steps=60:hidden=1", snapshot_every=5, **comm)

    def check(env, obs):
        w = env.world
        base = tuple(w.base[0])
        for m in range(w.M):
            known = w.known[0, m].reshape(w.H, w.W)
            explored = w.explored[0, m].reshape(w.H, w.W)
            assert w.left[0, m] == cells_left(explored, known, base)
            assert not (known & ~w.obstacles[0]).any()
            assert (known >= w.declared[0].reshape(w.H, w.W)).all()
            # every cell a copy holds as explored came with what was sensed there
            sensed = known.copy()
            for cell in np.argwhere(explored):
                sense(sensed, w.obstacles[0], tuple(cell), 1)
            assert np.array_equal(sensed, known)

    run_random(env, 400, 3, check)


def test_the_obstacle_channel_is_what_the_agent_knows():
    env = sim.make_env("random:10x10:0.3:2:steps=80:hidden=1", comm="per-agent")

    def check(env, obs):
        w = env.world
        for i, agent in enumerate(env.possible_agents):
            seen = obs[agent][OBST] > 0
            assert np.array_equal(seen, w.known[0, i].reshape(w.H, w.W))
            # radius 1: the cells around the UAV are known as they are
            r, c = divmod(int(w.pos[0, i]), w.W)
            window = (slice(max(r - 1, 0), r + 2), slice(max(c - 1, 0), c + 2))
            assert np.array_equal(seen[window], w.obstacles[0][window])
            assert not w.obstacles[0].reshape(-1)[w.pos[0, i]]

    run_random(env, 300, 1, check)
    found = env.world.known[0].any(axis=0) & ~env.world.declared[0]
    assert found.any()  # something hidden was found and shown


def test_with_every_obstacle_declared_the_observation_is_the_truth():
    a = sim.make_env("random:8x8:0.2:3:steps=30")
    obs, _ = a.reset(seed=7)
    for agent in a.possible_agents:
        assert np.array_equal(obs[agent][OBST] > 0, a.world.obstacles[0])


def test_the_compiled_sensing_is_the_core_function():
    rng = np.random.default_rng(0)
    h, w = 7, 9
    for _ in range(100):
        truth = rng.random((h, w)) < 0.4
        known = (rng.random((h, w)) < 0.2) & truth
        cell = (int(rng.integers(h)), int(rng.integers(w)))
        radius = int(rng.integers(1, 4))
        core = known.copy()
        sense(core, truth, cell, radius)
        k = known.reshape(1, 1, -1).copy()
        reach = np.zeros_like(k)  # nothing reachable: only the layer changes
        left = np.zeros((1, 1), dtype=np.int64)
        kernels.sense_into(
            0, 0, cell[0] * w + cell[1], truth.reshape(1, -1), radius, k, reach,
            np.zeros_like(k), left, 0, w, np.empty(h * w, dtype=np.int64),
            np.zeros(h * w, dtype=np.int64), 1,
        )  # fmt: skip
        assert np.array_equal(k.reshape(h, w), core)


def test_a_lost_uav_stops_and_vanishes_from_view_after_its_lease():
    env = sim.make_env("random:12x12:0.1:3:steps=200:lose=1", loss_lease=4)
    obs, _ = env.reset(seed=2)
    w = env.world
    who = int(np.flatnonzero(w.lost_at[0] >= 0)[0])
    at = int(w.lost_at[0, who])
    lo, hi = int(np.ceil(0.1 * w.lower_bound[0])), int(0.6 * w.lower_bound[0])
    assert lo <= at <= hi
    others = [a for i, a in enumerate(env.possible_agents) if i != who]
    cell = None
    while env.agents:
        t = int(w.t[0])
        if t == at - 1:
            cell = int(w.pos[0, who])
        if t >= at:
            assert int(w.pos[0, who]) == cell
            assert env.action_masks()[who].tolist() == [True, False, False, False, False]
            r, c = divmod(cell, w.W)
            shown = [obs[a][TEAM][r, c] > 0 for a in others]
            teammate_there = any(int(w.pos[0, j]) == cell for j in range(w.N) if j != who)
            if not teammate_there:
                assert all(shown) == (t < at + 4) and any(shown) == (t < at + 4)
        acts = {a: int(np.random.default_rng(t).integers(0, 5)) for a in env.agents}
        obs, _, _, _, _ = env.step(acts)
    metrics = env.last_metrics
    assert metrics["lost_agents"] == [who]
    assert metrics["survivor_lower_bound"] > metrics["lower_bound"]


@pytest.mark.parametrize("bad, match", [
    ({"sense_radius": 0}, r"in 1\.\.256"),
    ({"hidden_obstacles": 1.5}, r"\[0, 1\]"),
    ({"lose_uavs": -1}, ">= 0"),
])  # fmt: skip
def test_bad_terrain_options_are_refused(bad, match):
    with pytest.raises(sim.SimConfigError, match=match):
        sim.make_env("random:5x5:0.1:2", **bad)


def test_losing_every_uav_is_refused():
    env = sim.make_env("random:5x5:0.1:2", lose_uavs=2)
    with pytest.raises(ValueError, match="at least one"):
        env.reset(seed=0)
