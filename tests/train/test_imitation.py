"""DAgger before PPO: returns, the student learning the teacher, the run's files and resume."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch

from uavfleet.cli import main
from uavfleet.core import OBS_FIXED_POINT
from uavfleet.train.config import ConfigError, from_dict
from uavfleet.train.imitation import DaggerCollector, discounted_returns, fit
from uavfleet.train.networks import masked_logits
from uavfleet.train.pipeline import (
    IMITATION_CHECKPOINT,
    TrainError,
    load_checkpoint_file,
    run,
    train,
)
from uavfleet.train.ppo import Trainer

from .conftest import TINY

IMITATE = {
    **TINY,
    "imitate_teacher": "greedy-noholes",
    "imitate_rounds": 2,
    "imitate_steps": 8 * 40,
    "imitate_epochs": 2,
}


def test_discounted_returns_stop_at_episode_ends():
    rewards = np.array([[[1.0]], [[2.0]], [[4.0]], [[8.0]]], dtype=np.float32)  # T=4, B=1, N=1
    dones = np.array([[False], [True], [False], [False]])
    got = discounted_returns(rewards, dones, 0.5)[:, 0, 0]
    # step 1 ends its episode: step 0 sees 1 + 0.5 * 2, step 1 only 2; the cut-off tail is
    # bootstrapped with 0
    np.testing.assert_allclose(got, [2.0, 2.0, 8.0, 8.0])


def _agreement(trainer: Trainer, data) -> float:
    with torch.no_grad():
        obs = torch.from_numpy(data.obs).float() / OBS_FIXED_POINT
        logits = trainer.nets.logits(obs.unsqueeze(1)).squeeze(1)
        logits = masked_logits(logits, torch.from_numpy(data.masks))
    return float((logits.argmax(-1).numpy() == data.actions).mean())


def test_the_student_learns_the_teachers_choices():
    cfg = from_dict({**IMITATE, "conv_channels": [16, 16], "hidden": [64], "learning_rate": 3e-3})
    trainer = Trainer(cfg)
    collector = DaggerCollector(trainer.env, trainer.nets, "greedy-noholes", cfg, trainer.gen)
    train_set = collector.collect(8 * 150, student_flies=False)
    held_out = collector.collect(8 * 40, student_flies=False)
    assert len(train_set) > 1000
    # only exploring UAVs are labelled, observations are exact multiples of 1/12
    assert train_set.obs.dtype == np.uint8 and train_set.obs.max() == OBS_FIXED_POINT
    before = _agreement(trainer, held_out)
    stats = fit(
        trainer.nets, trainer.optimizer, train_set, cfg, trainer.rng, epochs=12, vf_coef=0.5
    )
    after = _agreement(trainer, held_out)
    assert after > before + 0.2 and after > 0.6, (before, after)
    assert stats["imitation/accuracy"] > 0.6
    # the student can fly the next round, and its samples are still the teacher's labels
    flown = collector.collect(8 * 20, student_flies=True)
    assert flown.env_steps == 8 * 20 and len(flown) > 0


def test_imitation_alone_writes_its_files_exports_and_resumes_without_redoing(tmp_path, capsys):
    out = tmp_path / "run"
    code = main(
        [
            "train",
            "--env",
            "random:6x6:0.0:2:steps=20",
            "--out",
            str(out),
            "--total-steps",
            "0",
            "--no-progress",
            *(f"--set={k}={json.dumps(v)}" for k, v in IMITATE.items() if k != "env"),
        ]
    )
    assert code == 0
    assert "imitated greedy-noholes in 2 rounds, 640 env steps" in capsys.readouterr().out
    assert (out / "imitation.png").stat().st_size > 10_000
    rows = (out / "imitation.csv").read_text().splitlines()
    assert len(rows) == 1 + IMITATE["imitate_rounds"]
    assert rows[0].startswith("round,env_steps,samples,student_flies")
    card = json.loads((out / "policy" / "card.json").read_text())
    assert card["algorithm"] == "dagger(greedy-noholes)"
    assert card["config"]["imitate_teacher"] == "greedy-noholes"
    state = load_checkpoint_file(out / IMITATION_CHECKPOINT)
    assert state["imitated"] and state["update"] == 0
    assert state["global_step"] == 2 * 320

    # imitation then PPO in one run; a resumed run does not fly the rounds again
    cfg = from_dict({**IMITATE, "total_steps": 8 * 16 * 2})
    result = train(cfg, tmp_path / "both", export=False)
    assert result.updates == 2
    assert result.global_step == 2 * 320 + 2 * 8 * 16
    assert (tmp_path / "both" / IMITATION_CHECKPOINT).exists()
    longer = cfg.replace(total_steps=8 * 16 * 3)
    resumed = train(longer, tmp_path / "both", resume=True, export=False)
    assert resumed.updates == 3
    assert resumed.global_step == 2 * 320 + 3 * 8 * 16


def test_imitation_settings_are_checked():
    with pytest.raises(ConfigError, match="imitate_teacher"):
        from_dict({**IMITATE, "imitate_teacher": "oracle"})
    with pytest.raises(ConfigError, match="total_steps"):
        from_dict({**TINY, "total_steps": 0})
    with pytest.raises(ConfigError, match="imitate_rounds"):
        from_dict({**IMITATE, "imitate_rounds": 0})
    assert from_dict({**IMITATE, "total_steps": 0}).num_updates == 0


def test_a_run_can_start_from_an_imitation_checkpoint(tmp_path):
    imitation = from_dict({**IMITATE, "total_steps": 0})
    train(imitation, tmp_path / "bc", command="uavfleet train ... bc")
    source = tmp_path / "bc" / IMITATION_CHECKPOINT
    fine = from_dict({**TINY, "total_steps": 8 * 16, "init_from": str(source)})
    trainer = Trainer(fine, command="uavfleet train ... ppo")
    start = load_checkpoint_file(source)["nets"]
    for name, value in trainer.nets.state_dict().items():
        torch.testing.assert_close(value, start[name])
    result = run(trainer, tmp_path / "ppo")
    card = json.loads((result.policy_dir / "card.json").read_text())
    assert card["train_steps"] == 2 * 320 + 8 * 16  # the imitation's steps count too
    assert card["command"].startswith("uavfleet train ... bc") and "ppo" in card["command"]
    assert card["config"]["init_from"] == str(source)
    with pytest.raises(TrainError, match="do not fit"):
        Trainer(fine.replace(hidden=[48]))


def test_critic_warmup_leaves_the_inherited_actor_alone(tmp_path):
    train(from_dict({**IMITATE, "total_steps": 0, "shared_trunk": True}), tmp_path / "bc")
    source = str(tmp_path / "bc" / IMITATION_CHECKPOINT)
    cfg = from_dict({**TINY, "shared_trunk": True, "init_from": source, "total_steps": 8 * 16 * 3})
    trainer = Trainer(cfg.replace(critic_warmup_updates=2))
    before = {k: v.clone() for k, v in trainer.nets.actors.state_dict().items()}
    heads = {k: v.clone() for k, v in trainer.nets.value_heads.state_dict().items()}
    trainer.reset_env()
    for update in range(3):
        trainer.collect()
        trainer.learn(0.0)
        trainer.update += 1
        actor_same = all(
            torch.equal(v, before[k]) for k, v in trainer.nets.actors.state_dict().items()
        )
        assert actor_same == (update < 2), update  # untouched while warming up, then trained
    assert any(
        not torch.equal(v, heads[k]) for k, v in trainer.nets.value_heads.state_dict().items()
    )


def test_a_critic_of_its_own_starts_from_the_imitated_actor(tmp_path):
    # An imitation with a shared trunk (actor and value head) fine-tuned with a critic network
    # of its own: the actor loads as it was, the critic starts from the actor's layers (all but
    # the output), so its features already read the task.
    train(from_dict({**IMITATE, "total_steps": 0, "shared_trunk": True}), tmp_path / "bc")
    source = str(tmp_path / "bc" / IMITATION_CHECKPOINT)
    trainer = Trainer(from_dict({**TINY, "shared_trunk": False, "init_from": source}))
    start = load_checkpoint_file(source)["nets"]
    for name, value in trainer.nets.actors.state_dict().items():
        torch.testing.assert_close(value, start[f"actors.{name}"])
    actor = trainer.nets.actors[0].state_dict()
    critic = trainer.nets.critics[0].state_dict()
    same = [k for k in critic if critic[k].shape == actor[k].shape]
    assert len(same) == len(critic) - 2  # all but the output layer's weight and bias
    assert all(torch.equal(critic[k], actor[k]) for k in same)
    with pytest.raises(TrainError, match="do not fit"):  # other actors still do not load
        Trainer(from_dict({**TINY, "shared_trunk": False, "init_from": source, "hidden": [48]}))


@pytest.mark.parametrize(
    "changes", [{"mode": "ippo"}, {"mode": "mappo"}, {"mode": "mappo", "share_actor": False}]
)
def test_imitation_trains_every_actor_layout(tmp_path, changes):
    cfg = from_dict({**IMITATE, "total_steps": 0, **changes})
    trainer = Trainer(cfg)
    before = [p.clone() for p in trainer.nets.actors.parameters()]
    result = run(trainer, tmp_path)
    after = list(trainer.nets.actors.parameters())
    assert all(not torch.equal(a, b) for a, b in zip(before, after, strict=True))
    card = json.loads((result.policy_dir / "card.json").read_text())
    assert card["algorithm"] == "dagger(greedy-noholes)"
    rows = (tmp_path / "imitation.csv").read_text().splitlines()
    assert len(rows) == 3


def test_imitation_reports_progress_within_each_round():
    from uavfleet.train.imitation import imitate

    cfg = from_dict({**IMITATE, "total_steps": 0})
    trainer = Trainer(cfg)
    events: list[dict] = []
    rows = imitate(
        trainer.env, trainer.nets, trainer.optimizer, cfg,
        rng=trainer.rng, gen=trainer.gen, on_event=events.append,
    )  # fmt: skip
    kinds = [e["event"] for e in events]
    assert kinds.count("round") == 2 and kinds[-1] == "round"
    for rnd in (0, 1):
        flying = [e for e in events if e["event"] == "collect" and e["round"] == rnd]
        fitting = [e for e in events if e["event"] == "fit" and e["round"] == rnd]
        assert [e["done"] for e in flying] == sorted(e["done"] for e in flying)
        assert flying[-1]["done"] == flying[-1]["total"] == 40  # 320 env-steps / 8 envs
        assert fitting and fitting[-1]["done"] == fitting[-1]["total"]
    assert [r["round"] for r in rows] == [0, 1]
