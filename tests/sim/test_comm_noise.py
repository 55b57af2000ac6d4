"""The per-agent communication model and observation noise."""

import numpy as np

import sim
from uavfleet.core import OBS_CHANNELS
from uavfleet.core.grid import Action

W, U, D, L, R = (int(a) for a in Action)
EXPLORED = OBS_CHANNELS.index("explored")
VISITS = OBS_CHANNELS.index("visitation")


def corridor(make_scenario, **options):
    env = sim.make_env(
        make_scenario(["........"], [(0, 0), (0, 7)], (0, 0), max_steps=200), **options
    )
    obs, _ = env.reset(seed=0)
    return env, obs


def known(obs, agent):
    return np.flatnonzero(obs[agent][EXPLORED][0]).tolist()


def test_shared_map_everyone_knows_everything_at_once(make_scenario):
    env, _ = corridor(make_scenario)
    obs, *_ = env.step({"uav_0": W, "uav_1": L})
    assert known(obs, "uav_0") == known(obs, "uav_1") == [0, 6, 7]


def test_total_loss_without_snapshots_keeps_maps_apart(make_scenario):
    env, obs = corridor(make_scenario, comm="per-agent", comm_loss=1.0, snapshot_every=0)
    assert known(obs, "uav_0") == [0, 7]  # start cells are known to all
    for _ in range(3):
        obs, *_ = env.step({"uav_0": W, "uav_1": L})
    assert known(obs, "uav_0") == [0, 7]
    assert obs["uav_0"][VISITS][0, 5] == 0.0
    assert known(obs, "uav_1") == [0, 4, 5, 6, 7]
    # ground truth (critic state, metrics) still has every visited cell
    assert env.state()[1, 0].nonzero()[0].tolist() == [0, 4, 5, 6, 7]


def test_snapshots_merge_maps_even_when_deltas_are_lost(make_scenario):
    env, _ = corridor(
        make_scenario, comm="per-agent", comm_loss=1.0, snapshot_every=3, snapshot_loss=0.0
    )
    obs, *_ = env.step({"uav_0": R, "uav_1": L})
    obs, *_ = env.step({"uav_0": W, "uav_1": L})
    assert known(obs, "uav_0") == [0, 1, 7]
    obs, *_ = env.step({"uav_0": W, "uav_1": L})  # step 3: snapshot
    assert known(obs, "uav_0") == known(obs, "uav_1") == [0, 1, 4, 5, 6, 7]
    assert obs["uav_0"][VISITS][0, 5] == 0.25  # uav_1's visit counter came along


def test_deltas_arrive_exactly_k_steps_late(make_scenario):
    env, _ = corridor(make_scenario, comm="per-agent", comm_delay=2, snapshot_every=0)
    obs, *_ = env.step({"uav_0": W, "uav_1": L})  # step 1: uav_1 enters cell 6
    assert 6 not in known(obs, "uav_0")
    obs, *_ = env.step({"uav_0": W, "uav_1": L})  # step 2: enters cell 5
    assert 6 not in known(obs, "uav_0")
    obs, *_ = env.step({"uav_0": W, "uav_1": L})  # step 3: cell 6 arrives (sent at step 1)
    assert known(obs, "uav_0") == [0, 6, 7]
    obs, *_ = env.step({"uav_0": W, "uav_1": W})
    assert known(obs, "uav_0") == [0, 5, 6, 7]


def test_zero_delay_no_loss_matches_the_shared_map(make_scenario):
    a, _ = corridor(make_scenario)
    b, _ = corridor(make_scenario, comm="per-agent", snapshot_every=0)
    rng = np.random.default_rng(5)
    for _ in range(30):
        acts = {"uav_0": int(rng.integers(5)), "uav_1": int(rng.integers(5))}
        oa, ra, ta, _, _ = a.step(acts)
        ob, rb, tb, _, _ = b.step(acts)
        assert ra == rb and ta == tb
        for agent in oa:
            np.testing.assert_array_equal(oa[agent], ob[agent])
        if not a.agents:
            break


def test_partial_loss_is_seeded(make_scenario):
    def trace(seed):
        env = sim.make_env(
            make_scenario(["......", "......"], [(0, 0), (1, 5)], (0, 0)),
            comm="per-agent",
            comm_loss=0.5,
            comm_delay=1,
            snapshot_every=0,
        )
        env.reset(seed=seed)
        rng = np.random.default_rng(0)
        out = []
        for _ in range(12):
            obs, *_ = env.step({a: int(rng.integers(1, 5)) for a in env.possible_agents})
            out.append(obs["uav_0"][EXPLORED].copy())
        return np.array(out)

    np.testing.assert_array_equal(trace(3), trace(3))
    assert not np.array_equal(trace(3), trace(4))


def test_observation_noise_flips_the_observed_map_only(make_scenario):
    scn = make_scenario(["." * 10] * 10, [(0, 0), (9, 9)], (0, 0))
    clean = sim.make_env(scn)
    noisy = sim.make_env(scn, obs_noise=0.3)
    oc, _ = clean.reset(seed=1)
    on, _ = noisy.reset(seed=1)
    flipped = oc["uav_0"][EXPLORED] != on["uav_0"][EXPLORED]
    assert 15 <= flipped.sum() <= 45  # about 30 of 100 cells
    assert not np.array_equal(on["uav_0"][EXPLORED], on["uav_1"][EXPLORED])  # per agent
    for ch in ("obstacle", "self", "teammates", "visitation", "state"):
        i = OBS_CHANNELS.index(ch)
        np.testing.assert_array_equal(oc["uav_0"][i], on["uav_0"][i])
    # the map itself is untouched: the critic's explored channel is the truth
    np.testing.assert_array_equal(clean.state(), noisy.state())
    again = sim.make_env(scn, obs_noise=0.3)
    np.testing.assert_array_equal(again.reset(seed=1)[0]["uav_0"], on["uav_0"])


def test_the_loss_draws_are_each_envs_own_stream_in_order():
    """Delta-loss draws, then on a snapshot step the snapshot-loss draws, N x N each from the
    env's own generator: the numbers ``rng.random((N, N))`` gives, so a seed replays the same
    losses whichever code draws them."""
    n, b, every = 3, 4, 5
    world = sim.World(
        b, n, (6, 6), sim.SimOptions(comm=sim.CommConfig("per-agent", 0.3, 1, every, 0.6))
    )
    rngs = [np.random.default_rng(s) for s in range(b)]
    twins = [np.random.default_rng(s) for s in range(b)]
    world.t[:] = [0, 3, 4, 9]  # envs 2 and 3 are one step before a snapshot
    for _ in range(3):
        lost, keep = world._comm_draws(rngs)
        for i, twin in enumerate(twins):
            np.testing.assert_array_equal(lost[i], twin.random((n, n)) < 0.3)
            if (world.t[i] + 1) % every == 0:
                kept = ~(twin.random((n, n)) < 0.6) & ~np.eye(n, dtype=bool)
                np.testing.assert_array_equal(keep[i], kept)
            else:
                assert not keep[i].any()
        world.t += 1
    # a generator swapped in is used from then on
    rngs[1], twins[1] = np.random.default_rng(99), np.random.default_rng(99)
    lost, _ = world._comm_draws(rngs)
    np.testing.assert_array_equal(lost[1], twins[1].random((n, n)) < 0.3)
