"""The compiled reset draws what the numpy definitions draw: the same maps, hidden obstacles and
losses from the same generator stream, leaving the generator in the same state."""

import numba
import numpy as np
import pytest

from sim import loading
from sim.draws import choice_without_replacement
from sim.mapgen import sample_many
from uavfleet.core.faults import LOSS_WINDOW, draw_losses, survivor_lower_bound
from uavfleet.core.scenario import ScenarioError, generate_scenario, parse_spec


def same_state(a, b):
    return a.bit_generator.state == b.bit_generator.state


# (population, size): Floyd's algorithm, all of it, none, and numpy's tail shuffle (> 10000)
@pytest.mark.parametrize(
    "pop,size", [(400, 4), (1, 1), (5, 0), (5, 5), (37, 36), (12000, 300), (12000, 100), (3, 2)]
)
def test_choice_without_replacement_is_numpys(pop, size):
    for seed in range(40):
        want_rng, got_rng = np.random.default_rng(seed), np.random.default_rng(seed)
        want = want_rng.choice(pop, size, replace=False)
        np.testing.assert_array_equal(choice_without_replacement(got_rng, pop, size), want)
        assert same_state(want_rng, got_rng)


SPECS = [
    "random:20x20:0.1:3",
    "random:8x10:0.3:4:starts=base",
    "random:12x9:0.2:2:min=5x4:pad=12x12",
    "random:16x16:0.1:3:min=16x16:pad=20x20",
    "random:20x20:0.0:3:pad=20x20",
    "random:30x30:0.45:5",
    "random:6x5:0.1:2:steps=30:starts=base",
]


@pytest.mark.parametrize("text", SPECS)
def test_compiled_maps_are_the_specs_own(text):
    spec = parse_spec(text)
    for seed in range(30):
        want_rng, got_rng = np.random.default_rng(seed), np.random.default_rng(seed)
        for _ in range(3):  # consecutive episodes from one generator
            want = spec.sample(want_rng, name="x")
            (got,) = sample_many(spec, "x", [got_rng])
            np.testing.assert_array_equal(got.obstacles, want.obstacles)
            assert (got.starts, got.base, got.max_steps, got.area, got.name) == (
                want.starts, want.base, want.max_steps, want.area, want.name,
            )  # fmt: skip
            assert got.declared is None and want.declared is None
        assert same_state(want_rng, got_rng)


def test_a_batch_draws_each_env_from_its_own_generator():
    spec = parse_spec("random:10x10:0.2:3")
    rngs = [np.random.default_rng(s) for s in range(6)]
    typed = numba.typed.List(rngs)
    envs = np.array([4, 1, 5])
    got = sample_many(spec, "x", [rngs[e] for e in envs], typed, envs)
    for e, scn in zip(envs, got, strict=True):
        want = spec.sample(np.random.default_rng(int(e)), name="x")
        np.testing.assert_array_equal(scn.obstacles, want.obstacles)
        assert scn.starts == want.starts


def test_a_map_that_cannot_hold_the_fleet_is_the_cores_error():
    spec = parse_spec("random:2x2:0.9:3")
    with pytest.raises(ScenarioError) as want:
        spec.sample(np.random.default_rng(0))
    with pytest.raises(ScenarioError) as got:
        sample_many(spec, "x", [np.random.default_rng(0)])
    assert str(got.value) == str(want.value)


@pytest.mark.parametrize("share", [0.3, 0.5, 0.999, 1.0, 0.01])
def test_hidden_obstacles_are_with_hiddens(share):
    spec = parse_spec("random:12x10:0.3:3:pad=14x12")
    for seed in range(30):
        scn = spec.sample(np.random.default_rng(100 + seed))
        want_rng, got_rng = np.random.default_rng(seed), np.random.default_rng(seed)
        want = scn.with_hidden(share, want_rng).declared_obstacles.reshape(-1)
        got = scn.obstacles.reshape(-1).copy()
        rows, cols = scn.area
        loading.hide_obstacles(got_rng, got, rows, cols, scn.shape[1], share)
        np.testing.assert_array_equal(got, want)
        assert same_state(want_rng, got_rng)


@pytest.mark.parametrize("lose,lower_bound", [(1, 120), (2, 7), (2, 0), (3, 1000), (0, 50)])
def test_losses_are_draw_losses(lose, lower_bound):
    for seed in range(30):
        want_rng, got_rng = np.random.default_rng(seed), np.random.default_rng(seed)
        want = draw_losses(want_rng, 4, lose, lower_bound)
        got = np.zeros(4, dtype=np.int64)
        loading.draw_losses(got_rng, got, lose, lower_bound, *LOSS_WINDOW)
        np.testing.assert_array_equal(got, want)
        assert same_state(want_rng, got_rng)
        for free in (3, 40, 401):
            assert loading.survivor_lower_bound(free, got) == survivor_lower_bound(free, got)


def test_the_compiled_map_draw_matches_generate_scenario_directly():
    # sample() is generate_scenario plus padding: check the core function itself once
    rng_a, rng_b = np.random.default_rng(7), np.random.default_rng(7)
    want = generate_scenario(rng_a, 9, 11, 0.25, 4, name="random:9x11:0.25:4")
    (got,) = sample_many(parse_spec("random:9x11:0.25:4"), "random:9x11:0.25:4", [rng_b])
    np.testing.assert_array_equal(got.obstacles, want.obstacles)
    assert got.starts == want.starts and got.base == want.base
