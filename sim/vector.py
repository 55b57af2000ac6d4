"""The batched environment: B grid worlds stepped at once, with automatic reset.

Environment ``i`` of a vector env reset with ``seed=s`` replays exactly what
``make_env(same source, same options).reset(seed=s + i)`` would, episode after episode.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt
from gymnasium.utils import seeding

from sim.sources import ScenarioLike, ScenarioSource, SimConfigError, resolve_source
from sim.world import EpisodeStats, SimOptions, World, state_channel_names
from uavfleet.core.grid import ActionMask
from uavfleet.core.observation import NUM_CHANNELS, UINT8_MAX_AGENTS
from uavfleet.core.observation import OBS_DTYPES as BUILDER_DTYPES
from uavfleet.core.scenario import Scenario

#: Observation encodings the batched env can return (see :func:`sim.make_vector_env`): the
#: builder's own, by name.
OBS_DTYPES = tuple(dtype.name for dtype in BUILDER_DTYPES)


@dataclass
class VectorStep:
    """One batched step. ``obs`` holds, for environments that ended this step, the first
    observation of their next episode; ``coverage`` is measured before that reset."""

    obs: npt.NDArray[Any]  # [B, N, 7, H, W], float32 or the uint8 fixed-point encoding
    rewards: npt.NDArray[np.float32]  # [B, N]
    terminated: npt.NDArray[np.bool_]  # [B]
    truncated: npt.NDArray[np.bool_]  # [B]
    coverage: npt.NDArray[np.float32]  # [B]
    episodes: list[EpisodeStats]


def seed_generators(seed: int | None, count: int) -> list[np.random.Generator]:
    """One generator per environment: env ``i`` gets ``seed + i`` (fresh entropy when None)."""
    return [seeding.np_random(None if seed is None else seed + i)[0] for i in range(count)]


class VectorEnv:
    """B environments in one :class:`~sim.world.World`; see docs/simulator.md."""

    def __init__(
        self,
        source: ScenarioLike | ScenarioSource,
        num_envs: int,
        options: SimOptions,
        *,
        reuse_obs_buffer: bool = False,
        obs_dtype: str = "float32",
    ) -> None:
        if num_envs < 1:
            raise SimConfigError(f"num_envs must be >= 1, got {num_envs}")
        if obs_dtype not in OBS_DTYPES:
            raise SimConfigError(
                f"obs_dtype must be one of {', '.join(OBS_DTYPES)}, got {obs_dtype!r}"
            )
        self.obs_dtype = np.dtype(obs_dtype)
        self.source = resolve_source(source)
        self.options = options
        self.num_envs = int(num_envs)
        self.num_agents = self.source.num_agents
        if self.obs_dtype == np.uint8 and self.num_agents > UINT8_MAX_AGENTS:
            raise SimConfigError(
                f"obs_dtype='uint8' holds up to {UINT8_MAX_AGENTS} UAVs (a teammate count * 12 "
                f"per byte), this source has {self.num_agents}; use float32"
            )
        self.grid_shape = self.source.grid_shape
        self.obs_shape = (NUM_CHANNELS, *self.grid_shape)
        self.state_channels = state_channel_names(self.num_agents)
        self.state_shape = (len(self.state_channels), *self.grid_shape)
        self.world = World(self.num_envs, self.num_agents, self.grid_shape, options)
        self._rngs: list[np.random.Generator] = seed_generators(None, self.num_envs)
        self._episode = np.zeros(self.num_envs, dtype=np.int64)
        self.scenarios: list[Scenario | None] = [None] * self.num_envs
        # The world's own (read-only) buffer saves a copy, but the next step overwrites it.
        self._reuse = reuse_obs_buffer
        self._obs_buf: npt.NDArray[Any] | None = None
        self._started = False

    # ------------------------------------------------------------------ API

    def reset(self, seed: int | None = None) -> npt.NDArray[Any]:
        """Start a new episode in every environment; returns ``float32 [B, N, 7, H, W]``."""
        self._rngs = seed_generators(seed, self.num_envs)
        self._episode[:] = 0
        self._load_many(np.arange(self.num_envs))
        self._started = True
        return self._observe()

    def step(self, actions: npt.ArrayLike) -> VectorStep:
        """Step all environments with ``actions int [B, N]``; ended ones reset automatically."""
        if not self._started:
            raise SimConfigError("call reset() before step()")
        res = self.world.step(actions, self._rngs)
        ended = np.flatnonzero(res.terminated | res.truncated)
        episodes = self.world.episode_stats_many(ended, res.terminated[ended], res.truncated[ended])
        if len(ended):
            self._episode[ended] += 1
            self._load_many(ended)
        return VectorStep(
            obs=self._observe(),
            rewards=res.rewards.copy(),  # the world reuses its buffers next step
            terminated=res.terminated.copy(),
            truncated=res.truncated.copy(),
            coverage=res.coverage.copy(),
            episodes=episodes,
        )

    def action_masks(self) -> ActionMask:
        """Legal actions for the current observation, ``int8 [B, N, 5]`` (1 legal)."""
        return self.world.action_masks()

    def state(self) -> npt.NDArray[np.float32]:
        """Global state for a centralized critic, ``float32 [B, C_s, H, W]``."""
        return self.world.state()

    def close(self) -> None:
        self._obs_buf = None
        self.world.forget_observations()

    # ------------------------------------------------------------------ internals

    def _load(self, b: int) -> None:
        self._load_many(np.array([b]))

    def _load_many(self, envs: npt.NDArray[np.int64]) -> None:
        """A fresh episode in environments ``envs``: their maps drawn and loaded in one compiled
        call each, every env from its own generator in the order a single env draws."""
        rngs = [self._rngs[b] for b in envs]
        typed = self.world.typed_generators(self._rngs)
        drawn = self.source.draw_many(envs, self._episode[envs], self.num_envs, rngs, typed)
        # as flown: the obstacles hidden this episode are marked undeclared
        flown = self.world.load_many(envs, drawn, rngs, typed)
        for b, scn in zip(envs, flown, strict=True):
            self.scenarios[b] = scn

    def _observe(self) -> npt.NDArray[Any]:
        if not self._reuse:
            return self.world.observe(dtype=self.obs_dtype)
        if self.options.obs_noise == 0.0:
            return self.world.kept_observations(self.obs_dtype)
        if self._obs_buf is None:  # noise is drawn afresh each step: into a buffer of our own
            self._obs_buf = np.empty(
                (self.num_envs, self.num_agents, *self.obs_shape), dtype=self.obs_dtype
            )
        return self.world.observe(out=self._obs_buf)
