"""A classical planner that labels the states a learner visits: DAgger's and kickstarting's teacher.

One baseline object per environment of the batched env (a baseline keeps per-episode state: its
claim table, its back-off generator), each reset with its env's scenario when that env starts a
new episode. The teacher only says what it would do; whoever steps the env decides who flies.

Only exploring UAVs get a label: a returning or landed UAV is flown home by the simulator, so
what a network says for it is never used.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
import numpy.typing as npt

from uavfleet.baselines import make_baseline
from uavfleet.core import OBS_CHANNELS, OBS_FIXED_POINT, PHASE_VALUES, Phase, Policy, Scenario

__all__ = ["NO_LABEL", "Teacher", "exploring"]

NO_LABEL = -1
"""the label of a sample the teacher does not speak for (a UAV no longer exploring)"""

_STATE = OBS_CHANNELS.index("state")
#: A UAV is exploring when its state channel peaks at the exploring value (1/3), below the
#: midpoint to the returning value.
_EXPLORING_MAX = float(PHASE_VALUES[Phase.EXPLORING] + PHASE_VALUES[Phase.RETURNING]) / 2


def exploring(obs: npt.NDArray[Any]) -> npt.NDArray[np.bool_]:
    """``obs [..., C, H, W]`` (float, or the builder's uint8 encoding) -> which UAVs explore."""
    limit = _EXPLORING_MAX * (OBS_FIXED_POINT if obs.dtype == np.uint8 else 1.0)
    state = obs[..., _STATE, :, :]
    peak: npt.NDArray[Any] = state.reshape(*state.shape[:-2], -1).max(-1)
    return peak < limit


class Teacher:
    """``name``'s baseline, one planner per env of a batched env of ``num_envs``, labelling its
    states. :meth:`start` must come before the first label (after the env's reset, or with the
    env a checkpoint restored: the planners then pick up mid-episode, with empty claim tables
    that their next decisions fill again)."""

    def __init__(self, name: str, num_envs: int) -> None:
        self.name = name
        self.planners: list[Policy] = [make_baseline(name) for _ in range(num_envs)]
        self.started = False
        self._episode = 0

    def start(self, scenarios: Sequence[Scenario]) -> None:
        """Every env has (re)started: ``scenarios[b]`` is what env ``b`` flies now."""
        for b, scenario in enumerate(scenarios):
            self._restart(b, scenario)
        self.started = True

    def _restart(self, b: int, scenario: Scenario) -> None:
        self.planners[b].reset(scenario, self._episode)
        self._episode += 1

    def actions(
        self, obs: npt.NDArray[np.float32], masks: npt.NDArray[np.bool_]
    ) -> npt.NDArray[np.int64]:
        """What the teacher would do in every env: ``obs [B, N, C, H, W]`` float32 -> ``[B, N]``
        (every UAV, exploring or not: a teacher that flies needs an action for each)."""
        return np.stack([p.act(obs[b], masks[b]) for b, p in enumerate(self.planners)])

    def labels(
        self, obs: npt.NDArray[np.float32], masks: npt.NDArray[np.bool_]
    ) -> npt.NDArray[np.int64]:
        """:meth:`actions`, with :data:`NO_LABEL` for UAVs that are no longer exploring."""
        return np.where(exploring(obs), self.actions(obs, masks), NO_LABEL)

    def episodes_ended(self, done: npt.NDArray[np.bool_], scenarios: Sequence[Scenario]) -> None:
        """After a step: the envs whose episode ended (``done [B]``) fly ``scenarios[b]`` now
        (the vector env has reset them already)."""
        for b in np.flatnonzero(done):
            self._restart(int(b), scenarios[int(b)])
