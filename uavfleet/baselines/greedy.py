"""Greedy frontier: each UAV heads for its nearest unexplored cell by BFS, skipping cells a
teammate has already claimed.

Decentralized: agent i's choice uses only ``obs[i]`` plus the claims its teammates would publish
on the mesh (their current targets and, to avoid two UAVs entering one cell, the next cell each
has committed to this step). One policy object holds every agent's claims, which models that
shared claim table; processing agents in index order models claims arriving in that order.

``noholes=True`` adds the "leave no holes" tie-break: among equally near targets, prefer the one
with the fewest unexplored 4-neighbours, so the sweep finishes edges and corners as it passes
instead of leaving single cells behind that cost a detour later. This is the wall-following
preference of frontier exploration heuristics (cf. Yamauchi, "A frontier-based approach for
autonomous exploration", 1997, for the frontier part).

Paths avoid the teammates an agent sees; a UAV with nothing left to claim heads home, out of the
way. Two UAVs that keep dodging each other the same way (back and forth with the same target),
or that close a corridor to each other, break the tie at random (a seeded back-off).
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from uavfleet.baselines._view import (
    MOVES,
    OBSTACLE,
    SELF,
    TEAMMATES,
    first_step,
    home_action,
    pick_target,
    read_view,
    unexplored_neighbour_counts,
    vanished,
)
from uavfleet.core import Action, Cell, Phase, Scenario, distance_field, distance_from
from uavfleet.core.grid import ActionMask, move


class GreedyFrontier:
    """Nearest-unexplored-cell greedy with claims; see the module docstring."""

    def __init__(self, *, noholes: bool = False) -> None:
        self.noholes = noholes
        self.name = "greedy-noholes" if noholes else "greedy"
        self.claims: dict[int, Cell] = {}
        """agent -> the target it has claimed (what the mesh would carry)."""
        self._rng = np.random.default_rng(0)
        self._trail: dict[int, list[tuple[Cell, Cell | None]]] = {}
        """agent -> its last two (position, target) pairs, to spot two UAVs dodging in step."""

    def reset(self, scenario: Scenario, seed: int) -> None:
        self.claims = {}
        self._rng = np.random.default_rng(seed)
        self._trail = {}

    def act(self, obs: npt.NDArray[np.float32], masks: ActionMask) -> npt.NDArray[np.int64]:
        n = len(obs)
        # One batched BFS from every agent's own cell over its own map, flying around the
        # teammates it sees (so two UAVs do not keep bumping into each other); the plain map
        # is the second choice when teammates close every way to a target.
        walls = obs[:, OBSTACLE] > 0.5
        around = distance_field(walls | (obs[:, TEAMMATES] > 0.5), obs[:, SELF] > 0.5)
        plain: npt.NDArray[np.int32] | None = None
        actions = np.zeros(n, dtype=np.int64)
        next_cells: set[Cell] = set()
        gone = vanished(obs)
        for i in range(n):
            view = read_view(obs[i])
            if i in gone:
                self.claims.pop(i, None)  # a lost UAV's claim lapses with its liveliness
                action = Action.WAIT
            elif view.phase is not Phase.EXPLORING:
                self.claims.pop(i, None)
                action = home_action(view, masks[i])
            else:
                action = self._explore(i, view.unexplored, around[i], view.position)
                if i not in self.claims:
                    if plain is None:
                        plain = distance_field(walls, obs[:, SELF] > 0.5)
                    action = self._explore(i, view.unexplored, plain[i], view.position)
                if i not in self.claims:
                    # Nothing left to claim: head home, out of the way of those still working.
                    action = home_action(view, masks[i])
            # Two UAVs that dodge each other the same way each step swing back and forth
            # forever; when one finds itself back where it was with the same target, it waits
            # with probability 1/2 (symmetry breaking, as in randomized back-off).
            trail = self._trail.setdefault(i, [])
            now = (view.position, self.claims.get(i))
            if (
                len(trail) == 2
                and trail[0] == now
                and trail[1][0] != view.position
                and self._rng.random() < 0.5
            ):
                action = Action.WAIT
            trail.append(now)
            del trail[:-2]
            nxt = move(view.position, action)
            if action != Action.WAIT and (not masks[i][action] or nxt in next_cells):
                # A teammate is in the way or committed to that cell first: go around.
                action = self._detour(i, obs[i], view.position, masks[i], next_cells)
                nxt = move(view.position, action)
            if action != Action.WAIT:
                next_cells.add(nxt)
            actions[i] = action
        return actions

    def _detour(
        self,
        agent: int,
        obs_i: npt.NDArray[np.float32],
        position: Cell,
        mask: ActionMask,
        next_cells: set[Cell],
    ) -> Action:
        """Route to the claimed target with teammates (and cells they committed to) treated as
        obstacles; if they close the way, a random legal move breaks the standoff."""
        target = self.claims.get(agent)
        blocked = (obs_i[OBSTACLE] > 0.5) | (obs_i[TEAMMATES] > 0.5)
        for cell in next_cells:
            blocked[cell] = True
        if target is not None and not blocked[target]:
            dist = distance_from(blocked, position)
            if dist[target] > 0:
                return first_step(dist, position, target)
        free_moves = [a for a in MOVES if mask[a] and move(position, a) not in next_cells]
        if free_moves and self._rng.random() < 0.5:
            return Action(int(self._rng.choice(free_moves)))
        return Action.WAIT

    def _explore(
        self,
        agent: int,
        unexplored: npt.NDArray[np.bool_],
        dist: npt.NDArray[np.int32],
        position: Cell,
    ) -> Action:
        candidates = unexplored.copy()
        for other, cell in self.claims.items():
            if other != agent:
                candidates[cell] = False
        counts = unexplored_neighbour_counts(unexplored) if self.noholes else None
        target = pick_target(dist, candidates, counts)
        if target is None:
            self.claims.pop(agent, None)
            return Action.WAIT
        self.claims[agent] = target
        return first_step(dist, position, target)
