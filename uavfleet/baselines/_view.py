"""What a baseline reads from one agent's observation, and the moves every baseline shares.

Baselines are decentralized: agent i decides from ``obs[i]`` alone (plus claims a mesh would
share). This module turns that ``float32 [7, H, W]`` observation back into maps and cells, using
the channel order of :data:`uavfleet.core.OBS_CHANNELS`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from uavfleet.core import OBS_CHANNELS, PHASE_VALUES, Action, Cell, Phase, distance_from
from uavfleet.core.grid import ActionMask, action_between, move

_CH = {name: i for i, name in enumerate(OBS_CHANNELS)}
OBSTACLE, SELF, TEAMMATES, EXPLORED, STATE = (
    _CH["obstacle"],
    _CH["self"],
    _CH["teammates"],
    _CH["explored"],
    _CH["state"],
)
MOVES = (Action.UP, Action.DOWN, Action.LEFT, Action.RIGHT)


@dataclass(frozen=True)
class AgentView:
    """One agent's decoded observation."""

    obstacles: npt.NDArray[np.bool_]
    """``bool [H, W]``, padding included."""
    position: Cell
    explored: npt.NDArray[np.bool_]
    """``bool [H, W]``: the agent's own fused copy."""
    base: Cell | None
    phase: Phase

    @property
    def unexplored(self) -> npt.NDArray[np.bool_]:
        """Free cells not yet explored, ``bool [H, W]``."""
        return ~self.explored & ~self.obstacles


def read_view(obs_i: npt.NDArray[np.float32]) -> AgentView:
    """Decode ``obs_i float32 [7, H, W]``."""
    obstacles = obs_i[OBSTACLE] > 0.5
    width = obs_i.shape[-1]
    position = Cell(*divmod(int(np.argmax(obs_i[SELF])), width))
    state = obs_i[STATE]
    flat = int(np.argmax(state))
    value = float(state.flat[flat])
    base: Cell | None = None
    phase = Phase.EXPLORING
    if value > 0.0:
        base = Cell(*divmod(flat, width))
        # The base cell holds the phase value (1/3, 2/3, 1): take the nearest.
        phase = Phase(int(np.argmin(np.abs(PHASE_VALUES - value))))
    return AgentView(obstacles, position, obs_i[EXPLORED] > 0.5, base, phase)


def teammate_cells(obs_i: npt.NDArray[np.float32]) -> list[Cell]:
    width = obs_i.shape[-1]
    return [Cell(*divmod(int(f), width)) for f in np.flatnonzero(obs_i[TEAMMATES] > 0.5)]


def vanished(obs: npt.NDArray[np.float32]) -> set[int]:
    """Agents no teammate sees any more: lost UAVs whose liveliness lapsed (their claims lapse
    with it). Agent j's cell is read off its own observation, its presence off the others'."""
    n = len(obs)
    if n < 2:
        return set()
    cells = np.argmax(obs[:, SELF].reshape(n, -1), axis=1)
    seen = obs[:, TEAMMATES].reshape(n, -1)[:, cells] > 0.5  # [viewer, agent]
    np.fill_diagonal(seen, False)
    return {int(j) for j in np.flatnonzero(~seen.any(axis=0))}


def route_to(dist_from_src: npt.NDArray[np.int32], target: tuple[int, int]) -> list[Cell]:
    """Cells of a shortest path from the source of ``dist_from_src`` to ``target``, the source
    excluded and the target included, read off the field by walking back (no second BFS)."""
    d = int(dist_from_src[target])
    if d <= 0:
        return []
    cell = Cell(int(target[0]), int(target[1]))
    rows, cols = dist_from_src.shape
    route = [cell]
    while d > 1:
        for action in MOVES:
            nxt = move(cell, action)
            if _inside(nxt, rows, cols) and dist_from_src[nxt] == d - 1:
                cell = nxt
                d -= 1
                route.append(cell)
                break
        else:  # pragma: no cover - a BFS field always has a downhill neighbour
            raise ValueError("not a BFS distance field")
    route.reverse()
    return route


def first_step(
    dist_from_self: npt.NDArray[np.int32], position: tuple[int, int], target: tuple[int, int]
) -> Action:
    """The first move of a shortest path from ``position`` to ``target``."""
    route = route_to(dist_from_self, target)
    return action_between(position, route[0]) if route else Action.WAIT


def _inside(cell: Cell, rows: int, cols: int) -> bool:
    return 0 <= cell.row < rows and 0 <= cell.col < cols


def downhill_legal(dist: npt.NDArray[np.int32], cell: tuple[int, int], mask: ActionMask) -> Action:
    """A legal move that lowers ``dist`` (a field *to* a goal) by one, WAIT if there is none."""
    here = int(dist[cell])
    if here <= 0:
        return Action.WAIT
    rows, cols = dist.shape
    for action in MOVES:
        nxt = move(cell, action)
        if mask[action] and _inside(nxt, rows, cols) and dist[nxt] == here - 1:
            return action
    return Action.WAIT


def home_action(view: AgentView, mask: ActionMask) -> Action:
    """The step home used when the simulator does not fly agents home itself (``auto_return``
    off): BFS towards the base cell shown in the state channel; WAIT when done or at base."""
    if view.base is None or view.phase is Phase.DONE or view.position == view.base:
        return Action.WAIT
    return downhill_legal(distance_from(view.obstacles, view.base), view.position, mask)


def unexplored_neighbour_counts(unexplored: npt.NDArray[np.bool_]) -> npt.NDArray[np.int8]:
    """For every cell, how many of its 4-neighbours are unexplored free cells."""
    u = unexplored.astype(np.int8)
    count = np.zeros_like(u)
    count[1:, :] += u[:-1, :]
    count[:-1, :] += u[1:, :]
    count[:, 1:] += u[:, :-1]
    count[:, :-1] += u[:, 1:]
    return count


def pick_target(
    dist: npt.NDArray[np.int32],
    candidates: npt.NDArray[np.bool_],
    tie_counts: npt.NDArray[np.int8] | None = None,
) -> Cell | None:
    """The nearest reachable candidate. Ties go to the fewest unexplored neighbours when
    ``tie_counts`` is given (the "leave no holes" rule), then to row-major order."""
    reachable = candidates & (dist >= 0)
    if not reachable.any():
        return None
    best = int(dist[reachable].min())
    ties = reachable & (dist == best)
    if tie_counts is not None:
        fewest = int(tie_counts[ties].min())
        ties &= tie_counts == fewest
    flat = int(np.flatnonzero(ties)[0])
    return Cell(*divmod(flat, dist.shape[1]))
