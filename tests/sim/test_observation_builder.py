"""The one observation builder (uavfleet.core.observation), checked against a plain per-agent
oracle in the layouts the simulator feeds it: shared map, per-agent maps, UAVs sharing the base."""

import numpy as np
import pytest

from uavfleet.core.fusion import FusionMap, frontier_of
from uavfleet.core.observation import (
    OBS_FIXED_POINT,
    PHASE_VALUES,
    VISIT_NORM,
    Phase,
    build_observations,
    fill_observations,
    observe,
)


def oracle(obstacles, explored, lfusion, positions, phases, base):
    n = len(positions)
    h, w = obstacles.shape
    out = np.zeros((n, 7, h, w), np.float32)
    for k in range(n):
        ex = explored[min(k, len(explored) - 1)]
        lf = lfusion[min(k, len(lfusion) - 1)]
        out[k, 0] = obstacles
        out[k, 1][tuple(positions[k])] = 1
        for j in range(n):
            if j != k:
                out[k, 2][tuple(positions[j])] += 1
        out[k, 3] = ex
        out[k, 4] = frontier_of(ex, obstacles)
        out[k, 5] = np.minimum(lf, VISIT_NORM) / VISIT_NORM
        out[k, 6][tuple(base)] = PHASE_VALUES[phases[k]]
    return out


@pytest.mark.parametrize(
    "maps, b, h, w", [(1, 5, 4, 7), (3, 5, 4, 7), (1, 50, 20, 20), (3, 50, 20, 20)]
)
def test_builder_matches_the_oracle(maps, b, h, w):
    # 50 20x20 maps go past the builder's one-count limit: teammates are added agent by agent
    rng = np.random.default_rng(maps + b)
    n = 3
    obstacles = rng.random((b, h, w)) < 0.2
    explored = rng.random((b, maps, h, w)) < 0.5
    lfusion = rng.integers(0, 7, (b, maps, h, w)).astype(np.int32)
    positions = np.stack([rng.integers(0, h, (b, n)), rng.integers(0, w, (b, n))], axis=-1)
    positions[0] = [[1, 1], [1, 1], [1, 1]]  # all on one cell (the base)
    positions[1, 2] = positions[1, 1]
    phases = rng.integers(0, 3, (b, n))
    base = np.stack([rng.integers(0, h, b), rng.integers(0, w, b)], axis=-1)
    base[0] = [1, 1]
    got = build_observations(obstacles, explored, lfusion, positions, phases, base)
    for e in range(b):
        want = oracle(obstacles[e], explored[e], lfusion[e], positions[e], phases[e], base[e])
        np.testing.assert_array_equal(got[e], want)
    assert got[0, 0, 2, 1, 1] == 2.0  # two teammates on the agent's own cell
    # a reused, pre-filled output buffer gives the same result; so does a non-contiguous one
    buf = np.full_like(got, 7.0)
    np.testing.assert_array_equal(
        build_observations(obstacles, explored, lfusion, positions, phases, base, out=buf), got
    )
    wide = np.full((b, n, 9, h, w), 7.0, np.float32)
    build_observations(obstacles, explored, lfusion, positions, phases, base, out=wide[:, :, :7])
    np.testing.assert_array_equal(wide[:, :, :7], got)


def test_builder_with_two_batch_axes_and_no_batch():
    rng = np.random.default_rng(0)
    h, w = 3, 5
    obstacles = rng.random((2, 3, h, w)) < 0.2
    explored = rng.random((2, 3, 1, h, w)) < 0.5
    lfusion = rng.integers(0, 5, (2, 3, 1, h, w))
    positions = rng.integers(0, 3, (2, 3, 2, 2))
    phases = rng.integers(0, 3, (2, 3, 2))
    base = rng.integers(0, 3, (2, 3, 2))
    got = build_observations(obstacles, explored, lfusion, positions, phases, base)
    assert got.shape == (2, 3, 2, 7, h, w)
    single = build_observations(
        obstacles[1, 2], explored[1, 2], lfusion[1, 2], positions[1, 2], phases[1, 2], base[1, 2]
    )
    np.testing.assert_array_equal(got[1, 2], single)
    np.testing.assert_array_equal(
        single,
        oracle(
            obstacles[1, 2],
            explored[1, 2],
            lfusion[1, 2],
            positions[1, 2],
            phases[1, 2],
            base[1, 2],
        ),
    )


@pytest.mark.parametrize("maps", [1, 3])
def test_uint8_encoding_is_the_float_observation_in_twelfths(maps):
    rng = np.random.default_rng(10 + maps)
    b, n, h, w = 4, 3, 5, 6
    obstacles = rng.random((b, h, w)) < 0.2
    explored = rng.random((b, maps, h, w)) < 0.5
    lfusion = rng.integers(0, 9, (b, maps, h, w)).astype(np.int32)
    positions = np.stack([rng.integers(0, h, (b, n)), rng.integers(0, w, (b, n))], axis=-1)
    positions[0] = [[2, 2], [2, 2], [2, 2]]  # teammate counts above 1 scale too
    phases = rng.integers(0, 3, (b, n))
    base = np.stack([rng.integers(0, h, b), rng.integers(0, w, b)], axis=-1)
    args = (obstacles, explored, lfusion, positions, phases, base)
    floats = build_observations(*args)
    fixed = build_observations(*args, dtype=np.uint8)
    assert fixed.dtype == np.uint8
    np.testing.assert_array_equal(fixed.astype(np.float32) / OBS_FIXED_POINT, floats)
    # the output buffer's dtype decides; a reused buffer is overwritten completely
    buf = np.full(fixed.shape, 255, np.uint8)
    np.testing.assert_array_equal(build_observations(*args, out=buf), fixed)
    with pytest.raises(TypeError, match="float32 or uint8"):
        build_observations(*args, dtype=np.float64)
    many = np.zeros((22, 2), np.int64)  # 22 UAVs sharing one cell would overflow a byte
    with pytest.raises(ValueError, match="up to 21 UAVs"):
        build_observations(
            obstacles[0], explored[0, :1], lfusion[0, :1], many, np.zeros(22, int), base[0],
            dtype=np.uint8,
        )  # fmt: skip


@pytest.mark.parametrize(
    "options",
    [{}, {"comm": "per-agent", "comm_loss": 0.3, "comm_delay": 2}, {"obs_noise": 0.05}],
    ids=["shared", "per-agent", "noise"],
)
def test_vector_env_uint8_observations_match_float32_step_by_step(options):
    import sim

    spec = "random:9x11:0.15:3:steps=60"
    a = sim.make_vector_env(spec, num_envs=5, **options)
    b = sim.make_vector_env(spec, num_envs=5, obs_dtype="uint8", reuse_obs_buffer=True, **options)
    oa, ob = a.reset(seed=4), b.reset(seed=4)
    rng = np.random.default_rng(0)
    for _ in range(130):  # past the 60-step budget: automatic resets included
        np.testing.assert_array_equal(ob.astype(np.float32) / OBS_FIXED_POINT, oa)
        actions = rng.integers(0, 5, (5, 3))
        sa, sb = a.step(actions), b.step(actions)
        np.testing.assert_array_equal(sa.rewards, sb.rewards)
        oa, ob = sa.obs, sb.obs
    with pytest.raises(sim.SimConfigError, match="obs_dtype"):
        sim.make_vector_env(spec, num_envs=1, obs_dtype="float16")
    with pytest.raises(sim.SimConfigError, match="up to 21 UAVs"):
        sim.make_vector_env("random:12x12:0.0:22", num_envs=1, obs_dtype="uint8")


@pytest.mark.parametrize(
    "options",
    [{}, {"comm": "per-agent", "comm_loss": 0.3, "comm_delay": 2}],
    ids=["shared", "per-agent"],
)
def test_simulator_observations_are_what_the_flight_agent_builds(options):
    """The simulator feeds the builder its own flat layout (``fill_observations``); the flight
    agent goes through ``observe`` with a FusionMap. Same state, same observation."""
    import sim

    env = sim.make_env("random:7x9:0.15:3:steps=40", **options)
    obs, _ = env.reset(seed=3)
    world = env.world
    h, w = env.grid_shape
    rng = np.random.default_rng(1)
    for _ in range(60):  # the episode ends at its 40-step budget: restart once
        positions = world.positions_rc()[0]
        for k, agent in enumerate(env.possible_agents):
            copy = k if world.per_agent else 0
            fusion = FusionMap(
                world.explored[0, copy].reshape(h, w), world.visits[0, copy].reshape(-1, h, w)
            )
            phase = Phase(int(world.phase[0, k]))
            base = (int(world.base[0, 0]), int(world.base[0, 1]))
            flight = observe(world.obstacles[0], fusion, positions, k, phase, base)
            np.testing.assert_array_equal(obs[agent], flight)
        actions = rng.integers(0, 5, len(env.agents)).tolist()
        obs, *_ = env.step(dict(zip(env.agents, actions, strict=True)))
        if not env.agents:
            obs, _ = env.reset()


def test_fill_observations_refuses_buffers_and_maps_that_do_not_fit():
    e, n, h, w = 2, 3, 4, 5
    obstacles = np.zeros((e, h * w), bool)
    cells, phases, base = np.zeros((e, n), np.int64), np.zeros((e, n), np.int64), np.zeros(e, int)
    out = np.zeros((e, n, 7, h, w), np.float32)
    two = np.zeros((e, 2, h * w), bool)  # two map copies for three agents
    with pytest.raises(ValueError, match="2 map copies for 3 agents"):
        fill_observations(out, obstacles, two, two.astype(np.int32), cells, phases, base)
    one = np.zeros((e, 1, h * w), bool)
    strided = np.zeros((e, n, 9, h, w), np.float32)[:, :, :7]
    with pytest.raises(ValueError, match="C-contiguous"):
        fill_observations(strided, obstacles, one, one.astype(np.int32), cells, phases, base)
    with pytest.raises(TypeError, match="float32 or uint8"):
        fill_observations(
            out.astype(np.float64), obstacles, one, one.astype(np.int32), cells, phases, base
        )


TERRAIN = {"hidden_obstacles": 1.0, "sense_radius": 1, "lose_uavs": 1, "loss_lease": 3}
LOSSY = {"comm": "per-agent", "comm_loss": 0.3, "comm_delay": 2, "snapshot_every": 7}


@pytest.mark.parametrize(
    "options, dtype",
    [
        ({}, "uint8"),
        (TERRAIN, "float32"),
        ({**TERRAIN, "sense_radius": 2}, "uint8"),
        (LOSSY, "float32"),
        ({**TERRAIN, **LOSSY}, "uint8"),
        ({**TERRAIN, **LOSSY, "snapshot_loss": 0.0, "comm_delay": 0}, "float32"),
    ],
    ids=["shared", "terrain", "radius-2", "lossy", "all", "all-no-delay"],
)
def test_the_worlds_kept_observations_are_the_builders_step_by_step(options, dtype):
    """The world keeps its observations and redoes only what each step changed: after every
    step (automatic resets, losses, sensing, deltas and snapshots included) they are what the
    builder makes of the world's state from scratch."""
    import sim

    venv = sim.make_vector_env("random:9x11:0.2:3:steps=60", num_envs=6, obs_dtype=dtype, **options)
    obs = venv.reset(seed=3)
    world, kind = venv.world, np.dtype(dtype)
    rng = np.random.default_rng(1)
    lapsed = 0
    for step in range(150):  # past the 60-step budget twice
        present = world.present
        full = fill_observations(
            np.empty_like(obs), world.known, world.explored, world.lfusion, world.pos,
            world.phase, world.base_flat, None if present.all() else present,
        )  # fmt: skip
        np.testing.assert_array_equal(obs, full, err_msg=f"step {step}")
        lapsed += int((~present).sum())
        # mostly moves, so that UAVs meet and cells change every step
        obs = venv.step(rng.integers(0, 5, (6, 3))).obs
        if step == 70:  # a buffer of the other dtype: the world starts over in full
            other = np.float32 if kind == np.uint8 else np.uint8
            world.observe(dtype=other)
    if options.get("lose_uavs"):
        assert lapsed > 0  # lost UAVs did vanish from their teammates' view
