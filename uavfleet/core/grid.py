"""Grid convention and the action table shared by the simulator, the policies and the flight agent.

Cells are ``(row, col)``; row 0 is the northern edge, col 0 the western edge. Actions are
``0 WAIT, 1 UP (north), 2 DOWN (south), 3 LEFT (west), 4 RIGHT (east)`` everywhere.
"""

from __future__ import annotations

from enum import IntEnum
from typing import NamedTuple

import numpy as np
import numpy.typing as npt


class Action(IntEnum):
    WAIT = 0
    UP = 1
    DOWN = 2
    LEFT = 3
    RIGHT = 4


NUM_ACTIONS = len(Action)

#: Action masks are ``int8`` with 1 where the action is legal: the Gymnasium convention
#: (``Discrete.sample(mask=...)`` asserts ``np.int8``), the same in the ParallelEnv's infos, the
#: vector env and the onboard decider. Test a mask entry for truth, never invert it with ``~``.
ACTION_MASK_DTYPE = np.int8
ActionMask = npt.NDArray[np.int8]

#: Action table as recorded in model cards: index -> name.
ACTION_NAMES: tuple[str, ...] = tuple(a.name for a in Action)

#: (d_row, d_col) per action, indexed by the action number. UP is north, i.e. row - 1.
ACTION_DELTAS: npt.NDArray[np.int64] = np.array(
    [(0, 0), (-1, 0), (1, 0), (0, -1), (0, 1)], dtype=np.int64
)


class Cell(NamedTuple):
    """A grid cell; row 0 is north, col 0 is west."""

    row: int
    col: int


def move(cell: tuple[int, int], action: int) -> Cell:
    """The cell reached from ``cell`` by ``action``, ignoring obstacles and bounds."""
    d_row, d_col = ACTION_DELTAS[action]
    return Cell(cell[0] + int(d_row), cell[1] + int(d_col))


def action_between(src: tuple[int, int], dst: tuple[int, int]) -> Action:
    """The action that moves from ``src`` to the 4-neighbour (or same cell) ``dst``."""
    delta = (dst[0] - src[0], dst[1] - src[1])
    for action in Action:
        if (int(ACTION_DELTAS[action][0]), int(ACTION_DELTAS[action][1])) == delta:
            return action
    raise ValueError(f"cells {tuple(src)} and {tuple(dst)} are not 4-neighbours")


def in_bounds(shape: tuple[int, int], cell: tuple[int, int]) -> bool:
    return 0 <= cell[0] < shape[0] and 0 <= cell[1] < shape[1]


def static_action_mask(obstacles: npt.NDArray[np.bool_], cell: tuple[int, int]) -> ActionMask:
    """Legal actions ``int8 [5]`` (1 legal) at ``cell`` given only the map: WAIT always, no move
    off the grid or into an obstacle."""
    mask = np.ones(NUM_ACTIONS, dtype=ACTION_MASK_DTYPE)
    for action in (Action.UP, Action.DOWN, Action.LEFT, Action.RIGHT):
        nxt = move(cell, action)
        mask[action] = in_bounds(obstacles.shape, nxt) and not obstacles[nxt]
    return mask
