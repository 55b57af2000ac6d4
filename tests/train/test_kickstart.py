"""Fine-tuning levers: the teacher labelling PPO's rollouts (kickstarting) and a lower actor lr."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from uavfleet.baselines import make_baseline
from uavfleet.core import decode_fixed
from uavfleet.train.config import ConfigError, from_dict
from uavfleet.train.ppo import Trainer
from uavfleet.train.teacher import NO_LABEL, Teacher, exploring

from .conftest import TINY

KICK = {**TINY, "kickstart_teacher": "greedy-noholes", "kickstart_coef": 1.0}


def test_the_teacher_labels_exploring_uavs_as_its_own_planner_would():
    trainer = Trainer(from_dict(KICK))
    trainer.reset_env()
    trainer.collect()
    labels = trainer.buffer.labels
    assert labels is not None and labels.shape == trainer.buffer.actions.shape
    obs = decode_fixed(trainer.buffer.obs.numpy())
    explores = exploring(obs)
    assert explores.any() and (~explores).any()  # 16 steps of 20-step episodes reach both
    assert ((labels.numpy() == NO_LABEL) == ~explores).all()
    # Step 0 of every env is an episode's first step: a fresh planner agrees with the labels.
    masks = trainer.buffer.masks.numpy()
    for b in range(trainer.env.num_envs):
        planner = make_baseline("greedy-noholes")
        planner.reset(trainer.env.scenarios[b], 0)
        want = planner.act(obs[0, b], masks[0, b])
        got = labels[0, b].numpy()
        assert (got[explores[0, b]] == want[explores[0, b]]).all()


def _teacher_agreement(trainer: Trainer) -> float:
    """Share of labelled samples of the trainer's last rollout where its argmax is the label."""
    buf = trainer.buffer
    assert buf.labels is not None
    with torch.no_grad():
        logits = trainer.nets.logits(buf.obs.float().flatten(0, 1) / 12.0)
    logits = logits.masked_fill(~buf.masks.flatten(0, 1), -1e9)
    labels = buf.labels.flatten(0, 1)
    keep = labels != NO_LABEL
    return float((logits.argmax(-1)[keep] == labels[keep]).float().mean())


def _fine_tune(coef: float) -> tuple[float, list[dict[str, float]]]:
    cfg = from_dict(
        {**KICK, "kickstart_coef": coef, "kickstart_until": 1.0, "total_steps": 8 * 16 * 24,
         "learning_rate": 3e-3, "update_epochs": 4, "conv_channels": [16, 16], "hidden": [64]}
    )  # fmt: skip
    trainer = Trainer(cfg)
    trainer.reset_env()
    rows = list(trainer.updates())
    return _teacher_agreement(trainer), rows


@pytest.mark.slow
def test_the_kickstart_term_pulls_the_student_towards_the_teacher():
    torch.set_num_threads(1)
    plain, plain_rows = _fine_tune(0.0)
    kicked, rows = _fine_tune(4.0)
    # The term decays linearly over the run, and is only logged (weight 0) without a coef.
    assert rows[0]["charts/kickstart_coef"] == 4.0 > rows[-1]["charts/kickstart_coef"] > 0.0
    assert all(r["charts/kickstart_coef"] == 0.0 for r in plain_rows)
    # Untrained, the student agrees with the teacher about as often as chance among the legal
    # moves; PPO alone does not teach it the teacher's choices, the term does (0.34 and 0.62
    # on this seed when written).
    assert kicked > plain + 0.15, (plain, kicked)
    first, last = (np.mean([r["losses/kickstart"] for r in part]) for part in (rows[:4], rows[-4:]))
    assert last < first - 0.1, (first, last)


def test_the_actor_learns_at_its_own_rate():
    torch.set_num_threads(1)

    def moved(scale: float) -> tuple[float, float]:
        cfg = from_dict(
            {**TINY, "shared_trunk": True, "actor_lr_scale": scale, "total_steps": 8 * 16}
        )
        trainer = Trainer(cfg)
        before = {k: v.clone() for k, v in trainer.nets.state_dict().items()}
        trainer.reset_env()
        list(trainer.updates())
        after = trainer.nets.state_dict()
        delta = {k: float((after[k] - before[k]).abs().sum()) for k in before}
        actor = sum(v for k, v in delta.items() if k.startswith("actors."))
        critic = sum(v for k, v in delta.items() if k.startswith("value_heads."))
        return actor, critic

    full_actor, full_critic = moved(1.0)
    slow_actor, slow_critic = moved(0.01)
    assert slow_actor < 0.05 * full_actor
    assert slow_critic > 0.2 * full_critic


@pytest.mark.parametrize(
    ("key", "value"),
    [("kickstart_teacher", "oracle"), ("actor_lr_scale", 0.0), ("kickstart_until", 0.0),
     ("kickstart_coef", -1.0)],
)  # fmt: skip
def test_bad_fine_tuning_settings_are_refused(key, value):
    with pytest.raises(ConfigError, match=key):
        from_dict({**TINY, key: value})


def test_a_teacher_restarts_the_planners_of_finished_episodes():
    trainer = Trainer(from_dict(KICK))
    trainer.reset_env()
    teacher = Teacher("greedy-noholes", trainer.env.num_envs)
    teacher.start(trainer.env.scenarios)
    first = [p._rng.bit_generator.state["state"]["state"] for p in teacher.planners]
    done = np.zeros(trainer.env.num_envs, dtype=bool)
    done[[1, 3]] = True
    teacher.episodes_ended(done, trainer.env.scenarios)
    now = [p._rng.bit_generator.state["state"]["state"] for p in teacher.planners]
    assert [a != b for a, b in zip(first, now, strict=True)] == list(done)
