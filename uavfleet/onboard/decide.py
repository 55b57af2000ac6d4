"""The agent's decision core: fused map in, next cell out. Pure and synchronous (no I/O).

One decision is: pad the fused map to the policy grid, build the observation with the very
builder training uses (:func:`uavfleet.core.observe`), mask the illegal moves (obstacles, off the
area, known obstacles declared or sensed, cells held or claimed
by teammates), ask the policy, and let the planner fallback take over
when the policy stops making progress. While returning, the next cell comes from the BFS distance
field to the base instead of the policy.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np
import numpy.typing as npt

from uavfleet.core import (
    Action,
    Cell,
    FusionMap,
    Phase,
    Policy,
    Scenario,
    distance_from,
    move,
    observe,
    static_action_mask,
)
from uavfleet.core.grid import ActionMask
from uavfleet.onboard.area_grid import AgentGrid


class Fallback(Protocol):
    """What :class:`uavfleet.baselines.fallback.FrontierFallback` offers."""

    def reset(self) -> None: ...

    def choose(
        self, obs: npt.NDArray[np.float32], mask: ActionMask, policy_action: int
    ) -> tuple[int, bool]: ...


def frontier_fallback(patience: int) -> Fallback:
    """The planner fallback of the baselines package (imported here, not at module import, so the
    decision core loads even where the baselines are not installed)."""
    from uavfleet.baselines.fallback import FrontierFallback

    fallback: Fallback = FrontierFallback(patience)
    return fallback


@dataclass(frozen=True)
class Decision:
    """One decision. ``action`` is what the agent does; ``policy_action`` what the policy asked
    for (``-1`` while returning, when the planner alone decides)."""

    action: int
    target: Cell
    policy_action: int
    fallback: bool
    illegal: bool
    mask: tuple[bool, ...]

    @property
    def moves(self) -> bool:
        return self.action != Action.WAIT


@dataclass
class Decider:
    """Decides one vehicle's next cell. ``fusion`` maps passed to :meth:`decide` have the area's
    shape; the decider pads them to the policy grid itself."""

    grid: AgentGrid
    policy: Policy
    fallback: Fallback | None
    num_agents: int
    _explored: npt.NDArray[np.bool_] = field(init=False, repr=False)
    _visits: npt.NDArray[np.uint16] = field(init=False, repr=False)
    _home: npt.NDArray[np.int32] = field(init=False, repr=False)

    def __post_init__(self) -> None:
        h, w = self.grid.grid_shape
        self._explored = np.zeros((h, w), dtype=bool)
        self._sensed = np.zeros((h, w), dtype=bool)  # the map's sensed obstacles, padded
        self._visits = np.zeros((self.num_agents, h, w), dtype=np.uint16)
        self._known = self.grid.obstacles.copy()  # declared (and padding) | sensed
        self._home = distance_from(self._known, self.grid.base)

    def _refresh(self, fusion: FusionMap) -> None:
        """Copy ``fusion`` into the padded buffers; when it knows new obstacles, the known map
        and the way home (BFS over known obstacles: a found wall reroutes it) follow."""
        rows, cols = fusion.shape
        if fusion.num_agents != self._visits.shape[0]:
            self._visits = np.zeros((fusion.num_agents, *self.grid.grid_shape), dtype=np.uint16)
        self._explored[:rows, :cols] = fusion.explored
        self._visits[:, :rows, :cols] = fusion.visits
        if not np.array_equal(self._sensed[:rows, :cols], fusion.obstacles):
            self._sensed[:rows, :cols] = fusion.obstacles
            self._known = self.grid.obstacles | self._sensed
            self._home = distance_from(self._known, self.grid.base)

    @property
    def known_obstacles(self) -> npt.NDArray[np.bool_]:
        """Declared (and padding) and sensed obstacles as of the last map read, ``[H, W]``."""
        return self._known

    def reset(self, starts: Iterable[tuple[int, int]], seed: int = 0) -> None:
        """Start a mission: the policy and the fallback forget the previous one."""
        cells = list(dict.fromkeys(Cell(int(r), int(c)) for r, c in starts)) or [self.grid.base]
        scenario = Scenario("flight", self.grid.obstacles, tuple(cells), self.grid.base, 10_000)
        self.policy.reset(scenario, seed)
        if self.fallback is not None:
            self.fallback.reset()

    def home_distance(self, cell: tuple[int, int]) -> int:
        """Cells to the base along the shortest path around the known obstacles (-1:
        unreachable), as of the last map read."""
        return int(self._home[cell])

    def observation(
        self,
        fusion: FusionMap,
        own: tuple[int, int],
        teammates: Iterable[tuple[int, int]],
        phase: Phase,
    ) -> npt.NDArray[np.float32]:
        """The policy's observation ``float32 [7, H, W]``: row 0 of the positions is this vehicle,
        then the teammates it knows (lost ones are simply absent)."""
        self._refresh(fusion)
        return self._observe(own, teammates, phase)

    def _observe(
        self, own: tuple[int, int], teammates: Iterable[tuple[int, int]], phase: Phase
    ) -> npt.NDArray[np.float32]:
        """:meth:`observation` of the map as last read."""
        padded = FusionMap(self._explored, self._visits, self._sensed)
        positions = np.array([own, *teammates], dtype=np.int64).reshape(-1, 2)
        return observe(self.grid.obstacles, padded, positions, 0, phase, self.grid.base)

    def mask(self, own: tuple[int, int], blocked: set[Cell] | frozenset[Cell]) -> ActionMask:
        """Legal actions ``int8 [5]`` (1 legal): the static mask over the known obstacles
        (declared and sensed, as of the last map read: a vehicle is never sent into an obstacle
        its fleet has found), minus moves into cells that teammates hold or have claimed. The
        base is shared ground, never blocked."""
        mask = static_action_mask(self._known, own)
        for action in (Action.UP, Action.DOWN, Action.LEFT, Action.RIGHT):
            nxt = move(own, action)
            if mask[action] and nxt in blocked and nxt != self.grid.base:
                mask[action] = False
        return mask

    def decide(
        self,
        fusion: FusionMap,
        own: tuple[int, int],
        teammates: Iterable[tuple[int, int]] = (),
        claimed: Iterable[tuple[int, int]] = (),
        phase: Phase = Phase.EXPLORING,
    ) -> Decision:
        """The next action and cell. ``teammates``: cells of live teammates; ``claimed``: cells
        claimed by others on the mesh."""
        own = Cell(int(own[0]), int(own[1]))
        mates = [Cell(int(r), int(c)) for r, c in teammates]
        blocked = {*mates, *(Cell(int(r), int(c)) for r, c in claimed)}
        self._refresh(fusion)
        mask = self.mask(own, blocked)
        if phase != Phase.EXPLORING:
            home = int(self._toward_base(own, mask))
            return Decision(home, move(own, home), -1, False, False, tuple(mask.tolist()))
        obs = self._observe(own, mates, phase)  # the map was read above
        wanted = int(self.policy.act(obs[None], mask[None])[0])
        illegal = not (0 <= wanted < len(mask) and mask[wanted])
        action: int = int(Action.WAIT) if illegal else wanted
        used = False
        if self.fallback is not None:
            chosen, used = self.fallback.choose(obs, mask, action)
            if mask[chosen]:
                action = int(chosen)
            else:
                # The fallback's BFS does not see teammates: hold this turn rather than collide.
                action, used = int(Action.WAIT), True
        return Decision(int(action), move(own, action), wanted, used, illegal, tuple(mask.tolist()))

    def _toward_base(self, own: Cell, mask: ActionMask) -> Action:
        here = int(self._home[own])
        if here <= 0:
            return Action.WAIT
        for action in (Action.UP, Action.DOWN, Action.LEFT, Action.RIGHT):
            nxt = move(own, action)
            if mask[action] and int(self._home[nxt]) == here - 1:
                return action
        return Action.WAIT  # every way down is held by a teammate: wait for it to move on
