"""``uavfleet train --engine ray``: rollouts on Ray actors, the learner and its export ours."""

from __future__ import annotations

import pytest

from uavfleet.cli import main
from uavfleet.train.config import ConfigError, from_dict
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


# A Ray-trained run, its metrics, card and export: tests/e2e/test_ray_policy_flies.py, which
# then flies it (one training run for both).


def test_bad_engine_options_are_one_line(tmp_path, capsys):
    assert main(_cli_args(tmp_path / "a", "--ray-address", "auto")) == 2
    assert "--ray-address needs --engine ray" in capsys.readouterr().err
    argv = _cli_args(tmp_path / "b", "--engine", "ray", "--rollout-workers", "9")
    assert main(argv) == 2  # 8 envs cannot be shared by 9 actors
    assert "cannot be shared by 9 rollout workers" in capsys.readouterr().err
    assert not (tmp_path / "b").exists()
