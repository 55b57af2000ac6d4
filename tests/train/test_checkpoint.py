"""Checkpoints hold tensors and plain data only: a crafted pickle is refused, never run."""

from __future__ import annotations

import os
import pickle
import shutil

import numpy as np
import pytest
import torch

from uavfleet.cli import main
from uavfleet.train.checkpoint import (
    CHECKPOINT_NAME,
    CheckpointError,
    env_from_plain,
    env_to_plain,
    load_checkpoint_file,
)
from uavfleet.train.envs import make_training_env
from uavfleet.train.pipeline import TrainError, train
from uavfleet.train.ppo import Trainer


class _Touch:
    """Unpickling this creates the folder ``path``: the shape of every code-running pickle."""

    def __init__(self, path):
        self.path = str(path)

    def __reduce__(self):
        return (os.mkdir, (self.path,))


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    from uavfleet.train.config import from_dict

    from .conftest import TINY

    out = tmp_path_factory.mktemp("run")
    train(from_dict({**TINY, "total_steps": 8 * 16 * 2}), out, export=False)
    return out


def _crafted(path, marker):
    torch.save({"version": 2, "config": {}, "nets": _Touch(marker)}, path)
    return path


def test_the_crafted_checkpoint_would_run_code_under_a_plain_torch_load(tmp_path):
    # The payload is real: the unsafe load does create the file (what the old loader did).
    marker = tmp_path / "pwned"
    torch.load(_crafted(tmp_path / CHECKPOINT_NAME, marker), weights_only=False)
    assert marker.exists()


def test_a_crafted_checkpoint_is_refused_and_runs_nothing(tmp_path, tiny_config, capsys):
    marker = tmp_path / "pwned"
    path = _crafted(tmp_path / CHECKPOINT_NAME, marker)
    with pytest.raises(CheckpointError, match=rf"{path} refused: .*nothing in it was run"):
        load_checkpoint_file(path)
    # every entry point: export, init_from, --resume
    out = tmp_path / "policy"
    assert main(["export", str(tmp_path), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "refused" in err and str(path) in err
    assert not out.exists()
    with pytest.raises(TrainError, match=r"init_from.*refused"):
        Trainer(tiny_config.replace(init_from=str(path)))
    with pytest.raises(CheckpointError, match="refused"):
        train(tiny_config, tmp_path, resume=True)
    assert main(["train", "--out", str(tmp_path), "--resume", "--no-progress"]) == 2
    assert "refused" in capsys.readouterr().err
    assert not marker.exists()


def test_unknown_versions_and_non_checkpoints_get_one_line(tmp_path):
    torch.save({"version": 99}, tmp_path / "new.pt")
    with pytest.raises(CheckpointError, match=r"found 99, reads 1, 2"):
        load_checkpoint_file(tmp_path / "new.pt")
    (tmp_path / "text.pt").write_text("hello")
    with pytest.raises(CheckpointError, match="not a uavfleet checkpoint") as info:
        load_checkpoint_file(tmp_path / "text.pt")
    assert "\n" not in str(info.value)


def test_a_version_1_checkpoint_exports_and_resumes_without_unpickling_its_env(
    run_dir, tmp_path, tiny_config, caplog
):
    # Version 1 stored the env as a pickle: its tensors are still used, its pickle never is.
    marker = tmp_path / "pwned"
    old = tmp_path / "old"
    shutil.copytree(run_dir, old)
    state = load_checkpoint_file(old / CHECKPOINT_NAME)
    state.update(version=1, env=pickle.dumps(_Touch(marker)))
    torch.save(state, old / CHECKPOINT_NAME)
    with caplog.at_level("WARNING"):
        resumed = train(tiny_config.replace(total_steps=8 * 16 * 3), old, resume=True, export=False)
    assert resumed.updates == 3
    assert "version 1 checkpoint" in caplog.text and "fresh episodes" in caplog.text
    state.update(version=1, env=pickle.dumps(_Touch(marker)))  # the resume wrote version 2
    torch.save(state, old / CHECKPOINT_NAME)
    assert main(["export", str(old), "--out", str(tmp_path / "policy")]) == 0
    assert not marker.exists()


def test_a_saved_checkpoint_is_plain_data(run_dir):
    state = torch.load(run_dir / CHECKPOINT_NAME, weights_only=True)
    assert state["version"] == 2
    assert isinstance(state["config"], dict) and isinstance(state["np_rng"], dict)


def test_the_env_round_trips_through_plain_data_and_steps_identically(tiny_config):
    cfg = tiny_config.replace(comm="per-agent", comm_loss=0.2, comm_delay=2, obs_noise=0.1)
    env = make_training_env(cfg)
    env.reset(3)
    tree = env_to_plain(env)
    clone = env_from_plain(tree, type(env))
    actions = np.random.default_rng(0).integers(0, 5, (env.num_envs, env.num_agents))
    for _ in range(50):  # past episode ends: the scenarios and generators came back too
        a, b = env.step(actions), clone.step(actions)
        np.testing.assert_array_equal(a.obs, b.obs)
        np.testing.assert_array_equal(a.rewards, b.rewards)


@pytest.mark.parametrize(
    "tree",
    [
        ("def", 0, ("obj", "os:_wrap_close", {})),
        ("def", 0, ("obj", "subprocess:Popen", {})),
        ("def", 0, ("ntuple", "builtins:print", [("v", "hi")])),
        ("def", 0, ("ntuple", "sim.world:World", [("v", 1), ("v", 1), ("v", (2, 2))])),
        ("def", 0, ("enum", "sim.world:SimOptions", ("v", 1))),
        ("def", 0, ("obj", "uavfleet.train.envs_evil:X", {})),
        ("def", 0, ("enum", "sim.world:<locals>.X", 1)),
        ("def", 0, ("rng", "os", ("v", None))),
        ("def", 0, ("obj", "sim.world:World", {})),  # allowed, but not the env expected
        ("nonsense",),
        "a string",
    ],
)
def test_an_env_tree_builds_nothing_outside_the_simulator(tree, tiny_config):
    with pytest.raises(ValueError):
        env_from_plain(tree, type(make_training_env(tiny_config)))
