"""``uavfleet train --engine ray``: rollouts on Ray actors, the learner and its export ours."""

from __future__ import annotations

import json

import numpy as np
import pytest

from uavfleet.cli import main
from uavfleet.onboard.runtime import PolicyRuntime
from uavfleet.train.config import ConfigError, from_dict
from uavfleet.train.envs import ConcatVectorEnv
from uavfleet.train.metrics import read_metrics
from uavfleet.train.ray_rollout import WORKER_SEED_STRIDE, worker_configs

from .conftest import TINY
from .test_train import _cli_args

pytestmark = [pytest.mark.slow, pytest.mark.ray]


def test_workers_share_the_envs_each_with_its_own_seed():
    cfg = from_dict({**TINY, "num_envs": 7, "seed": 3})
    shares = worker_configs(cfg, 3)
    assert [c["num_envs"] for c in shares] == [3, 2, 2]
    assert [c["seed"] for c in shares] == [3 + WORKER_SEED_STRIDE * i for i in range(3)]
    with pytest.raises(ConfigError, match="cannot be shared by 8"):
        worker_configs(cfg, 8)


def test_a_ray_trained_policy_is_exported_and_loads_in_the_runtime(
    ray_local, tmp_path, monkeypatch
):
    def learner_must_not_step(self, actions):
        raise AssertionError("the learner stepped its own environments")

    # the actors are other processes: only the learner's env is patched
    monkeypatch.setattr(ConcatVectorEnv, "step", learner_must_not_step)
    out = tmp_path / "run"
    argv = _cli_args(out, "--total-steps", str(8 * 16 * 2), "--seed", "5", "--engine", "ray")
    assert main(argv) == 0
    rows = read_metrics(out / "metrics.csv")
    assert [r["update"] for r in rows] == [1, 2]
    assert rows[-1]["global_step"] == 8 * 16 * 2
    assert all(np.isfinite(r["losses/value_loss"]) for r in rows)
    card = json.loads((out / "policy" / "card.json").read_text())
    assert "--engine ray --rollout-workers 2" in card["command"]
    assert card["train_steps"] == 8 * 16 * 2
    runtime = PolicyRuntime.load(out / "policy", num_threads=None)
    obs = np.random.default_rng(2).random((2, 7, 6, 6)).astype(np.float32)
    logits = runtime.logits(obs)
    assert logits.shape == (2, 5) and np.isfinite(logits).all()


def test_bad_engine_options_are_one_line(tmp_path, capsys):
    assert main(_cli_args(tmp_path / "a", "--ray-address", "auto")) == 2
    assert "--ray-address needs --engine ray" in capsys.readouterr().err
    argv = _cli_args(tmp_path / "b", "--engine", "ray", "--rollout-workers", "9")
    assert main(argv) == 2  # 8 envs cannot be shared by 9 actors
    assert "cannot be shared by 9 rollout workers" in capsys.readouterr().err
    assert not (tmp_path / "b").exists()
