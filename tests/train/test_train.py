"""Tiny training runs on the real batched simulator: learning signal, modes, CLI, resume."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
import torch

from uavfleet.cli import main
from uavfleet.onboard.runtime import PolicyRuntime
from uavfleet.train.checkpoint import load_checkpoint_file
from uavfleet.train.config import ConfigError, from_dict
from uavfleet.train.metrics import read_metrics
from uavfleet.train.pipeline import TrainError, run, train
from uavfleet.train.ppo import Trainer
from uavfleet.train.teacher import exploring

from .conftest import TINY


def _finite(row: dict, *keys: str) -> bool:
    return all(math.isfinite(row[k]) for k in keys)


@pytest.mark.slow
def test_a_few_updates_raise_coverage_on_a_tiny_map(tmp_path):
    cfg = from_dict(
        {
            **TINY,
            "total_steps": 8 * 16 * 40,
            "checkpoint_every": 1000,
            "learning_rate": 2e-3,
            "update_epochs": 4,
        }
    )
    result = train(cfg, tmp_path, export=False)
    rows = read_metrics(tmp_path / "metrics.csv")
    assert len(rows) == 40 == result.updates
    cov = [r["coverage/mean"] for r in rows if not math.isnan(r["coverage/mean"])]
    ret = [r["charts/episodic_return"] for r in rows if not math.isnan(r["coverage/mean"])]
    early, late = np.mean(cov[:8]), np.mean(cov[-8:])
    assert late > early + 0.05, (early, late)
    assert np.mean(ret[-8:]) > np.mean(ret[:8])
    assert rows[-1]["losses/explained_variance"] > rows[0]["losses/explained_variance"]


@pytest.mark.parametrize(
    "changes",
    [
        {"mode": "shared"},
        {"mode": "ippo"},
        {"mode": "ippo", "share_experience": True},
        {"mode": "ippo", "share_experience": True, "shared_trunk": True},
        {"mode": "shared", "shared_trunk": True},
        {"mode": "mappo"},
        {"mode": "mappo", "share_actor": False},
    ],
    ids=[
        "shared",
        "ippo",
        "ippo-share-exp",
        "ippo-share-exp-trunk",
        "shared-trunk",
        "mappo",
        "mappo-agent-actors",
    ],
)
def test_each_mode_trains_and_exports(tmp_path, tiny_config, changes):
    cfg = tiny_config.replace(total_steps=8 * 16 * 2, **changes)
    result = train(cfg, tmp_path, command="test")
    rows = read_metrics(tmp_path / "metrics.csv")
    assert len(rows) == 2
    assert _finite(rows[-1], "losses/value_loss", "losses/policy_loss", "losses/entropy")
    assert rows[-1]["losses/entropy"] > 0
    runtime = PolicyRuntime.load(result.policy_dir, expect_grid=(6, 6), num_threads=None)
    obs = np.zeros((2, 7, 6, 6), dtype=np.float32)
    assert runtime.act(obs, np.ones((2, 5), dtype=bool)).shape == (2,)
    n_actors = 2 if changes["mode"] == "ippo" or changes.get("share_actor") is False else 1
    trainer_actors = Trainer(cfg).nets.actors
    assert len(trainer_actors) == n_actors


def test_resume_continues_exactly(tmp_path, tiny_config):
    cfg = tiny_config.replace(total_steps=8 * 16 * 4, checkpoint_every=2)
    straight = train(cfg, tmp_path / "a", export=False)
    first = cfg.replace(total_steps=8 * 16 * 2)
    train(first, tmp_path / "b", export=False)
    resumed = train(cfg, tmp_path / "b", resume=True, export=False)
    assert resumed.updates == straight.updates == 4
    a = read_metrics(tmp_path / "a" / "metrics.csv")
    b = read_metrics(tmp_path / "b" / "metrics.csv")
    assert len(a) == len(b) == 4
    for key in ("losses/value_loss", "losses/policy_loss", "coverage/live", "global_step"):
        assert [r[key] for r in a] == pytest.approx([r[key] for r in b], rel=1e-5), key
    sa = load_checkpoint_file(tmp_path / "a" / "checkpoint.pt")["nets"]
    sb = load_checkpoint_file(tmp_path / "b" / "checkpoint.pt")["nets"]
    for name in sa:
        torch.testing.assert_close(sa[name], sb[name])


def test_resume_survives_an_environment_that_no_longer_fits(tmp_path, tiny_config, caplog):
    # A checkpoint written before a change to the simulator's classes: the env names a class
    # that is gone; the nets, optimizer and counters still resume, on freshly seeded episodes.
    cfg = tiny_config.replace(total_steps=8 * 16 * 3, checkpoint_every=1)
    train(cfg.replace(total_steps=8 * 16 * 2), tmp_path, export=False)
    path = tmp_path / "checkpoint.pt"
    state = load_checkpoint_file(path)
    state["env"] = ("def", 0, ("obj", "sim.world:WorldOfYesterday", {}))
    torch.save(state, path)
    with caplog.at_level("WARNING"):
        resumed = train(cfg, tmp_path, resume=True, export=False)
    assert resumed.updates == 3 and resumed.global_step == 8 * 16 * 3
    assert "fresh episodes" in caplog.text
    assert len(read_metrics(tmp_path / "metrics.csv")) == 3


def _float32_env(cfg):
    import sim
    from uavfleet.train.envs import ConcatVectorEnv, sim_options

    envs = [
        sim.make_vector_env(spec, num_envs=count, **sim_options(cfg))
        for spec, count in zip(cfg.env, cfg.env_counts, strict=True)
    ]
    return ConcatVectorEnv(envs)


def test_the_uint8_rollout_trains_exactly_as_float32_observations_would(tmp_path, tiny_config):
    # The trainer's env observes in the builder's uint8 encoding and its rollout keeps it (a
    # quarter of the memory); decoded per minibatch, every value is the float32 observation.
    cfg = tiny_config.replace(
        total_steps=8 * 16 * 2, imitate_teacher="greedy", imitate_rounds=1, imitate_steps=128
    )
    fixed = Trainer(cfg)
    assert fixed.buffer.obs.dtype == torch.uint8
    run(fixed, tmp_path / "u8", export=False)
    floats = Trainer(cfg, env=_float32_env(cfg))
    assert floats.buffer.obs.dtype == torch.float32
    run(floats, tmp_path / "f32", export=False)
    a = load_checkpoint_file(tmp_path / "u8" / "checkpoint.pt")
    b = load_checkpoint_file(tmp_path / "f32" / "checkpoint.pt")
    for name in a["nets"]:
        torch.testing.assert_close(a["nets"][name], b["nets"][name], rtol=0, atol=0)
    # a checkpoint of a float32 env resumes on a float32 buffer
    resumed = Trainer(cfg.replace(total_steps=8 * 16 * 3))
    assert resumed.buffer.obs.dtype == torch.uint8  # the trainer's own env, until it resumes
    assert run(resumed, tmp_path / "f32", resume=True, export=False).updates == 3
    assert resumed.buffer.obs.dtype == torch.float32


def test_resume_refuses_another_config(tmp_path, tiny_config):
    train(tiny_config.replace(total_steps=8 * 16), tmp_path, export=False)
    with pytest.raises(TrainError, match="learning_rate"):
        train(tiny_config.replace(learning_rate=0.1), tmp_path, resume=True)
    with pytest.raises(TrainError, match="no checkpoint"):
        train(tiny_config, tmp_path / "empty", resume=True)


def _cli_args(out, *extra):
    args = ["train", "--env", TINY["env"][0], "--out", str(out), "--no-progress"]
    for key, value in TINY.items():
        if key != "env":
            value = json.dumps(value) if isinstance(value, list) else value
            args += ["--set", f"{key}={value}"]
    return [*args, *extra]


def test_cli_writes_metrics_curves_checkpoint_and_policy(tmp_path, capsys):
    out = tmp_path / "run"
    assert main(_cli_args(out, "--total-steps", str(8 * 16 * 2), "--seed", "4")) == 0
    for name in ("metrics.csv", "curves.png", "checkpoint.pt", "config.toml"):
        assert (out / name).stat().st_size > 0, name
    assert (out / "curves.png").read_bytes()[:4] == b"\x89PNG"
    card = json.loads((out / "policy" / "card.json").read_text())
    assert card["command"].startswith("uavfleet train --env random:6x6:0.0:2:steps=20 --out")
    assert "--seed 4" in card["command"] and card["config"]["seed"] == 4
    assert card["train_steps"] == 8 * 16 * 2
    rows = read_metrics(out / "metrics.csv")
    assert [r["update"] for r in rows] == [1, 2]
    # a second run into the same folder must be asked for explicitly
    assert main(_cli_args(out)) == 2
    assert "--resume" in capsys.readouterr().err
    # resume to a larger step count continues the same run
    assert (
        main(
            [
                "train",
                "--out",
                str(out),
                "--resume",
                "--total-steps",
                str(8 * 16 * 3),
                "--no-progress",
            ]
        )
        == 0
    )
    assert [r["update"] for r in read_metrics(out / "metrics.csv")] == [1, 2, 3]
    # uavfleet export re-exports the checkpoint: same weights, same logits
    assert main(["export", str(out), "--out", str(tmp_path / "exp"), "--name", "tiny"]) == 0
    exp = PolicyRuntime.load(tmp_path / "exp", num_threads=None)
    fin = PolicyRuntime.load(out / "policy", num_threads=None)
    assert exp.card.name == "tiny" and exp.card.train_steps == 8 * 16 * 3
    obs = np.random.default_rng(1).random((3, 7, 6, 6)).astype(np.float32)
    np.testing.assert_allclose(exp.logits(obs), fin.logits(obs), rtol=1e-6)


def test_cli_reports_bad_options_without_a_traceback(tmp_path, capsys):
    assert main(["train", "--out", str(tmp_path), "--set", "gamma=2", "--no-progress"]) == 2
    assert "gamma = 2" in capsys.readouterr().err
    assert main(["train", "--out", str(tmp_path), "--env", "random:3", "--no-progress"]) == 2
    assert "random:3" in capsys.readouterr().err
    assert main(["export", str(tmp_path / "none"), "--out", str(tmp_path / "p")]) == 2
    assert "no checkpoint" in capsys.readouterr().err


def test_a_team_reward_pays_every_agent_the_teams_mean(tiny_config):
    # The same rollout (same seeds, networks and actions) under both rewards: with
    # team_reward = 1 each agent gets its team's mean reward, at 0.5 half its own plus half that.
    rewards = {}
    for share in (0.0, 0.5, 1.0):
        trainer = Trainer(tiny_config.replace(team_reward=share))
        trainer.reset_env()
        trainer.collect()
        rewards[share] = trainer.buffer.rewards.clone()
    own, team = rewards[0.0], rewards[0.0].mean(dim=-1, keepdim=True)
    assert not torch.equal(own, team.expand_as(own))  # agents' own rewards differ somewhere
    torch.testing.assert_close(rewards[1.0], team.expand_as(own))
    torch.testing.assert_close(rewards[0.5], 0.5 * own + 0.5 * team)
    with pytest.raises(ConfigError, match="team_reward"):
        from_dict({**TINY, "team_reward": 1.5})


def _actors_before_and_after_rewriting(cfg, untrained):
    """The actor's weights after one rollout and update, twice from the same seed: as flown,
    then with the moves ``untrained(trainer)`` picks (``bool [T, B, N]``; it also checks the
    rollout) rewritten before the update."""
    actors = []
    for rewrite in (False, True):
        trainer = Trainer(cfg)
        trainer.reset_env()
        trainer.collect()
        buf = trainer.buffer
        picked = untrained(trainer)
        if rewrite:
            buf.actions[picked] = (buf.actions[picked] + 1) % 5
        trainer.learn(0.0)
        actors.append(torch.cat([p.flatten() for p in trainer.nets.actors.parameters()]))
    return actors


@pytest.mark.parametrize("exploring_only", [False, True])
def test_exploring_only_trains_on_the_moves_that_flew(tiny_config, exploring_only):
    # The simulator flies a returning UAV home, so what the policy said for it changed nothing:
    # with exploring_only, rewriting those samples' actions leaves the update as it was.
    cfg = tiny_config.replace(exploring_only=exploring_only, shared_trunk=False, ent_coef=0.0)

    def returning(trainer):
        buf = trainer.buffer
        flown = trainer._acting(buf.obs)
        back = ~torch.from_numpy(exploring(buf.obs.numpy()))
        assert back.any() and (~back).any()
        assert (flown is None) == (not exploring_only)
        return back

    actors = _actors_before_and_after_rewriting(cfg, returning)
    assert torch.equal(actors[0], actors[1]) == exploring_only


def test_sampling_uavs_draw_while_their_teammates_fly_the_argmax(tiny_config):
    # One UAV of each env draws its move each step; the others fly their argmax, and rewriting
    # those undrawn actions leaves the update as it was: only the drawn moves train the policy.
    from uavfleet.train.buffer import float_obs
    from uavfleet.train.networks import masked_logits

    def undrawn(trainer):
        buf = trainer.buffer
        assert buf.counted is not None and (buf.counted.sum(-1) == 1).all()
        with torch.no_grad():
            logits = trainer.nets.logits(float_obs(buf.obs.reshape(-1, *buf.obs.shape[2:])))
        greedy = masked_logits(logits, buf.masks.reshape(logits.shape)).argmax(-1)
        argmax_flown = ~buf.counted.reshape(greedy.shape)
        assert torch.equal(buf.actions.reshape(greedy.shape)[argmax_flown], greedy[argmax_flown])
        return ~buf.counted

    cfg = tiny_config.replace(sampling_uavs=1, shared_trunk=False, ent_coef=0.0)
    actors = _actors_before_and_after_rewriting(cfg, undrawn)
    assert torch.equal(actors[0], actors[1])
    assert Trainer(tiny_config).buffer.counted is None  # by default every UAV draws
    for bad in (-1, tiny_config.num_agents + 1, True):
        with pytest.raises(ConfigError, match="sampling_uavs"):
            from_dict({**TINY, "sampling_uavs": bad})


def test_claims_fly_the_runtimes_next_cell_claim_and_train_only_moves_flown_as_chosen(
    tiny_config,
):
    # Under claims no two UAVs of an env head for the same cell, and a UAV that gave way to a
    # teammate's claim is not trained on: rewriting those moves leaves the update as it was.
    from uavfleet.core.grid import ACTION_DELTAS
    from uavfleet.train.buffer import float_obs

    def gave_way(trainer):
        buf = trainer.buffer
        assert buf.counted is not None
        obs = float_obs(buf.obs)
        t, b, n = buf.actions.shape
        here = obs[:, :, :, 1].reshape(t, b, n, -1).argmax(-1)
        width = obs.shape[-1]
        delta = torch.as_tensor(ACTION_DELTAS)[buf.actions]
        target = (here // width + delta[..., 0]) * width + here % width + delta[..., 1]
        moving = buf.actions != 0
        for i in range(n):
            for j in range(i):
                assert not (moving[..., i] & (target[..., i] == target[..., j])).any()
        assert (~buf.counted).any(), "no UAV gave way: the map is too roomy for this check"
        return ~buf.counted

    cfg = tiny_config.replace(claims=True, shared_trunk=False, ent_coef=0.0)
    actors = _actors_before_and_after_rewriting(cfg, gave_way)
    assert torch.equal(actors[0], actors[1])


def test_a_policy_temperature_samples_and_trains_the_sharpened_policy(tmp_path, tiny_config):
    # Below 1 the rollout samples softmax(logits / T): its stored log-probabilities are those of
    # the sharpened policy, the card samples at T too, and the exported logits are the network's.
    from uavfleet.train.buffer import float_obs
    from uavfleet.train.networks import masked_logits

    trainer = Trainer(tiny_config.replace(policy_temperature=0.25))
    trainer.reset_env()
    trainer.collect()
    buf = trainer.buffer
    with torch.no_grad():
        logits = trainer.nets.logits(float_obs(buf.obs.reshape(-1, *buf.obs.shape[2:])))
    logp = torch.log_softmax(masked_logits(logits / 0.25, buf.masks.reshape(logits.shape)), -1)
    chosen = logp.gather(-1, buf.actions.reshape(-1, logits.shape[1], 1)).squeeze(-1)
    torch.testing.assert_close(chosen, buf.logprobs.reshape(chosen.shape))
    result = run(trainer, tmp_path)
    card = json.loads((result.policy_dir / "card.json").read_text())
    assert card["temperature"] == 0.25 and card["config"]["policy_temperature"] == 0.25
    with pytest.raises(ConfigError, match="policy_temperature"):
        from_dict({**TINY, "policy_temperature": 0.0})
