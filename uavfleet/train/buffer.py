"""Rollout storage shaped ``(num_steps, num_envs, ...)`` and generalized advantage estimation."""

from __future__ import annotations

from dataclasses import dataclass

import torch

from uavfleet.core.observation import OBS_FIXED_POINT


def float_obs(obs: torch.Tensor) -> torch.Tensor:
    """Observations as the networks take them: the builder's uint8 encoding divided by
    ``OBS_FIXED_POINT`` (bit for bit the float32 observation), float32 as they are."""
    return obs.float().div_(OBS_FIXED_POINT) if obs.dtype == torch.uint8 else obs


def compute_gae(
    rewards: torch.Tensor,
    values: torch.Tensor,
    dones: torch.Tensor,
    next_value: torch.Tensor,
    gamma: float,
    gae_lambda: float,
) -> tuple[torch.Tensor, torch.Tensor]:
    """Advantages and returns by GAE over a rollout.

    ``rewards``, ``values``: ``[T, ...]``; ``dones[t]`` (``[T, ...]``, broadcastable to rewards)
    is 1 when the episode ended with the transition at step ``t`` (so ``values[t + 1]`` belongs
    to a new episode and is not bootstrapped); ``next_value`` ``[...]`` is the value of the state
    after the last step. Returns ``(advantages, returns)`` with ``returns = advantages + values``.
    """
    num_steps = rewards.shape[0]
    notdone = 1.0 - dones.to(rewards.dtype)
    notdone = notdone.expand_as(rewards) if notdone.shape != rewards.shape else notdone
    advantages = torch.zeros_like(rewards)
    lastgaelam = torch.zeros_like(next_value)
    for t in reversed(range(num_steps)):
        nextvalues = next_value if t == num_steps - 1 else values[t + 1]
        delta = rewards[t] + gamma * nextvalues * notdone[t] - values[t]
        lastgaelam = delta + gamma * gae_lambda * notdone[t] * lastgaelam
        advantages[t] = lastgaelam
    return advantages, advantages + values


@dataclass
class RolloutBuffer:
    """One rollout of the batched env: T steps of B environments with N agents each."""

    obs: torch.Tensor  # [T, B, N, C, H, W] as the env gives them: uint8 encoding or float32
    masks: torch.Tensor  # bool [T, B, N, 5]
    actions: torch.Tensor  # int64 [T, B, N]
    logprobs: torch.Tensor  # float32 [T, B, N]
    values: torch.Tensor  # float32 [T, B, N]
    rewards: torch.Tensor  # float32 [T, B, N]
    dones: torch.Tensor  # float32 [T, B, 1] (episode ended after step t)
    states: torch.Tensor | None  # float32 [T, B, C_s, H, W] for a central critic, else None
    labels: torch.Tensor | None = None  # int64 [T, B, N] a teacher's choices (-1: none), or None
    planned: torch.Tensor | None = None  # float32 [T, B, N, P] field networks' planned rows
    counted: torch.Tensor | None = None  # bool [T, B, N] the moves the policy loss counts: drawn
    # from the policy (sampling_uavs) and flown as chosen (claims); None: every move

    @classmethod
    def allocate(
        cls,
        num_steps: int,
        num_envs: int,
        num_agents: int,
        obs_shape: tuple[int, ...],
        state_shape: tuple[int, ...] | None,
        num_actions: int,
        obs_dtype: torch.dtype = torch.float32,
        labels: bool = False,
        planned_size: int = 0,
        counted: bool = False,
    ) -> RolloutBuffer:
        t, b, n = num_steps, num_envs, num_agents
        return cls(
            obs=torch.zeros((t, b, n, *obs_shape), dtype=obs_dtype),
            masks=torch.zeros((t, b, n, num_actions), dtype=torch.bool),
            actions=torch.zeros((t, b, n), dtype=torch.int64),
            logprobs=torch.zeros((t, b, n)),
            values=torch.zeros((t, b, n)),
            rewards=torch.zeros((t, b, n)),
            dones=torch.zeros((t, b, 1)),
            states=None if state_shape is None else torch.zeros((t, b, *state_shape)),
            labels=torch.full((t, b, n), -1, dtype=torch.int64) if labels else None,
            planned=torch.zeros((t, b, n, planned_size)) if planned_size else None,
            counted=torch.zeros((t, b, n), dtype=torch.bool) if counted else None,
        )
