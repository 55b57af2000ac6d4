"""A tensor-based MARL library wraps the env and rolls it out.

TorchRL's ``PettingZooWrapper`` (the wrapper BenchMARL builds on) turns every info value into a
tensor on every step, so infos must hold numbers and arrays with the same keys throughout.
"""

import pytest
import torch
from torchrl.envs.libs.pettingzoo import PettingZooWrapper

import sim


# TorchRL warns about any PettingZoo release but the one its CI pins; the test is what counts.
@pytest.mark.filterwarnings("ignore:PettingZoo in TorchRL is tested")
def test_torchrl_wraps_the_env_and_rolls_it_out_to_the_episode_end():
    env = sim.make_env("random:7x9:0.1:3:steps=40")
    wrapped = PettingZooWrapper(env, use_mask=True, categorical_actions=True, seed=0)
    rollout = wrapped.rollout(60, break_when_any_done=True)
    group = rollout["uav"]  # TorchRL groups the agents by name prefix: uav_0.. -> "uav"
    steps = rollout.batch_size[0]
    assert steps == 40  # the step budget ends the episode, and the rollout stops there
    assert group["observation"].shape == (steps, 3, 7, 7, 9)
    assert group["action_mask"].dtype == torch.bool and group["action_mask"][..., 0].all()
    taken = group["action"]
    legal = group["action_mask"].gather(-1, taken.unsqueeze(-1)).squeeze(-1)
    assert legal.all()  # TorchRL sampled each action with our mask
    phases = rollout["next", "uav", "info", "phase"]
    names = env.metadata["phase_names"]
    assert {names[int(p)] for p in phases.flatten()} <= set(names)
    assert rollout["next", "uav", "info", "new_cell"].sum() > 0
    assert rollout["next", "uav", "reward"].shape == (steps, 3, 1)
