"""The planner fallback of a learned policy (contract 3).

"If the policy makes no progress for ``patience`` decisions, head for the nearest unexplored cell
by BFS until it covers a new cell." A decision *makes progress* when it brings the UAV onto a cell
that was unexplored (in its own map) when the decision was taken; that is judged at the next call,
from the new observation. After ``patience`` consecutive decisions without progress, the next
decisions are the fallback's, until one of them makes progress. Outside the exploring phase the
policy's action passes through and the count restarts.

One instance per UAV: the flight agent holds one, the evaluation wraps each agent of a policy.
A fallback move that did not happen (a teammate took the cell) is followed by a random back-off
(wait or a random legal move, ``seed`` drives it), so two UAVs falling back onto one cell do not
block each other forever.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from uavfleet.baselines._view import MOVES, first_step, pick_target, read_view
from uavfleet.core import Action, Cell, Phase, distance_from
from uavfleet.core.grid import ActionMask


class FrontierFallback:
    """Per-UAV no-progress watchdog with a BFS frontier fallback."""

    def __init__(self, patience: int, *, seed: int = 0) -> None:
        if patience < 0:
            raise ValueError(f"patience must be >= 0, got {patience}")
        self.patience = patience
        self._rng = np.random.default_rng(seed)
        self._last_move: tuple[Cell, int] | None = None
        self.stalled = 0
        """Consecutive decisions without progress."""
        self.active = False
        self._prev_explored: npt.NDArray[np.bool_] | None = None

    def reset(self) -> None:
        self.stalled = 0
        self.active = False
        self._prev_explored = None
        self._last_move = None

    def choose(
        self, obs_i: npt.NDArray[np.float32], mask_i: ActionMask, policy_action: int
    ) -> tuple[int, bool]:
        """``(action, used_fallback)`` for one UAV this step."""
        view = read_view(obs_i)
        prev, self._prev_explored = self._prev_explored, view.explored.copy()
        last, self._last_move = self._last_move, None
        if view.phase is not Phase.EXPLORING:
            self.stalled, self.active = 0, False
            return int(policy_action), False
        if prev is not None:
            if not prev[view.position]:
                self.stalled, self.active = 0, False  # covered a new cell: release
            else:
                self.stalled += 1
        if self.stalled >= self.patience:
            self.active = True
        if not self.active:
            return int(policy_action), False
        unexplored = view.unexplored
        # The search stops at the nearest unexplored cells' wave: all the target needs.
        dist = distance_from(view.obstacles, view.position, until=unexplored)
        target = pick_target(dist, unexplored)
        if target is None:
            return int(policy_action), False  # nothing left to explore: nothing to fall back to
        if last is not None and last[0] == view.position:
            moves = [int(a) for a in MOVES if mask_i[a]]
            if moves and self._rng.random() < 0.5:
                return int(self._rng.choice(moves)), True
            return int(Action.WAIT), True
        action = first_step(dist, view.position, target)
        if not mask_i[action]:
            return int(Action.WAIT), True
        if action != Action.WAIT:
            self._last_move = (view.position, int(action))
        return int(action), True
