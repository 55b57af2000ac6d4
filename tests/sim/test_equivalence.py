"""The vector env and the ParallelEnv are the same world: same seeds and actions, same results."""

import numpy as np
import pytest

import sim


def drive(spec, num_envs, steps, seed, **options):
    venv = sim.make_vector_env(spec, num_envs=num_envs, **options)
    envs = [sim.make_env(spec, **options) for _ in range(num_envs)]
    vobs = venv.reset(seed=seed)
    singles = [env.reset(seed=seed + i) for i, env in enumerate(envs)]
    for i, (obs, _infos) in enumerate(singles):
        np.testing.assert_array_equal(vobs[i], np.stack([obs[a] for a in envs[i].possible_agents]))
    rng = np.random.default_rng(seed)
    agents = envs[0].possible_agents
    finished = 0
    for _ in range(steps):
        masks = venv.action_masks()
        for i, (_, infos) in enumerate(singles):
            np.testing.assert_array_equal(
                masks[i], np.stack([infos[a]["action_mask"] for a in agents])
            )
        # random actions, mostly legal, some not
        actions = rng.integers(0, 5, (num_envs, len(agents)))
        out = venv.step(actions)
        by_env = {ep.env_index: ep for ep in out.episodes}
        for i, env in enumerate(envs):
            obs, rew, term, trunc, infos = env.step(
                {a: int(actions[i, j]) for j, a in enumerate(agents)}
            )
            np.testing.assert_array_equal(out.rewards[i], [rew[a] for a in agents])
            assert out.terminated[i] == term[agents[0]]
            assert out.truncated[i] == trunc[agents[0]]
            assert out.coverage[i] == pytest.approx(
                by_env[i].coverage if i in by_env else out.coverage[i]
            )
            if i in by_env:
                want = dict(env.last_metrics)
                got = by_env[i].to_dict()
                np.testing.assert_array_equal(want.pop("owner"), got.pop("owner"))
                got.pop("env_index"), want.pop("env_index")
                assert got == want
                finished += 1
                obs, infos = env.reset()  # the vector env reset this one automatically
            np.testing.assert_array_equal(out.obs[i], np.stack([obs[a] for a in agents]))
            singles[i] = (obs, infos)
        np.testing.assert_array_equal(venv.state(), np.stack([env.state() for env in envs]))
    return finished


def test_shared_map_random_specs_with_autoreset():
    assert drive("random:5x7:0.15:3:steps=25", num_envs=4, steps=80, seed=11) >= 8


def test_per_agent_comm_with_loss_delay_snapshots_and_noise():
    finished = drive(
        "random:6x5:0.1:2:steps=30:starts=base",
        num_envs=3,
        steps=70,
        seed=2,
        comm="per-agent",
        comm_loss=0.3,
        comm_delay=2,
        snapshot_every=7,
        obs_noise=0.05,
    )
    assert finished >= 4


def test_scenarios_that_finish_early(make_scenario):
    # tiny maps finish (all agents home) long before the budget, on different steps
    scns = [
        make_scenario(["...", "..."], [(0, 0), (1, 2)], (0, 0), max_steps=40, name="a"),
        make_scenario([".#.", "..."], [(0, 0), (0, 2)], (1, 1), max_steps=40, name="b"),
    ]
    venv = sim.make_vector_env(scns, num_envs=2)
    venv.reset(seed=0)
    ends = []
    rng = np.random.default_rng(1)
    for t in range(60):
        out = venv.step(rng.integers(0, 5, (2, 2)))
        ends += [(t, ep.scenario, ep.terminated) for ep in out.episodes]
    assert any(term for _, _, term in ends)
    assert {name for _, name, _ in ends} == {"a", "b"}


@pytest.mark.parametrize("options", [{}, {"comm": "per-agent", "comm_loss": 0.2, "obs_noise": 0.1}])
def test_a_pickled_vector_env_goes_on_exactly_like_the_original(options):
    import pickle

    venv = sim.make_vector_env("random:5x6:0.1:2:steps=20", num_envs=3, **options)
    venv.reset(seed=4)
    rng = np.random.default_rng(0)
    for _ in range(7):
        venv.step(rng.integers(0, 5, (3, 2)))
    clone = pickle.loads(pickle.dumps(venv))
    for _ in range(40):
        acts = rng.integers(0, 5, (3, 2))
        a, b = venv.step(acts), clone.step(acts)
        np.testing.assert_array_equal(a.obs, b.obs)
        np.testing.assert_array_equal(a.rewards, b.rewards)
        np.testing.assert_array_equal(a.coverage, b.coverage)
        assert [e.to_dict() for e in a.episodes] == [e.to_dict() for e in b.episodes]
    assert np.shares_memory(clone.world.gt_explored, clone.world.explored) == (not options)


@pytest.mark.parametrize(
    "spec, options",
    [
        ("random:7x7:0.3:3:steps=40:hidden=1:lose=1", {}),
        (
            "random:8x6:0.25:3:steps=45:starts=base",
            {
                "comm": "per-agent",
                "comm_loss": 0.2,
                "comm_delay": 2,
                "snapshot_every": 6,
                "hidden_obstacles": 0.6,
                "sense_radius": 2,
                "lose_uavs": 2,
                "loss_lease": 2,
            },
        ),
    ],
)
def test_hidden_obstacles_sensing_and_losses_step_for_step(spec, options):
    assert drive(spec, num_envs=3, steps=90, seed=5, **options) >= 3
