"""Scenario suites for the benchmark: built-in seeded suites, or a suite JSON file.

Built-in suites are generated, not stored: the same name always gives the same maps. Map ``i`` of
a suite comes from ``np.random.default_rng(BASE + i)`` with a base seed of its own (20 000 and
up), far from the small seeds training runs use, so evaluation maps are not training maps.

* ``paper-20x20``: 100 random 20x20 maps, 10 % obstacles, 3 UAVs at random starts, 500 steps
  (the paper's setting).
* ``matlab-12x12``: the 12x12 layout of MATLAB's "Train Multiple Agents for Area Coverage"
  example in spirit (see :func:`matlab_layout`), then 100 random 12x12 maps, 3 UAVs, 500 steps.
* ``rooms-32x32``: 50 room-and-corridor maps (:func:`rooms_scenario`), 5 UAVs leaving from one
  base in the corridor, 1000 steps.
* ``large-64x64``: 50 random 64x64 maps, 10 % obstacles, 8 UAVs leaving from one base,
  2000 steps.
* ``small-8x10``: 100 random 8x10 maps (the demo field's size), 10 % obstacles, 3 UAVs leaving
  from one base, 300 steps: the small end of what a size-agnostic policy is validated on.
* ``robust-20x20``: 100 random 20x20 maps like ``paper-20x20`` (seeds of their own) with every
  obstacle hidden, flown under the suite's conditions (:data:`SUITE_CONDITIONS`): sense radius 1,
  one UAV lost, per-agent maps with 10 % delta loss and 2 steps of delay. The conditions the
  decentralized method exists for.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np
import numpy.typing as npt

from uavfleet.core import (
    Cell,
    Scenario,
    UavfleetError,
    distance_from,
    generate_scenario,
    load_suite,
)


class SuiteError(UavfleetError, ValueError):
    """A suite name that is neither built in nor an existing file, or a bad suite option."""


SUITE_SEEDS = {
    "paper-20x20": 20_000,
    "matlab-12x12": 21_000,
    "rooms-32x32": 22_000,
    "large-64x64": 23_000,
    "robust-20x20": 24_000,
    "small-8x10": 25_000,
}

#: Simulator conditions a built-in suite is flown under unless the command line says otherwise.
SUITE_CONDITIONS: dict[str, dict[str, object]] = {
    "robust-20x20": {
        "sense_radius": 1,
        "lose_uavs": 1,
        "comm": "per-agent",
        "comm_loss": 0.1,
        "comm_delay": 2,
    },
}


def matlab_layout() -> Scenario:
    """A 12x12 map in the spirit of MATLAB's area-coverage example: a wall segment in the west
    part, a 4x2 block on the east edge, three robots starting apart (north-west, south, north-
    east). The published coordinates could not be checked from material available offline, so
    this is our design after the example's figure, not a verified copy. Base: the north-west
    corner."""
    grid = np.zeros((12, 12), dtype=bool)
    grid[3:9, 2] = True  # wall, rows 4-9 of column 3 in MATLAB's 1-based (row, col)
    grid[4:8, 10:12] = True  # block on the east edge
    return Scenario(
        "matlab-12x12-layout",
        grid,
        (Cell(1, 1), Cell(10, 3), Cell(2, 11)),
        Cell(0, 0),
        500,
    )


def _connect_to_base(obstacles: npt.NDArray[np.bool_], base: Cell) -> npt.NDArray[np.bool_]:
    """Mark every free cell the base cannot reach as an obstacle."""
    reach = distance_from(obstacles, base) >= 0
    return obstacles | ~reach


def _cuts(rng: np.random.Generator, length: int, parts: int, min_size: int) -> list[int]:
    """Wall positions splitting ``range(length)`` into ``parts`` spans of at least ``min_size``
    cells (walls one cell thick)."""
    free = length - (parts - 1) - parts * min_size
    extra = rng.multinomial(max(0, free), np.ones(parts) / parts)
    cuts, pos = [], 0
    for k in range(parts - 1):
        pos += min_size + int(extra[k])
        cuts.append(pos)
        pos += 1
    return cuts


def rooms_scenario(
    rng: np.random.Generator,
    rows: int = 32,
    cols: int = 32,
    num_agents: int = 5,
    *,
    max_steps: int = 1000,
    clutter: float = 0.03,
    name: str = "rooms",
) -> Scenario:
    """A room-and-corridor map: a two-cell-wide east-west corridor across the middle, a row of
    rooms north and south of it (random widths, 3-4 a side, some split in two), a door from each
    room onto the corridor, doors between some neighbouring rooms, light clutter inside rooms.
    The UAVs leave from a base in the corridor."""
    if rows < 16 or cols < 16:
        raise SuiteError(f"room maps need at least 16x16 cells, got {rows}x{cols}")
    obstacles = np.zeros((rows, cols), dtype=bool)
    top = int(rng.integers(rows // 2 - 3, rows // 2 + 1))  # corridor rows top, top + 1
    obstacles[top - 1, :] = True
    obstacles[top + 2, :] = True
    doors: list[Cell] = []
    for lo, hi, wall_row in ((0, top - 1, top - 1), (top + 3, rows, top + 2)):
        parts = int(rng.integers(3, 5))
        cuts = _cuts(rng, cols, parts, 4)
        edges = [0, *[c + 1 for c in cuts]]
        ends = [*cuts, cols]
        for c in cuts:
            obstacles[lo:hi, c] = True
        for k, (c0, c1) in enumerate(zip(edges, ends, strict=True)):
            door = int(rng.integers(c0, c1 - 1))
            doors += [Cell(wall_row, door), Cell(wall_row, door + 1)]
            if k > 0 and rng.random() < 0.5:  # a door to the west neighbour
                doors.append(Cell(int(rng.integers(lo, hi)), c0 - 1))
            if hi - lo >= 9 and rng.random() < 0.5:  # split into a near and a far room
                split = int(rng.integers(lo + 4, hi - 4))
                obstacles[split, c0:c1] = True
                doors.append(Cell(split, int(rng.integers(c0, c1))))
    inside = rng.random((rows, cols)) < clutter
    inside[top : top + 2, :] = False
    obstacles |= inside
    for d in doors:
        obstacles[d] = False
    base = Cell(top, int(rng.integers(0, cols)))
    obstacles[top : top + 2, :] = False  # the corridor stays clear
    obstacles = _connect_to_base(obstacles, base)
    # The UAVs start on the free cells nearest the base (the base first), as a fleet takes off.
    dist = distance_from(obstacles, base)
    free = np.argwhere(~obstacles)
    order = np.lexsort((free[:, 1], free[:, 0], dist[free[:, 0], free[:, 1]]))
    starts = tuple(Cell(int(free[i, 0]), int(free[i, 1])) for i in order[:num_agents])
    return Scenario(name, obstacles, starts, base, max_steps)


def _paper(i: int) -> Scenario:
    rng = np.random.default_rng(SUITE_SEEDS["paper-20x20"] + i)
    return generate_scenario(rng, 20, 20, 0.1, 3, max_steps=500, name=f"paper-20x20-{i:03d}")


def _matlab(i: int) -> Scenario:
    if i == 0:
        return matlab_layout()
    rng = np.random.default_rng(SUITE_SEEDS["matlab-12x12"] + i)
    return generate_scenario(rng, 12, 12, 0.1, 3, max_steps=500, name=f"matlab-12x12-{i:03d}")


def _rooms(i: int) -> Scenario:
    rng = np.random.default_rng(SUITE_SEEDS["rooms-32x32"] + i)
    return rooms_scenario(rng, 32, 32, 5, max_steps=1000, name=f"rooms-32x32-{i:03d}")


def _large(i: int) -> Scenario:
    rng = np.random.default_rng(SUITE_SEEDS["large-64x64"] + i)
    return generate_scenario(
        rng, 64, 64, 0.1, 8, starts="base", max_steps=2000, name=f"large-64x64-{i:03d}"
    )


def _robust(i: int) -> Scenario:
    rng = np.random.default_rng(SUITE_SEEDS["robust-20x20"] + i)
    scn = generate_scenario(rng, 20, 20, 0.1, 3, max_steps=500, name=f"robust-20x20-{i:03d}")
    return scn.with_hidden(1.0, rng)  # every obstacle: the draw is fixed, nothing is left


def _small(i: int) -> Scenario:
    rng = np.random.default_rng(SUITE_SEEDS["small-8x10"] + i)
    return generate_scenario(
        rng, 8, 10, 0.1, 3, starts="base", max_steps=300, name=f"small-8x10-{i:03d}"
    )


#: name -> (number of maps, map i maker)
BUILTIN_SUITES: dict[str, tuple[int, Callable[[int], Scenario]]] = {
    "paper-20x20": (100, _paper),
    "matlab-12x12": (101, _matlab),
    "rooms-32x32": (50, _rooms),
    "large-64x64": (50, _large),
    "robust-20x20": (100, _robust),
    "small-8x10": (100, _small),
}


def builtin_suite(name: str, maps: int | None = None) -> list[Scenario]:
    """The first ``maps`` scenarios (all by default) of a built-in suite."""
    if name not in BUILTIN_SUITES:
        raise SuiteError(
            f"unknown built-in suite {name!r}; choose from {', '.join(BUILTIN_SUITES)}"
        )
    total, make = BUILTIN_SUITES[name]
    return [make(i) for i in range(total if maps is None else min(maps, total))]


def resolve_suite(text: str, maps: int | None = None) -> tuple[str, list[Scenario]]:
    """``(suite label, scenarios)`` from a built-in name or a suite/scenario JSON file; ``maps``
    keeps the first K. Raises :class:`SuiteError` or :class:`~uavfleet.core.ScenarioError`."""
    if maps is not None and maps < 1:
        raise SuiteError(f"--maps must be at least 1, got {maps}")
    if text in BUILTIN_SUITES:
        return text, builtin_suite(text, maps)
    path = Path(text)
    if not path.exists():
        raise SuiteError(
            f"suite {text!r} is neither a built-in suite ({', '.join(BUILTIN_SUITES)}) "
            "nor an existing suite file"
        )
    scenarios = load_suite(path)
    return path.stem, scenarios[:maps] if maps is not None else scenarios
