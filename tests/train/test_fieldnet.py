"""FieldNet: its planned distance fields against the core BFS, what it reads per action, and
that it runs (eager and scripted) on any grid and fleet size."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
import torch

from uavfleet.core import build_observations
from uavfleet.core.planning import distance_field
from uavfleet.train.config import ConfigError, from_dict
from uavfleet.train.fieldnet import ACTION_FEATURES, FieldNet, wavefront
from uavfleet.train.fields import bfs_fields
from uavfleet.train.networks import count_parameters, make_actor, make_critic

# WAIT, UP, DOWN, LEFT, RIGHT; per-action numbers are [gain to unexplored, gain to mine, ...].
UP, DOWN, LEFT, RIGHT = 1, 2, 3, 4


def _rooms(rng: np.random.Generator, h: int, w: int) -> np.ndarray:
    """Random obstacles plus two walls with one door each: paths that must turn."""
    obstacles = rng.random((h, w)) < 0.15
    obstacles[h // 3, :] = True
    obstacles[h // 3, rng.integers(w)] = False
    obstacles[:, w // 2] = True
    obstacles[rng.integers(h), w // 2] = False
    return obstacles


@pytest.mark.parametrize("shape", [(12, 12), (20, 20), (17, 41), (41, 9)])
def test_wavefront_matches_bfs(shape):
    rng = np.random.default_rng(shape[0] * 100 + shape[1])
    h, w = shape
    obstacles = np.stack([_rooms(rng, h, w) for _ in range(3)])
    sources = np.zeros((3, 2, h, w), dtype=bool)
    for b in range(3):
        free = np.argwhere(~obstacles[b])
        for k in range(2):
            for r, c in free[rng.choice(len(free), size=k + 1, replace=False)]:
                sources[b, k, r, c] = True
    free = torch.from_numpy(~obstacles)[:, None]
    got = wavefront(torch.from_numpy(sources), free).numpy()
    want = distance_field(obstacles[:, None], sources).astype(np.float32)
    want[want < 0] = h * w  # unreachable and obstacles
    np.testing.assert_array_equal(got, want)
    # training's compiled BFS: the same fields, so training and flight read the same numbers
    np.testing.assert_array_equal(bfs_fields(torch.from_numpy(sources), free).numpy(), want)


def _obs(obstacles, explored, positions):
    """One observation per UAV of a shared map, ``float32 [N, 7, H, W]``."""
    h = obstacles.shape[0]
    n = len(positions)
    return build_observations(
        obstacles,
        explored[None],
        explored[None].astype(np.int64),
        np.array(positions),
        np.zeros(n, dtype=np.int64),
        np.array([h - 1, 0]),
    )


def _gains(net: FieldNet, obs: np.ndarray) -> np.ndarray:
    """``[N, 5, 2]``: per action, how much closer it gets to unexplored / to its own share."""
    _, numbers = net.inputs(torch.from_numpy(obs))
    return numbers[:, : 5 * ACTION_FEATURES].reshape(len(obs), 5, ACTION_FEATURES)[..., :2].numpy()


def test_per_action_gains_point_to_the_nearest_unexplored_cell():
    net = FieldNet(5)
    obstacles = np.zeros((9, 12), dtype=bool)
    explored = np.ones((9, 12), dtype=bool)
    explored[:, 10:] = False  # unexplored: the two eastern columns
    gains = _gains(net, _obs(obstacles, explored, [(4, 5)]))[0]
    assert gains[RIGHT, 0] == 1 and gains[LEFT, 0] == -1
    assert gains[UP, 0] == 0 and gains[DOWN, 0] == 0
    # A wall east of it with a door to the south: the way round starts south.
    obstacles[:, 6] = True
    obstacles[8, 6] = False
    gains = _gains(net, _obs(obstacles, explored, [(4, 5)]))[0]
    assert gains[DOWN, 0] == 1 and gains[UP, 0] == -1 and gains[RIGHT, 0] == 0


def test_own_share_leaves_the_teammates_region_to_them():
    net = FieldNet(5)
    obstacles = np.zeros((5, 21), dtype=bool)
    explored = np.ones((5, 21), dtype=bool)
    explored[:, :2] = False  # west, next to the teammate
    explored[:, 19:] = False  # east, far from everyone
    gains = _gains(net, _obs(obstacles, explored, [(2, 6), (2, 3)]))
    me, mate = gains
    assert me[LEFT, 0] == 1  # the nearest unexplored cells are west ...
    assert me[RIGHT, 1] == 1 and me[LEFT, 1] == -1  # ... but its own share is east
    assert mate[LEFT, 1] == 1  # the teammate's share is west


def test_the_crop_is_the_area_round_the_uav_and_obstacle_beyond_its_edge():
    net = FieldNet(5)  # an 11x11 window: 5 cells each side
    rng = np.random.default_rng(3)
    obstacles = rng.random((7, 9)) < 0.2
    obstacles[1, 2] = False
    explored = rng.random((7, 9)) < 0.5
    obs = _obs(obstacles, explored, [(1, 2)])
    crop, _ = net.inputs(torch.from_numpy(obs))
    crop = crop[0].numpy()  # [7, 11, 11]; centre (5, 5) is the UAV's cell (1, 2)
    # Window rows 4..10 and columns 3..11 are the area's rows 0..6 and columns 0..8.
    inside = np.zeros((11, 11), dtype=bool)
    inside[4:11, 3:11] = True
    np.testing.assert_array_equal(crop[0][4:11, 3:11], obstacles[:, :8])
    np.testing.assert_array_equal(crop[2][4:11, 3:11], explored[:, :8])
    # Off the area: an obstacle, nothing explored, nothing to fly to.
    assert (crop[0][~inside] == 1).all() and (crop[2][~inside] == 0).all()
    assert (crop[4][~inside] == 0).all() and (crop[5][~inside] == 0).all()


@pytest.mark.parametrize("shape", [(12, 12), (20, 20), (33, 47), (64, 64)])
def test_scripted_matches_eager_on_any_grid_and_fleet(shape):
    rng = np.random.default_rng(1)
    h = shape[0]
    obstacles = rng.random(shape) < 0.1
    free = np.argwhere(~obstacles)
    explored = np.zeros(shape, dtype=bool)
    explored[: h // 2] = True
    torch.manual_seed(0)
    net = FieldNet(5).eval()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)
        scripted = torch.jit.script(net)
    for n in (1, 3, 8):
        positions = [tuple(free[i]) for i in rng.choice(len(free), size=n, replace=False)]
        x = torch.from_numpy(_obs(obstacles, explored, positions))
        out = scripted(x)
        assert out.shape == (n, 5) and torch.isfinite(out).all()
        torch.testing.assert_close(out, net(x))


def test_gradients_reach_the_learned_part_only():
    net = FieldNet(5)
    x = torch.from_numpy(_obs(np.zeros((10, 10), bool), np.eye(10, dtype=bool), [(0, 0)]))
    x.requires_grad_(True)
    net(x).sum().backward()
    assert x.grad is None  # the planning step is constant
    assert all(p.grad is not None for p in net.parameters())


def test_make_actor_and_critic_select_the_field_network():
    actor = make_actor(7, (20, 20), arch="field", hidden=(64,), conv_padding=1, pool_each=False)
    critic = make_critic(7, (20, 20), arch="field", hidden=(64,))
    assert isinstance(actor, FieldNet) and isinstance(critic, FieldNet)
    assert actor(torch.zeros(2, 7, 30, 13)).shape == (2, 5)
    assert critic(torch.zeros(2, 7, 30, 13)).shape == (2, 1)
    # its size does not depend on the grid it is built for
    assert count_parameters(make_actor(7, (64, 64), arch="field", hidden=(64,))) == (
        count_parameters(actor)
    )
    with pytest.raises(ValueError, match="arch 'mlp'"):
        make_actor(7, (20, 20), arch="mlp")


def test_config_arch_key():
    base = {"env": ["random:8x8:0.1:2"], "num_envs": 2, "num_steps": 8, "minibatch_size": 16}
    assert from_dict(base).arch == "conv"
    assert from_dict({**base, "arch": "field"}).arch == "field"
    with pytest.raises(ConfigError, match="arch = 'mlp'"):
        from_dict({**base, "arch": "mlp"})
    with pytest.raises(ConfigError, match="mappo"):
        from_dict({**base, "arch": "field", "mode": "mappo", "shared_trunk": False})


def _batch(rng: np.random.Generator, shape: tuple[int, int], rows: int) -> torch.Tensor:
    obstacles = _rooms(rng, *shape)
    free = np.argwhere(~obstacles)
    explored = rng.random(shape) < 0.4
    xs = []
    for _ in range(rows // 3):
        picks = rng.choice(len(free), size=3, replace=False)
        xs.append(_obs(obstacles, explored, [tuple(free[i]) for i in picks]))
    return torch.from_numpy(np.concatenate(xs))


def test_a_batch_planned_in_slices_or_ahead_gives_the_same_logits():
    # Training plans its batch once per update with the compiled BFS; the module (what flight
    # runs) plans in slices of PLAN_CHUNK rows with the torch wavefront, or one row at a time.
    # The planning is the same function of the observation, bit for bit; the learned layers
    # round differently only with the batch's size.
    torch.manual_seed(0)
    net = FieldNet(5).eval()
    x = _batch(np.random.default_rng(3), (17, 23), 3 * 50)  # 150 rows: three slices
    with torch.no_grad():
        whole = net(x)
        planned = net.plan_flat(x)
        assert torch.equal(net.forward_planned(planned), whole)
        crop, numbers = net.inputs(x)
        assert torch.equal(torch.cat([crop.flatten(1), numbers], dim=1), planned)
        net.plan_chunk = 1000
        assert torch.equal(torch.cat([t.flatten(1) for t in net.inputs(x)], dim=1), planned)
        rows = torch.cat([net.plan_flat(x[i : i + 1]) for i in range(150)])
        assert torch.equal(rows, planned)
        torch.testing.assert_close(torch.cat([net(x[i : i + 1]) for i in range(150)]), whole)


def test_the_trainer_reads_planned_rows_as_it_reads_observations():
    from uavfleet.train.agents import MultiAgentNets

    cfg = from_dict(
        {"env": ["random:12x12:0.1:3"], "arch": "field", "hidden": [32], "shared_trunk": True}
    )
    nets = MultiAgentNets(cfg, (7, 12, 12), None)
    assert nets.plannable
    obs = _batch(np.random.default_rng(4), (12, 12), 3 * 10).reshape(10, 3, 7, 12, 12)
    with torch.no_grad():
        logits, values = nets.evaluate(obs, None)
        planned_logits, planned_values = nets.evaluate(nets.plan(obs), None, planned=True)
    assert torch.equal(planned_logits, logits) and torch.equal(planned_values, values)
    conv = MultiAgentNets(from_dict({"env": ["random:12x12:0.1:3"]}), (7, 12, 12), None)
    assert not conv.plannable


def test_the_update_reads_the_rows_its_rollout_planned():
    # A rollout plans each observation once (actor and critic read the same rows) and keeps
    # the rows for the update: they are the rows planning the stored observations gives.
    from uavfleet.train.buffer import float_obs
    from uavfleet.train.config import build_config
    from uavfleet.train.ppo import Trainer

    cfg = build_config(
        "fast",
        None,
        [
            'env=["random:12x12:0.1:3"]',
            "env_weights=[1.0]",
            "num_envs=4",
            "num_steps=8",
            "minibatch_size=48",
            'arch="field"',
            "hidden=[32]",
            "shared_trunk=false",
        ],
    )
    trainer = Trainer(cfg)
    trainer.reset_env()
    trainer.collect()
    buf = trainer.buffer
    assert buf.planned is not None and buf.planned.shape[-1] == trainer.nets.plan_size
    with torch.no_grad():
        again = trainer.nets.plan(float_obs(buf.obs.reshape(-1, *buf.obs.shape[2:])))
    assert torch.equal(buf.planned.reshape(again.shape), again)
    assert torch.isfinite(torch.tensor(list(trainer.learn(0.0).values()))).all()
