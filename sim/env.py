"""The PettingZoo ``ParallelEnv``: a thin adapter over the batched world with B = 1."""

from __future__ import annotations

import functools
from typing import Any, ClassVar

import numpy as np
import numpy.typing as npt
from gymnasium import spaces
from gymnasium.utils import seeding
from pettingzoo import ParallelEnv

from sim import render as _render
from sim.sources import ScenarioLike, ScenarioSource, SimConfigError, resolve_source
from sim.world import DONE, SimOptions, World, state_channel_names
from uavfleet.core.grid import NUM_ACTIONS, ActionMask
from uavfleet.core.observation import NUM_CHANNELS, Phase
from uavfleet.core.scenario import Scenario

AgentID = str
#: ``infos[agent]["phase"]`` is the :class:`Phase` code; its names, by code, are in ``metadata``.
PHASE_NAMES = tuple(p.name.lower() for p in Phase)


class CoverageEnv(ParallelEnv[AgentID, npt.NDArray[np.float32], int]):  # type: ignore[misc]
    """Multi-UAV area coverage on a grid (see docs/simulator.md).

    ``infos[agent]`` holds numbers and arrays only, so tensor-based MARL libraries can wrap the
    env: ``action_mask`` (``int8 [5]``, 1 legal), ``phase`` (the :class:`Phase` code, named in
    ``metadata["phase_names"]``), ``done``, ``new_cell`` and ``illegal``: the same keys on every
    step, as those libraries need. When the episode ends, :attr:`last_metrics` holds its metrics
    (a dict of the episode's :class:`~sim.world.EpisodeStats`, the ``owner`` map as an array).
    """

    metadata: ClassVar[dict[str, Any]] = {
        "render_modes": ["ansi", "rgb_array"],
        "name": "uavfleet_coverage_v0",
        "phase_names": PHASE_NAMES,
    }

    def __init__(
        self,
        source: ScenarioLike | ScenarioSource,
        options: SimOptions,
        render_mode: str | None = None,
    ) -> None:
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise SimConfigError(
                f"unknown render_mode {render_mode!r}; use one of {self.metadata['render_modes']}"
            )
        self.source = resolve_source(source)
        self.options = options
        self.render_mode = render_mode
        self.grid_shape = self.source.grid_shape
        n = self.source.num_agents
        self.possible_agents = [f"uav_{i}" for i in range(n)]
        self.agents: list[AgentID] = []
        self.world = World(1, n, self.grid_shape, options)
        self.np_random, _ = seeding.np_random(None)
        self._episode = 0
        self._started = False
        self.scenario: Scenario | None = None
        self.last_metrics: dict[str, Any] | None = None
        self.state_channels = state_channel_names(n)
        self.state_space = spaces.Box(
            0.0, 1.0, (len(self.state_channels), *self.grid_shape), np.float32
        )

    @functools.cache  # noqa: B019 - spaces are fixed per agent
    def observation_space(self, agent: AgentID) -> spaces.Box:
        return spaces.Box(0.0, 1.0, (NUM_CHANNELS, *self.grid_shape), np.float32)

    @functools.cache  # noqa: B019
    def action_space(self, agent: AgentID) -> spaces.Discrete:
        return spaces.Discrete(NUM_ACTIONS)

    # ------------------------------------------------------------------ API

    def reset(
        self, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[AgentID, npt.NDArray[np.float32]], dict[AgentID, dict[str, Any]]]:
        if seed is not None or not self._started:
            self.np_random, _ = seeding.np_random(seed)
            self._episode = 0
        else:
            self._episode += 1
        self._started = True
        rngs, first = [self.np_random], np.zeros(1, dtype=np.int64)
        typed = self.world.typed_generators(rngs)  # kept while the generator is
        drawn = self.source.draw_many(first, np.array([self._episode]), 1, rngs, typed)
        # as flown: the obstacles hidden this episode are marked undeclared
        self.scenario = self.world.load_many(first, drawn, rngs, typed)[0]
        self.agents = list(self.possible_agents)
        self.last_metrics = None
        obs = self._obs()
        zeros = np.zeros(len(self.agents), dtype=bool)
        return obs, self._infos(zeros, zeros)

    def step(
        self, actions: dict[AgentID, int]
    ) -> tuple[
        dict[AgentID, npt.NDArray[np.float32]],
        dict[AgentID, float],
        dict[AgentID, bool],
        dict[AgentID, bool],
        dict[AgentID, dict[str, Any]],
    ]:
        if not self.agents:
            raise SimConfigError("the episode is over; call reset()")
        act = [[actions.get(a, 0) for a in self.possible_agents]]
        res = self.world.step(act, [self.np_random])
        obs = self._obs()
        term, trunc = bool(res.terminated[0]), bool(res.truncated[0])
        infos = self._infos(res.new_cell[0], res.illegal[0])
        if term or trunc:
            stats = self.world.episode_stats(0, term, trunc)
            metrics = stats.to_dict()
            metrics["owner"] = stats.owner
            self.last_metrics = metrics
        rewards = dict(zip(self.possible_agents, res.rewards[0].tolist(), strict=True))
        terms = dict.fromkeys(self.agents, term)
        truncs = dict.fromkeys(self.agents, trunc)
        if term or trunc:
            self.agents = []
        return obs, rewards, terms, truncs, infos

    def state(self) -> npt.NDArray[np.float32]:
        state: npt.NDArray[np.float32] = self.world.state()[0]
        return state

    def action_masks(self) -> ActionMask:
        """``int8 [N, 5]`` (1 legal) for the current observation."""
        masks: ActionMask = self.world.action_masks()[0]
        return masks

    def render(self) -> Any:
        if self.render_mode is None:
            return None
        w = self.world
        args = (
            w.obstacles[0],
            w.gt_explored[0].reshape(self.grid_shape),
            w.positions_rc()[0],
            (int(w.base[0, 0]), int(w.base[0, 1])),
        )
        if self.render_mode == "ansi":
            return _render.ansi(*args)
        return _render.rgb_array(*args, owner=w.owner[0].reshape(self.grid_shape))

    def close(self) -> None:
        pass

    # ------------------------------------------------------------------ helpers

    def _obs(self) -> dict[AgentID, npt.NDArray[np.float32]]:
        return dict(zip(self.possible_agents, self.world.observe()[0], strict=True))

    def _infos(
        self, new_cell: npt.NDArray[np.bool_], illegal: npt.NDArray[np.bool_]
    ) -> dict[AgentID, dict[str, Any]]:
        masks = self.world.action_masks()[0]
        phases = self.world.phase[0].tolist()
        columns = (masks, phases, new_cell.tolist(), illegal.tolist())
        rows = zip(self.possible_agents, *columns, strict=True)
        return {
            agent: {
                "action_mask": mask,
                "phase": phase,
                "done": phase == DONE,
                "new_cell": new,
                "illegal": bad,
            }
            for agent, mask, phase, new, bad in rows
        }
