"""The interface every coverage policy offers, learned or classical, so that the evaluation runs
them all the same way and the onboard agent can fall back from one to another."""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import numpy as np
import numpy.typing as npt

from uavfleet.core.scenario import Scenario

from .grid import ActionMask


@runtime_checkable
class Policy(Protocol):
    """Chooses one action per agent from the agents' own observations.

    ``act`` receives ``obs float32 [N, 7, H, W]`` (agent i's observation in row i, channels as
    :data:`uavfleet.core.OBS_CHANNELS`) and ``masks bool [N, 5]`` (legal actions), and returns
    ``int64 [N]`` actions from the table in :mod:`uavfleet.core.grid`. A decentralized policy
    must use only row i to choose agent i's action (plus what the mesh would share, such as
    claimed targets); a centralized reference planner may use the scenario given to ``reset``.
    """

    name: str

    def reset(self, scenario: Scenario, seed: int) -> None:
        """Start a new episode on ``scenario``; ``seed`` drives any randomness."""

    def act(self, obs: npt.NDArray[np.float32], masks: ActionMask) -> npt.NDArray[np.int64]:
        """Actions for all agents this step."""
        ...
