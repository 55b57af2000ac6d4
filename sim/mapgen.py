"""A spec's random maps (:meth:`uavfleet.core.scenario.RandomSpec.sample`), compiled: the same
maps from the same generator stream, every resetting environment in one call.

The core function stays the definition (a flight or evaluation tool draws with it); the simulator
draws a fresh map at every reset, where the core's Python BFS and numpy calls were most of a
reset. Tested against it draw by draw, generator state included (tests/sim/test_compiled_draws.py).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numba.typed
import numpy as np
import numpy.typing as npt
from numba import njit

from sim.draws import choice_without_replacement
from uavfleet.core.grid import Cell
from uavfleet.core.scenario import RandomSpec, Scenario, ScenarioError

#: Maps drawn before generate_scenario gives up (its own count).
_TRIES = 100


@njit(cache=True, nogil=True)
def _bfs(obst, rows, cols, src, mark, first, step, queue):  # type: ignore[no-untyped-def]
    """BFS over the free cells 4-connected to ``src`` whose ``mark`` is still -1: ``src`` gets
    ``first`` and each cell its parent's mark plus ``step`` (0: a component label, 1: BFS
    steps); the cells go in BFS order in ``queue``. Returns how many."""
    mark[src] = first
    queue[0] = src
    head, tail = 0, 1
    hw = rows * cols
    while head < tail:
        cell = queue[head]
        head += 1
        col = cell % cols
        for k in range(4):
            if k == 0:
                n = cell - cols
            elif k == 1:
                n = cell + cols
            elif k == 2:
                n = cell - 1 if col > 0 else -1
            else:
                n = cell + 1 if col < cols - 1 else -1
            if 0 <= n < hw and not obst[n] and mark[n] < 0:
                mark[n] = mark[cell] + step
                queue[tail] = n
                tail += 1
    return tail


@njit(cache=True, nogil=True)
def _keep_largest(obst, rows, cols, label, queue):  # type: ignore[no-untyped-def]
    """``core.scenario._keep_largest_component`` on the flat map ``obst``, in place: the free
    cells outside the largest component (the first found of equal ones, labelling from the
    first free cell in row-major order) become obstacles. Returns the cells kept free."""
    hw = rows * cols
    left = 0
    for c in range(hw):
        label[c] = -1
        left += not obst[c]
    best, best_size, k, seed = -1, 0, 0, 0
    while left > best_size:  # stop once the best outweighs every cell not yet labelled
        while obst[seed] or label[seed] >= 0:
            seed += 1
        size = _bfs(obst, rows, cols, seed, label, k, 0, queue)
        if size > best_size:
            best, best_size = k, size
        left -= size
        k += 1
    for c in range(hw):
        obst[c] = label[c] != best
    return best_size


@njit(cache=True, nogil=True)
def _draw_one(g, rows, cols, min_rows, min_cols, density, n_agents, near_base, grid, starts, area):  # type: ignore[no-untyped-def]
    """``RandomSpec.sample`` into ``grid bool [H, W]`` (padded with obstacles), ``starts [N + 1]``
    (the base, then the UAVs: flat cells of the padded grid) and ``area [2]``; False when no map
    of the tries holds the fleet."""
    r, c = rows, cols
    if min_rows > 0:
        r = g.integers(min_rows, rows + 1)
        c = g.integers(min_cols, cols + 1)
    area[0] = r
    area[1] = c
    hw = r * c
    obst = np.empty(hw, dtype=np.bool_)
    label = np.empty(hw, dtype=np.int64)
    queue = np.empty(hw, dtype=np.int64)
    n_free = 0
    for _ in range(_TRIES):
        full = True
        for k in range(hw):
            o = g.random() < density
            obst[k] = o
            full = full and o
        if full:
            continue
        n_free = _keep_largest(obst, r, c, label, queue)
        if n_free >= n_agents + 1:
            break
    if n_free < n_agents + 1:
        return False
    free = np.flatnonzero(~obst)
    picked = np.empty(n_agents + 1, dtype=np.int64)
    if not near_base:  # distinct random free cells, the base first
        picks = choice_without_replacement(g, n_free, n_agents + 1)
        for i in range(n_agents + 1):
            picked[i] = free[picks[i]]
    else:  # the UAVs on the free cells nearest the base, ties in random order
        picked[0] = free[g.integers(0, n_free)]
        label[: r * c] = -1
        _bfs(obst, r, c, picked[0], label, 0, 1, queue)
        rand = np.empty(n_free)
        for k in range(n_free):
            rand[k] = g.random()
        by_rand = np.argsort(rand, kind="mergesort")  # lexsort((rand, dist)), stable
        order = by_rand[np.argsort(label[free[by_rand]], kind="mergesort")]
        for i in range(n_agents):
            picked[i + 1] = free[order[i]]
    width = grid.shape[1]
    grid[:, :] = True
    for k in range(hw):
        grid[k // c, k % c] = obst[k]
    for i in range(n_agents + 1):
        starts[i] = (picked[i] // c) * width + picked[i] % c
    return True


@njit(cache=True, nogil=True)
def draw_maps(
    gens,
    gen_index,
    rows,
    cols,
    min_rows,
    min_cols,
    density,
    n_agents,
    near_base,
    grids,
    starts,
    areas,
):  # type: ignore[no-untyped-def]
    """Map ``k`` from generator ``gens[gen_index[k]]`` into ``grids[k]``, ``starts[k]`` and
    ``areas[k]``, in order; returns the first k whose draw failed, or -1."""
    for k in range(gen_index.shape[0]):
        ok = _draw_one(
            gens[gen_index[k]], rows, cols, min_rows, min_cols, density, n_agents, near_base,
            grids[k], starts[k], areas[k],
        )  # fmt: skip
        if not ok:
            return k
    return -1


def sample_many(
    spec: RandomSpec,
    name: str,
    rngs: Sequence[np.random.Generator],
    typed: Any = None,
    index: npt.NDArray[np.int64] | None = None,
) -> list[Scenario]:
    """``[spec.sample(rng, name) for rng in rngs]`` in one compiled call (``typed, index``: when
    the caller keeps one, a numba typed list with ``typed[index[k]]`` being ``rngs[k]``)."""
    if not (0.0 <= spec.density < 1.0 and spec.rows >= 1 and spec.cols >= 1):
        return [spec.sample(rng, name) for rng in rngs]  # the core's own error
    if typed is None or index is None:
        typed, index = numba.typed.List(rngs), np.arange(len(rngs))
    height, width = spec.grid_shape
    count, n = len(rngs), spec.num_agents
    grids = np.empty((count, height, width), dtype=bool)
    cells = np.empty((count, n + 1), dtype=np.int64)
    areas = np.empty((count, 2), dtype=np.int64)
    low = spec.min_size or (0, 0)
    failed = draw_maps(
        typed, np.asarray(index, dtype=np.int64), spec.rows, spec.cols, low[0], low[1],
        spec.density, n, spec.starts == "base", grids, cells, areas,
    )  # fmt: skip
    if failed >= 0:
        rows, cols = (int(x) for x in areas[failed])
        raise ScenarioError(
            f"cannot place {n} agents on a {rows}x{cols} map with density {spec.density}"
        )
    out = []
    for k in range(count):
        rc = [Cell(*divmod(int(x), width)) for x in cells[k]]
        area = (int(areas[k, 0]), int(areas[k, 1]))
        # padding keeps the drawn size as the area unless it pads nothing (Scenario.padded)
        padded = spec.pad is not None and area != (height, width)
        out.append(
            Scenario._valid_by_construction(
                name,
                grids[k],
                tuple(rc[1:]),
                rc[0],
                spec.max_steps,
                None,
                area if padded else None,
            )
        )
    return out
