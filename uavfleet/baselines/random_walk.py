"""The random walk: each UAV picks uniformly among its legal actions (WAIT included)."""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from uavfleet.baselines._view import home_action, read_view
from uavfleet.core import Phase, Scenario
from uavfleet.core.grid import ActionMask


class RandomWalk:
    """Uniform over legal actions; the floor every other method must beat."""

    name = "random"

    def __init__(self) -> None:
        self._rng = np.random.default_rng(0)

    def reset(self, scenario: Scenario, seed: int) -> None:
        self._rng = np.random.default_rng(seed)

    def act(self, obs: npt.NDArray[np.float32], masks: ActionMask) -> npt.NDArray[np.int64]:
        actions = np.zeros(len(obs), dtype=np.int64)
        for i in range(len(obs)):
            view = read_view(obs[i])
            if view.phase is not Phase.EXPLORING:
                actions[i] = home_action(view, masks[i])
                continue
            actions[i] = self._rng.choice(np.flatnonzero(masks[i]))
        return actions
