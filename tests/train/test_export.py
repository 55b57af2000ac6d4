"""Export: eager vs TorchScript parity on random observations, and the card's contents."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch

from uavfleet.core import ACTION_NAMES, OBS_CHANNELS, OBS_SPEC_VERSION
from uavfleet.onboard.runtime import PolicyRuntime, sha256_file
from uavfleet.train.agents import MultiAgentNets
from uavfleet.train.config import from_dict
from uavfleet.train.export import export_policy, policy_module, update_card
from uavfleet.train.networks import count_parameters, make_actor


def _random_obs(rng: np.random.Generator, n: int, h: int, w: int) -> np.ndarray:
    obs = (rng.random((n, 7, h, w)) < 0.3).astype(np.float32)
    obs[:, 5] = rng.integers(0, 5, (n, h, w)) / 4.0
    return obs


def _nets(mode: str, grid=(10, 12)) -> tuple[MultiAgentNets, object]:
    cfg = from_dict(
        {
            "env": [f"random:{grid[0]}x{grid[1]}:0.1:3"],
            "mode": mode,
            "num_envs": 4,
            "num_steps": 8,
            "minibatch_size": 32,
            "conv_padding": 1,
            "hidden": [64, 64],
        }
    )
    torch.manual_seed(3)
    nets = MultiAgentNets(cfg, (7, *grid), (10, *grid) if mode == "mappo" else None)
    # move the weights away from the near-zero initial logits so a mismatch would show
    with torch.no_grad():
        for p in nets.parameters():
            p.add_(0.05 * torch.randn_like(p))
    return nets, cfg


@pytest.mark.parametrize("mode", ["shared", "ippo", "mappo"])
def test_scripted_file_matches_the_eager_actor(tmp_path, mode):
    nets, cfg = _nets(mode)
    out = export_policy(
        nets, cfg, tmp_path / "p", grid_shape=(10, 12), train_steps=5, wall_time_s=1.0, command="x"
    )
    rng = np.random.default_rng(0)
    obs = _random_obs(rng, 5, 10, 12)
    eager = policy_module(nets)
    with torch.no_grad():
        want = eager(torch.from_numpy(obs)).numpy()
        # the training-side view: row i of an env goes to actor i (ippo) or the shared actor
        train_view = nets.logits(torch.from_numpy(obs[:3]).unsqueeze(0))[0].numpy()
    runtime = PolicyRuntime.load(out, num_threads=None)
    got = runtime.logits(obs)
    np.testing.assert_allclose(got, want, rtol=1e-5, atol=1e-5)
    np.testing.assert_allclose(got[:3], train_view, rtol=1e-4, atol=1e-5)
    assert np.abs(want).max() > 1e-3


def test_card_records_what_the_runtime_checks(tmp_path):
    nets, cfg = _nets("shared")
    out = export_policy(
        nets,
        cfg,
        tmp_path / "pol",
        grid_shape=(10, 12),
        train_steps=1234,
        wall_time_s=56.7,
        command="uavfleet train --preset fast",
        evaluation={"suite": "s", "coverage_mean": 0.5},
    )
    card = json.loads((out / "card.json").read_text())
    assert card["format"] == "torchscript"
    assert card["sha256"] == sha256_file(out / "policy.pt")
    assert card["obs_spec_version"] == OBS_SPEC_VERSION
    assert tuple(card["channels"]) == OBS_CHANNELS
    assert tuple(card["actions"]) == ACTION_NAMES
    assert card["grid_shape"] == [10, 12]
    assert card["algorithm"] == "ppo-parameter-sharing"
    assert card["config"]["mode"] == "shared" and card["config"]["hidden"] == [64, 64]
    assert card["train_steps"] == 1234 and card["wall_time_s"] == 56.7
    assert card["torch_version"] == torch.__version__
    assert card["command"] == "uavfleet train --preset fast"
    assert card["evaluation"]["coverage_mean"] == 0.5
    assert card["parameters"] == count_parameters(nets.actors)
    update_card(out, evaluation={"coverage_mean": 0.9})
    assert PolicyRuntime.load(out, num_threads=None).card.evaluation == {"coverage_mean": 0.9}


def test_paper_network_size_at_20x20():
    # two 3x3 convs of 16 filters, 2x2 pooling, FC 256-256, 5 logits
    assert 100_000 <= count_parameters(make_actor(7, (20, 20))) <= 110_000
    assert count_parameters(make_actor(7, (20, 20), pool_each=False)) > 300_000


def test_moving_average_weights_points_by_episodes():
    from uavfleet.train.plots import moving_average

    values = np.array([0.0, np.nan, 1.0, 0.5])
    episodes = np.array([3.0, 0.0, 1.0, 0.0])
    avg = moving_average(values, 3, episodes)
    assert avg[0] == 0.0 and avg[1] == 0.0
    assert avg[2] == pytest.approx(0.25)  # (3 * 0 + 1 * 1) / 4
    assert avg[3] == pytest.approx(1.0)  # window [nan, 1.0, 0.5 with no episodes]
    assert moving_average(values, 2)[3] == pytest.approx(0.75)
