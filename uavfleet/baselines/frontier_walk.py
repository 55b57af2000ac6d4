"""The paper's baseline: a random walk biased toward the frontier.

Each UAV steps onto an unexplored neighbour when it has one (chosen uniformly at random among
them). Otherwise the *path-guided* walk (the default) follows a BFS shortest path toward its
nearest unexplored cell, except with probability ``explore_prob`` where it makes a random legal
move; the purely local walk (``guided=False``) always makes a random legal move there. UAVs
ignore each other apart from the action masks, which is why they bunch up and overlap.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from uavfleet.baselines._view import MOVES, AgentView, first_step, home_action, read_view
from uavfleet.core import Action, Cell, Phase, Scenario, distance_from, nearest_cell
from uavfleet.core.grid import ActionMask, move


class FrontierWalk:
    """Frontier-biased random walk; see the module docstring."""

    def __init__(self, *, guided: bool = True, explore_prob: float = 0.1) -> None:
        if not 0.0 <= explore_prob <= 1.0:
            raise ValueError(f"explore_prob must be in [0, 1], got {explore_prob}")
        self.name = "frontier-walk" if guided else "frontier-walk-local"
        self.guided = guided
        self.explore_prob = explore_prob
        self._rng = np.random.default_rng(0)
        self._last: dict[int, tuple[Cell, int]] = {}

    def reset(self, scenario: Scenario, seed: int) -> None:
        self._rng = np.random.default_rng(seed)
        self._last = {}

    def _random_move(self, mask: ActionMask) -> int:
        moves = [int(a) for a in MOVES if mask[a]]
        return int(self._rng.choice(moves)) if moves else int(Action.WAIT)

    def act(self, obs: npt.NDArray[np.float32], masks: ActionMask) -> npt.NDArray[np.int64]:
        actions = np.zeros(len(obs), dtype=np.int64)
        for i in range(len(obs)):
            view = read_view(obs[i])
            actions[i] = self._choose(view, masks[i], self._last.get(i))
            self._last[i] = (view.position, int(actions[i]))
        return actions

    def _choose(self, view: AgentView, mask: ActionMask, last: tuple[Cell, int] | None) -> int:
        if view.phase is not Phase.EXPLORING:
            return int(home_action(view, mask))
        if last is not None and last[1] != Action.WAIT and last[0] == view.position:
            return int(Action.WAIT) if self._rng.random() < 0.5 else self._random_move(mask)
        return self._explore(view, mask)

    def _explore(self, view: AgentView, mask: ActionMask) -> int:
        unexplored = view.unexplored
        fresh = [int(a) for a in MOVES if mask[a] and unexplored[move(view.position, a)]]
        if fresh:
            return int(self._rng.choice(fresh))
        if self.guided and self._rng.random() >= self.explore_prob:
            dist = distance_from(view.obstacles, view.position, until=unexplored)
            target = nearest_cell(dist, unexplored)
            if target is not None:
                step = first_step(dist, view.position, target)
                if mask[step]:
                    return int(step)
        return self._random_move(mask)
