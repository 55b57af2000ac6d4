"""The training environment: ``sim.make_vector_env`` per env spec, concatenated along the batch.

Mixing specs (full 20x20 maps and smaller padded ones, say) is just several batched envs side by
side; this class only stitches their arrays together, all simulation stays in ``sim``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from uavfleet.core.observation import UINT8_MAX_AGENTS
from uavfleet.train.config import ConfigError, TrainConfig


@dataclass
class StepOut:
    """The fields of a vector env step that training reads, concatenated over sub-envs."""

    obs: npt.NDArray[Any]  # float32, or the builder's uint8 encoding (see obs_dtype)
    rewards: npt.NDArray[np.float32]
    terminated: npt.NDArray[np.bool_]
    truncated: npt.NDArray[np.bool_]
    coverage: npt.NDArray[np.float32]
    episodes: list[Any]


class ConcatVectorEnv:
    """Several vector envs with one grid and agent count, seen as one batch."""

    def __init__(self, envs: list[Any]) -> None:
        if not envs:
            raise ValueError("no environments")
        self.envs = envs
        first = envs[0]
        dtype = np.dtype(getattr(first, "obs_dtype", np.float32))
        for env in envs[1:]:
            if env.num_agents != first.num_agents or tuple(env.obs_shape) != tuple(first.obs_shape):
                raise ConfigError("the training env specs disagree on agents or observation shape")
            if np.dtype(getattr(env, "obs_dtype", np.float32)) != dtype:
                raise ConfigError("the training envs disagree on the observation dtype")
        self.num_agents = int(first.num_agents)
        self.obs_shape = tuple(first.obs_shape)
        self.obs_dtype = dtype
        self.state_shape = tuple(first.state_shape)
        self.grid_shape = tuple(first.grid_shape)
        self.counts = [int(env.num_envs) for env in envs]
        self.num_envs = sum(self.counts)
        self._bounds = np.cumsum([0, *self.counts])

    @property
    def scenarios(self) -> list[Any]:
        """The scenario each environment is playing now."""
        return [scn for env in self.envs for scn in env.scenarios]

    def reset(self, seed: int) -> npt.NDArray[Any]:
        return np.concatenate([env.reset(seed + 7919 * i) for i, env in enumerate(self.envs)])

    def action_masks(self) -> npt.NDArray[np.bool_]:
        return np.concatenate([env.action_masks() for env in self.envs])

    def state(self) -> npt.NDArray[np.float32]:
        return np.concatenate([env.state() for env in self.envs])

    def step(self, actions: npt.NDArray[np.int64]) -> StepOut:
        outs = [
            env.step(actions[lo:hi])
            for env, lo, hi in zip(self.envs, self._bounds[:-1], self._bounds[1:], strict=True)
        ]
        episodes = [ep for out in outs for ep in out.episodes]
        if len(outs) == 1:
            o = outs[0]
            return StepOut(o.obs, o.rewards, o.terminated, o.truncated, o.coverage, episodes)
        return StepOut(
            np.concatenate([o.obs for o in outs]),
            np.concatenate([o.rewards for o in outs]),
            np.concatenate([o.terminated for o in outs]),
            np.concatenate([o.truncated for o in outs]),
            np.concatenate([o.coverage for o in outs]),
            episodes,
        )


def sim_options(cfg: TrainConfig) -> dict[str, Any]:
    """Keyword options for ``sim.make_vector_env`` from the config."""
    options: dict[str, Any] = {"comm": cfg.comm, "auto_return": cfg.auto_return}
    if cfg.comm == "per-agent":
        options.update(comm_loss=cfg.comm_loss, comm_delay=cfg.comm_delay)
    if cfg.obs_noise:
        options["obs_noise"] = cfg.obs_noise
    if cfg.rewards:
        from sim.rewards import RewardConfig, RewardConfigError

        try:
            options["rewards"] = RewardConfig.from_dict(dict(cfg.rewards))
        except RewardConfigError as exc:
            raise ConfigError(f"rewards = {dict(cfg.rewards)!r}: {exc}") from None
    return options


def make_training_env(cfg: TrainConfig) -> ConcatVectorEnv:
    """The batched envs of ``cfg.env``, observing in the builder's uint8 encoding (a quarter of
    the rollout's memory, and a faster step) where the fleet is small enough for it."""
    import sim

    options = sim_options(cfg)
    obs_dtype = "uint8" if cfg.num_agents <= UINT8_MAX_AGENTS else "float32"
    envs = [
        sim.make_vector_env(spec, num_envs=count, obs_dtype=obs_dtype, **options)
        for spec, count in zip(cfg.env, cfg.env_counts, strict=True)
    ]
    return ConcatVectorEnv(envs)
