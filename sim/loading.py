"""Compiled reset of environments (``World.load``): the map tables, a fresh episode state, the
obstacles hidden this episode, what the start cells sense, the reachable sets and the losses, for
every resetting environment in one call.

The random draws are numpy's own algorithms on each environment's generator, in the order the
numpy code drew them (hidden obstacles, then who is lost and when), so a seed still gives the same
episodes: :func:`uavfleet.core.scenario.Scenario.with_hidden`,
:func:`uavfleet.core.faults.draw_losses` and :func:`~uavfleet.core.faults.survivor_lower_bound`
are the definitions, tested against these (tests/sim/test_compiled_draws.py).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from sim.draws import choice_without_replacement
from sim.kernels import EXPLORING, load_reach, map_tables, sense_into, update_phases


@njit(cache=True, nogil=True)
def hide_obstacles(g, declared, area_rows, area_cols, width, share):  # type: ignore[no-untyped-def]
    """``Scenario.with_hidden`` on the flat ``declared`` layer, in place: ``round(share * K)`` of
    its K obstacles inside the area (rows x cols from the north-west corner) become hidden,
    drawn as ``rng.choice(candidates, count, replace=False)`` (no draw when all are)."""
    n_cand = 0
    cand = np.empty(declared.shape[0], dtype=np.int64)
    for c in range(declared.shape[0]):
        if declared[c] and c // width < area_rows and c % width < area_cols:
            cand[n_cand] = c
            n_cand += 1
    count = np.int64(np.rint(share * n_cand))  # Python's round: half to even
    if count == n_cand:
        for k in range(n_cand):
            declared[cand[k]] = False
    else:
        for k in choice_without_replacement(g, n_cand, count):
            declared[cand[k]] = False


@njit(cache=True, nogil=True)
def draw_losses(g, out, lose, lower_bound, window_lo, window_hi):  # type: ignore[no-untyped-def]
    """``core.faults.draw_losses`` into ``out int64 [N]`` (-1 for the survivors)."""
    out[:] = -1
    if lose == 0:
        return
    lo = max(1, np.int64(np.ceil(window_lo * lower_bound)))
    hi = max(lo, np.int64(np.floor(window_hi * lower_bound)))
    who = g.permutation(out.shape[0])[:lose]
    steps = g.integers(lo, hi + 1, size=lose)
    for k in range(lose):
        out[who[k]] = steps[k]


@njit(cache=True, nogil=True)
def survivor_lower_bound(free_cells, loss_steps):  # type: ignore[no-untyped-def]
    """``core.faults.survivor_lower_bound``: the smallest T with ``(N - K) * T + sum(min(T,
    t_k)) >= F - N``, by bisection."""
    n = loss_steps.shape[0]
    need = free_cells - n
    if need <= 0:
        return 0
    survivors = 0
    for k in range(n):
        survivors += loss_steps[k] < 0
    if survivors == n:
        return -(-need // n)
    lo, hi = 0, need
    while lo < hi:
        t = (lo + hi) // 2
        covered = survivors * t
        for k in range(n):
            if loss_steps[k] >= 0:
                covered += min(t, loss_steps[k])
        if covered >= need:
            hi = t
        else:
            lo = t + 1
    return lo


@njit(cache=True, nogil=True)
def load_envs(  # type: ignore[no-untyped-def]
    envs,  # int64 [k] the environments to load
    gens,  # numba typed list of generators: env envs[k] draws from gens[gen_index[k]]
    gen_index,  # int64 [k]
    grids,  # bool [k, H, W] the true obstacles of each one's map
    declared_in,  # bool [k, H, W] the scenario's declared obstacles
    areas,  # int64 [k, 2] rows and cols of the area (the rest is padding, never hidden)
    cells,  # int64 [k, N + 1] the base, then the start cells (flat)
    steps_in,  # int64 [k] step budgets
    hidden_share,
    radius,
    lose,
    window_lo,
    window_hi,
    margin,
    per_agent,
    holder,
    truth,  # bool [B, HW] the world's obstacles, flat (updated)
    free,
    base_rc,
    base_flat,
    max_steps,
    nbr,
    dist_home,
    home_action,
    free_count,
    lower_bound,
    survivor_lb,
    declared,
    sensing,
    lost_at,
    pos,
    pos_rc,
    phase,
    t,
    explored,
    visits,
    lfusion,
    left,
    known,
    reach,
    alive,
    present,
    gt_explored,
    gt_left,
    visited_by,
    owner,
    makespan,
    illegal_count,
    returns,
    queue_cell,
    queue_count,
    obs_stale,
    sensed,
    changed,
    synced,
):
    """Put map ``k`` into environment ``envs[k]`` and start its episode, as documented in
    ``World.load``; the world's arrays are updated in place."""
    n_agents = pos.shape[1]
    n_copies = explored.shape[1]
    height, width = grids.shape[1], grids.shape[2]
    hw = height * width
    queue = np.zeros(hw, dtype=np.int64)
    seen = np.zeros(hw, dtype=np.int64)
    arrived = np.empty(n_agents, dtype=np.bool_)
    for k in range(envs.shape[0]):
        b = envs[k]
        grid = grids[k]
        n_free = 0
        for c in range(hw):
            o = grid[c // width, c % width]
            truth[b, c] = o
            free[b, c] = not o
            declared[b, c] = declared_in[k, c // width, c % width]
            n_free += not o
        base = cells[k, 0]
        base_flat[b] = base
        base_rc[b, 0] = base // width
        base_rc[b, 1] = base % width
        max_steps[b] = steps_in[k]
        map_tables(grid, base, nbr[b], dist_home[b], home_action[b])
        free_count[b] = n_free
        lower_bound[b] = max(0, -(-(n_free - n_agents) // n_agents))
        # a fresh episode: start cells count as visited in every copy
        t[b] = 0
        explored[b] = False
        visits[b] = 0
        lfusion[b] = 0
        visited_by[b] = 0
        owner[b] = -1
        if per_agent:
            gt_explored[b] = False
        for i in range(n_agents):
            cell = cells[k, i + 1]
            pos[b, i] = cell
            pos_rc[b, i, 0] = cell // width
            pos_rc[b, i, 1] = cell % width
            phase[b, i] = EXPLORING
            for m in range(n_copies):
                explored[b, m, cell] = True
                visits[b, m, i, cell] = 1
                lfusion[b, m, cell] += 1
            gt_explored[b, cell] = True
            visited_by[b, cell] |= np.int64(1) << i
            owner[b, cell] = i
        illegal_count[b] = 0
        returns[b] = 0.0
        queue_cell[b] = -1
        queue_count[b] = 0
        obs_stale[b] = True
        sensed[b] = False
        changed[b] = -1  # every copy starts the same: nothing to send in a snapshot yet
        synced[b] = 0
        g = gens[gen_index[k]]
        if hidden_share > 0.0:
            hide_obstacles(g, declared[b], areas[k, 0], areas[k, 1], width, hidden_share)
        # what every copy knows at take-off: the declared obstacles and what the starts sense
        hidden = False
        for c in range(hw):
            hidden = hidden or (truth[b, c] and not declared[b, c])
        sensing[b] = hidden
        known[b] = False
        reach[b] = False
        for c in range(hw):
            known[b, 0, c] = declared[b, c]
        if hidden:  # core.sensing.sense, compiled; nothing reachable yet
            for i in range(n_agents):
                sense_into(
                    b, 0, pos[b, i], truth, radius, known, reach, explored, left, base, width,
                    queue, seen, 1,
                )  # fmt: skip
        for m in range(1, n_copies):
            known[b, m] = known[b, 0]
        load_reach(b, known, reach, explored, left, base, width)
        gt_left[b] = n_free - n_agents
        draw_losses(g, lost_at[b], lose, lower_bound[b], window_lo, window_hi)
        survivor_lb[b] = survivor_lower_bound(n_free, lost_at[b])
        alive[b] = True
        present[b] = True
        makespan[b] = 0 if gt_left[b] == 0 else -1
        update_phases(
            b, pos, phase, t, max_steps, dist_home, base_flat, left, holder, margin, arrived, alive
        )
