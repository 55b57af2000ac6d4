"""Compiled (numba) kernels for the world's step: the rules of docs/simulator.md, once.

The arrays are the :class:`sim.world.World`'s own, shaped ``[B, ...]`` with flat cells; these
loops over environments and agents run as machine code, so one env (B = 1) pays microseconds and
a batch pays per agent-step, not per numpy call. Only the world calls them.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from uavfleet.core.observation import VISIT_NORM

EXPLORING, RETURNING, DONE = 0, 1, 2
VISIT_MAX = 65535
VISIT_CAP = int(VISIT_NORM)  # visits at which the visitation channel reads 1
# What changed at a noted cell (bits of World._dirty_mark): its explored or known-obstacle bit
# (channels 0 and 3, the frontier around it), its visit count (channel 5).
OBS_MAP, OBS_VISITS = 1, 2

# Indices into the reward weight vector (World builds it from RewardConfig in this order).
W_NEW, W_FRONTIER, W_REVISIT, W_ILLEGAL, W_LAZY, W_COMPLETION, W_HOME, W_LAMBDA = range(8)
W_MAKESPAN = 8


@njit(cache=True, nogil=True)
def _nearest_unexplored(src, explored, nbr, queue, dist, seen, stamp, limit):  # type: ignore[no-untyped-def]
    """BFS distance from ``src`` to the nearest unexplored free cell, or -1 if there is none
    within ``limit`` steps. ``nbr`` only leads to free cells, so the BFS walks free space;
    ``seen`` cells carry ``stamp`` (a fresh number per call, so nothing needs clearing)."""
    if not explored[src]:
        return 0
    if limit <= 0:
        return -1
    seen[src] = stamp
    queue[0] = src
    dist[0] = 0
    head, tail = 0, 1
    while head < tail:
        c = queue[head]
        d = dist[head]
        head += 1
        if d + 1 > limit:
            return -1
        for a in range(1, 5):
            n = nbr[c, a]
            if n < 0 or seen[n] == stamp:
                continue
            if not explored[n]:
                return d + 1
            seen[n] = stamp
            queue[tail] = n
            dist[tail] = d + 1
            tail += 1
    return -1


@njit(cache=True, nogil=True)
def update_phases(  # type: ignore[no-untyped-def]
    b, pos, phase, t, max_steps, dist_home, base_flat, left, holder, margin, arrived, alive
):
    """EXPLORING -> RETURNING (own map full, or steps left <= way home + margin), then
    RETURNING -> DONE on the base cell; ``arrived[i]`` marks agents that became DONE. A lost
    UAV (``alive`` False) keeps its phase."""
    n_agents = pos.shape[1]
    steps_left = max_steps[b] - t[b]
    for i in range(n_agents):
        arrived[i] = False
        if not alive[b, i]:
            continue
        if phase[b, i] == EXPLORING:
            if left[b, holder[i]] == 0 or steps_left <= dist_home[b, pos[b, i]] + margin:
                phase[b, i] = RETURNING
    for i in range(n_agents):
        if alive[b, i] and phase[b, i] == RETURNING and pos[b, i] == base_flat[b]:
            phase[b, i] = DONE
            arrived[i] = True


@njit(cache=True, nogil=True)
def action_masks(pos, phase, nbr, base_flat, alive, present, out):  # type: ignore[no-untyped-def]
    """``out bool [B, N, 5]``: WAIT always; a move unless off grid / obstacle / onto a cell
    another UAV occupies (base exempt; a lost UAV whose lease lapsed occupies nothing); DONE and
    lost agents WAIT only. ``nbr`` is the truth, which a sense radius >= 1 has shown the UAV
    around its own cell."""
    n_envs, n_agents = pos.shape
    for b in range(n_envs):
        for i in range(n_agents):
            out[b, i, 0] = True
            for a in range(1, 5):
                tgt = nbr[b, pos[b, i], a]
                ok = tgt >= 0 and phase[b, i] != DONE and alive[b, i]
                if ok and tgt != base_flat[b]:
                    for j in range(n_agents):
                        if j != i and present[b, j] and pos[b, j] == tgt:
                            ok = False
                            break
                out[b, i, a] = ok


@njit(cache=True, nogil=True)
def deliver(b, r, s, c, cnt, explored, visits, lfusion, left):  # type: ignore[no-untyped-def]
    """Merge sender ``s``'s one-cell delta (cell ``c``, counter ``cnt``) into copy ``r``: the
    same merge as :func:`merge_cells` restricted to one cell and one counter (what the delta
    sensed is merged by :func:`sense_into`)."""
    if not explored[b, r, c]:
        explored[b, r, c] = True
        left[b, r] -= 1
    cur = np.int64(visits[b, r, s, c])
    if cur < cnt:
        lfusion[b, r, c] += cnt - cur
        visits[b, r, s, c] = cnt


@njit(cache=True, nogil=True)
def _may_split(b, m, x, reach, w, hw):  # type: ignore[no-untyped-def]
    """Whether taking cell ``x`` out of copy ``m``'s reachable set may cut it in two: its
    reachable 4-neighbours do not all lie on one run of reachable cells around it (the 8-ring;
    consecutive ring cells are 4-adjacent). One run: any path through ``x`` goes around it."""
    h = hw // w
    r0 = x // w
    c0 = x % w
    d_row = (-1, -1, 0, 1, 1, 1, 0, -1)  # N, NE, E, SE, S, SW, W, NW
    d_col = (0, 1, 1, 1, 0, -1, -1, -1)
    ring = np.zeros(8, dtype=np.bool_)
    for k in range(8):
        rr = r0 + d_row[k]
        cc = c0 + d_col[k]
        ring[k] = 0 <= rr < h and 0 <= cc < w and reach[b, m, rr * w + cc]
    runs = 0  # runs holding a 4-neighbour
    for k in range(8):
        if ring[k] and not ring[(k + 7) % 8]:  # a run starts at k
            orth = False
            j = k
            while ring[j % 8] and j < k + 8:
                orth = orth or (j % 2 == 0)
                j += 1
            if orth:
                runs += 1
    if runs == 0:  # no run start: the whole ring is reachable (one run) or none of it
        return False
    return runs > 1


@njit(cache=True, nogil=True)
def _recount_reach(b, m, known, reach, explored, left, base, w, queue, seen, stamp):  # type: ignore[no-untyped-def]
    """Copy ``m``'s reachable set again by BFS from the base over cells it does not know as
    obstacles; unexplored cells that drop out leave its ``left`` count."""
    hw = known.shape[2]
    h = hw // w
    seen[base] = stamp
    queue[0] = base
    head, tail = 0, 1
    while head < tail:
        cell = queue[head]
        head += 1
        r0 = cell // w
        c0 = cell % w
        for k in range(4):
            if k == 0:
                if r0 == 0:
                    continue
                n = cell - w
            elif k == 1:
                if r0 == h - 1:
                    continue
                n = cell + w
            elif k == 2:
                if c0 == 0:
                    continue
                n = cell - 1
            else:
                if c0 == w - 1:
                    continue
                n = cell + 1
            if seen[n] != stamp and not known[b, m, n]:
                seen[n] = stamp
                queue[tail] = n
                tail += 1
    for cell in range(hw):
        if reach[b, m, cell] and seen[cell] != stamp:
            reach[b, m, cell] = False
            if not explored[b, m, cell]:
                left[b, m] -= 1


@njit(cache=True, nogil=True)
def load_reach(b, known, reach, explored, left, base, w):  # type: ignore[no-untyped-def]
    """At load, when every copy knows the same: copy 0's reachable set by BFS from the base
    (:func:`uavfleet.core.sensing.reachable`, compiled), given to every copy, and each copy's
    ``left`` = its reachable unexplored cells."""
    hw = known.shape[2]
    for c in range(hw):
        reach[b, 0, c] = not known[b, 0, c]
    queue = np.empty(hw, dtype=np.int64)
    seen = np.zeros(hw, dtype=np.int64)
    _recount_reach(b, 0, known, reach, explored, left, base, w, queue, seen, 1)
    count = 0
    for c in range(hw):
        count += reach[b, 0, c] and not explored[b, 0, c]
    for m in range(reach.shape[1]):
        reach[b, m] = reach[b, 0]
        left[b, m] = count


@njit(cache=True, nogil=True)
def learn_obstacle(b, m, x, known, reach, explored, left, base, w, queue, seen, stamp):  # type: ignore[no-untyped-def]
    """Copy ``m`` learns that cell ``x`` is an obstacle (OR into its known layer); its reachable
    set and ``left`` count follow. Returns the next free BFS stamp."""
    if known[b, m, x]:
        return stamp
    known[b, m, x] = True
    if reach[b, m, x]:
        reach[b, m, x] = False
        left[b, m] -= 1  # an obstacle is never explored
        if _may_split(b, m, x, reach, w, known.shape[2]):
            stamp += 1
            _recount_reach(b, m, known, reach, explored, left, base, w, queue, seen, stamp)
    return stamp


@njit(cache=True, nogil=True)
def sense_into(  # type: ignore[no-untyped-def]
    b, m, c, truth, radius, known, reach, explored, left, base, w, queue, seen, stamp,
    mark=None, cells=None, count=None, changed=None, now=0,
):  # fmt: skip
    """Copy ``m`` learns the obstacles of ``truth`` within Chebyshev ``radius`` of cell ``c``
    (:func:`uavfleet.core.sensing.sense`, compiled); with ``mark, cells, count`` (the world's
    change notes) it notes each cell it learns, and stamps it ``now`` in ``changed``. Returns the
    next free BFS stamp."""
    hw = truth.shape[1]
    h = hw // w
    r0 = c // w
    c0 = c % w
    for rr in range(max(0, r0 - radius), min(h, r0 + radius + 1)):
        for cc in range(max(0, c0 - radius), min(w, c0 + radius + 1)):
            x = rr * w + cc
            if truth[b, x] and not known[b, m, x]:
                if mark is not None:
                    _touch(b, m, x, OBS_MAP, mark, cells, count)
                    changed[b, m, x] = now
                stamp = learn_obstacle(
                    b, m, x, known, reach, explored, left, base, w, queue, seen, stamp
                )
    return stamp


@njit(cache=True, nogil=True, inline="always")
def _touch(b, m, c, kind, mark, cells, count):  # type: ignore[no-untyped-def]
    """Note that cell ``c`` of copy ``m`` changed (``kind``: what of it, OBS_MAP and/or
    OBS_VISITS), listed once until the observations catch up."""
    if mark[b, m, c] == 0:
        cells[b, m, count[b, m]] = c
        count[b, m] += 1
    mark[b, m, c] |= kind


@njit(cache=True, nogil=True, inline="always")
def _touch_visit(b, m, c, was_explored, l_prev, explored, lfusion, mark, cells, count):  # type: ignore[no-untyped-def]
    """Note what a visit or a delta changed at cell ``c`` of copy ``m`` that an observation
    shows: its explored bit, or its visit count below the visitation channel's cap."""
    kind = 0
    if explored[b, m, c] != was_explored:
        kind |= OBS_MAP
    if min(l_prev, VISIT_CAP) != min(lfusion[b, m, c], VISIT_CAP):
        kind |= OBS_VISITS
    if kind:
        _touch(b, m, c, kind, mark, cells, count)


@njit(cache=True, nogil=True)
def merge_cells(  # type: ignore[no-untyped-def]
    b, d, cells, count, src_explored, src_visits, src_known, explored, visits, lfusion, left,
    known, reach, base, w, queue, seen, stamp, mark, notes, n_notes, changed, now,
):  # fmt: skip
    """Merge a sender's map at cells ``cells[:count]`` (their ``src_explored [K]``,
    ``src_visits [N, K]``, ``src_known [K]``) into copy ``d`` of env ``b``:
    :meth:`uavfleet.core.fusion.FusionMap.merge` (OR / element-wise max / OR) on those cells,
    keeping ``lfusion``, ``left`` and the reachable set in step, noting what changed for the
    observations and stamping it ``now`` in ``changed``. Every cell listed is the whole merge
    (tests/sim/test_kernel_merge.py); the step lists only the cells the sender changed since its
    last snapshot reached ``d``, where the rest merges to nothing. Returns the next BFS stamp.

    The obstacles last, so a reachable set cut by one sees the whole merged explored layer (an
    explored cell was flown, so it stays reachable: no order of the layers counts a cell out
    twice)."""
    newly = 0
    for k in range(count):
        c = cells[k]
        kind = 0
        if src_explored[k] and not explored[b, d, c]:
            explored[b, d, c] = True
            newly += 1
            kind = OBS_MAP
        l_prev = lfusion[b, d, c]
        for a in range(src_visits.shape[0]):
            v = np.int64(src_visits[a, k])
            cur = np.int64(visits[b, d, a, c])
            if v > cur:
                lfusion[b, d, c] += v - cur
                visits[b, d, a, c] = v
        if lfusion[b, d, c] != l_prev:
            changed[b, d, c] = now
            if l_prev < VISIT_CAP:
                kind |= OBS_VISITS
        if kind:
            changed[b, d, c] = now
            _touch(b, d, c, kind, mark, notes, n_notes)
    left[b, d] -= newly
    for k in range(count):
        c = cells[k]
        if src_known[k] and not known[b, d, c]:
            changed[b, d, c] = now
            _touch(b, d, c, OBS_MAP, mark, notes, n_notes)
            stamp = learn_obstacle(
                b, d, c, known, reach, explored, left, base, w, queue, seen, stamp
            )
    return stamp


@njit(cache=True, nogil=True)
def _snapshot_cells(b, s, since, changed, explored, visits, known, cells, src_ex, src_vis, src_kn):  # type: ignore[no-untyped-def]
    """The cells of copy ``s`` changed at step ``since`` or later, with their content now (before
    this step's snapshot merges), into ``cells`` and ``src_*``; returns how many."""
    count = 0
    for c in range(changed.shape[2]):
        if changed[b, s, c] >= since:
            cells[count] = c
            src_ex[count] = explored[b, s, c]
            src_kn[count] = known[b, s, c]
            for a in range(visits.shape[2]):
                src_vis[a, count] = visits[b, s, a, c]
            count += 1
    return count


@njit(cache=True, nogil=True)
def step(  # type: ignore[no-untyped-def]
    act,  # int64 [B, N] policy actions
    pos,  # int64 [B, N] flat cells (updated)
    phase,  # int8 [B, N] (updated)
    t,  # int64 [B] (updated)
    max_steps,
    nbr,  # int16 or int32 [B, HW, 5]
    home_action,  # int8 [B, HW]
    base_flat,
    dist_home,  # int32 [B, HW]
    explored,  # bool [B, M, HW]
    visits,  # uint16 [B, M, N, HW]
    lfusion,  # int32 [B, M, HW]
    left,  # int64 [B, M]
    gt_explored,  # bool [B, HW] (a view of explored[:, 0] with a shared map)
    gt_left,  # int64 [B]
    visited_by,  # int64 [B, HW]
    owner,  # int16 [B, HW]
    makespan,  # int64 [B]
    illegal_count,  # int64 [B, N]
    holder,  # int64 [N]
    per_agent,
    auto_return,
    margin,
    weights,  # float64 [8]
    lost,  # bool [B, N, N] this step's lost deltas (sender, receiver)
    snap_keep,  # bool [B, N, N] snapshots delivered this step
    queue_cell,  # int64 [B, K, N, N]
    queue_count,  # uint16 [B, K, N, N]
    delay,
    rewards,  # float32 [B, N] out
    illegal_out,  # bool [B, N] out
    new_out,  # bool [B, N] out
    applied,  # int64 [B, N] out
    terminated,  # bool [B] out
    truncated,  # bool [B] out
    pos_rc,  # int64 [B, N, 2] (row, col) of pos (updated)
    coverage,  # float32 [B] out: ground-truth coverage
    free_count,  # int64 [B]
    width,  # W, for pos_rc
    returns,  # float64 [B, N] episode returns so far (updated)
    truth,  # bool [B, HW] true obstacles
    known,  # bool [B, M, HW] obstacles each map copy knows (updated)
    reach,  # bool [B, M, HW] cells reachable over ~known from the base (updated)
    sensing,  # bool [B] the map has hidden obstacles (else nothing new is ever sensed)
    radius,  # Chebyshev sense radius
    lost_at,  # int64 [B, N] step at which each UAV is lost, -1 never
    alive,  # bool [B, N] (updated)
    present,  # bool [B, N] shown to teammates: alive, or lost less than a lease ago (updated)
    lease,  # steps between a loss and its teammates learning of it
    dirty_mark,  # uint8 [B, M, HW] what changed at each cell since the last observation
    dirty_cells,  # int32 [B, M, HW] those cells, in the first dirty_count[b, m] entries
    dirty_count,  # int64 [B, M]
    sensed,  # bool [B, M, HW] cells each copy sensed around this episode: sensing them again
    # learns nothing (known only grows), so it is skipped (updated)
    changed,  # int32 [B, M, HW] step at which each copy's cell last changed, -1 never (updated)
    synced,  # int64 [B, N, N] step of the last snapshot s -> d that arrived (updated)
):
    """One step of every environment; False (and nothing changed) if an action is not 0..4."""
    n_envs, n_agents = pos.shape
    for b in range(n_envs):
        for i in range(n_agents):
            if act[b, i] < 0 or act[b, i] > 4:
                return False
    hw = nbr.shape[1]
    queue = np.empty(hw, dtype=np.int64)
    dist = np.empty(hw, dtype=np.int64)
    seen = np.zeros(hw, dtype=np.int64)
    stamp = 0
    target = np.empty(n_agents, dtype=np.int64)
    moving = np.empty(n_agents, dtype=np.bool_)
    by_policy = np.empty(n_agents, dtype=np.bool_)
    exploring0 = np.empty(n_agents, dtype=np.bool_)
    bonus = np.empty(n_agents, dtype=np.bool_)
    moved = np.empty(n_agents, dtype=np.bool_)
    r = np.empty(n_agents, dtype=np.float64)
    arrived = np.empty(n_agents, dtype=np.bool_)
    # a snapshot step's content of each sender at the cells it changed since it last got through
    # (per-agent copies only: no scratch to allocate for one shared map)
    senders = n_agents if per_agent else 0
    snap_count = np.zeros(senders, dtype=np.int64)
    snap_cells = np.empty((senders, hw), dtype=np.int64)
    snap_ex = np.empty((senders, hw), dtype=np.bool_)
    snap_kn = np.empty((senders, hw), dtype=np.bool_)
    snap_vis = np.empty((senders, n_agents, hw), dtype=np.uint16)
    for b in range(n_envs):
        base = base_flat[b]
        # 0. losses: a UAV lost at step k does not move from step k on
        for i in range(n_agents):
            if alive[b, i] and lost_at[b, i] >= 0 and t[b] + 1 >= lost_at[b, i]:
                alive[b, i] = False
        # 1. overrides: DONE and lost UAVs wait, auto-return flies the BFS step home
        for i in range(n_agents):
            ph = phase[b, i]
            exploring0[i] = ph == EXPLORING and alive[b, i]
            a = act[b, i]
            by_policy[i] = True
            if ph == DONE or not alive[b, i]:
                a = 0
                by_policy[i] = False
            elif ph == RETURNING and auto_return:
                a = home_action[b, pos[b, i]]
                by_policy[i] = False
            applied[b, i] = a
            moving[i] = a != 0
            target[i] = nbr[b, pos[b, i], a] if a != 0 else pos[b, i]
        # 2. legality
        for i in range(n_agents):
            bad = False
            if moving[i]:
                tgt = target[i]
                if tgt < 0:
                    bad = True
                elif tgt != base_flat[b]:
                    for j in range(n_agents):
                        if j == i or not present[b, j]:
                            continue
                        if pos[b, j] == tgt:
                            bad = True
                            break
                        if moving[j] and target[j] == tgt:
                            # Two autopilot moves (flying home) into one cell: the lower id goes
                            # first, as a claim tie-break would; otherwise both would retry the
                            # same BFS step forever. Any other same-cell pair is refused.
                            if by_policy[i] or by_policy[j] or j < i:
                                bad = True
                                break
            illegal_out[b, i] = bad
            moved[i] = moving[i] and not bad
            if bad:
                illegal_count[b, i] += 1
        # 3. frontier approach, on each agent's map before the step
        for i in range(n_agents):
            bonus[i] = False
            if weights[W_FRONTIER] != 0.0 and moved[i] and exploring0[i]:
                m = holder[i]
                if left[b, m] > 0:
                    stamp += 1
                    d_old = _nearest_unexplored(
                        pos[b, i], explored[b, m], nbr[b], queue, dist, seen, stamp, hw
                    )
                    # the move earns the bonus iff the new cell is at most d_old - 1 away
                    stamp += 1
                    d_new = _nearest_unexplored(
                        target[i], explored[b, m], nbr[b], queue, dist, seen, stamp, d_old - 1
                    )
                    bonus[i] = d_old > 0 and d_new >= 0
        # 4. moves and maps, in agent order
        for i in range(n_agents):
            r[i] = 0.0
            new_out[b, i] = False
            if not moved[i]:
                continue
            c = target[i]
            pos[b, i] = c
            pos_rc[b, i, 0] = c // width
            pos_rc[b, i, 1] = c % width
            m = holder[i]
            changed[b, m, c] = t[b] + 1
            l_prev = lfusion[b, m, c]
            was_explored = explored[b, m, c]
            if not was_explored:
                explored[b, m, c] = True
                left[b, m] -= 1
                new_out[b, i] = True
                r[i] += weights[W_NEW]
            else:
                r[i] += weights[W_REVISIT]
            r[i] -= weights[W_LAMBDA] * l_prev
            if visits[b, m, i, c] < VISIT_MAX:
                visits[b, m, i, c] += 1
                lfusion[b, m, c] += 1
            _touch_visit(
                b, m, c, was_explored, l_prev, explored, lfusion, dirty_mark, dirty_cells,
                dirty_count,
            )  # fmt: skip
            if per_agent:
                if not gt_explored[b, c]:
                    gt_explored[b, c] = True
                    gt_left[b] -= 1
                    owner[b, c] = i
            elif new_out[b, i]:
                owner[b, c] = i
                gt_left[b] -= 1
            visited_by[b, c] |= np.int64(1) << i
            if sensing[b] and not sensed[b, m, c]:
                sensed[b, m, c] = True
                stamp = sense_into(
                    b, m, c, truth, radius, known, reach, explored, left, base, width, queue,
                    seen, stamp, dirty_mark, dirty_cells, dirty_count, changed, t[b] + 1,
                )  # fmt: skip
        t[b] += 1
        # 5. communication (per-agent copies)
        if per_agent:
            slot = 0
            if delay > 0:
                slot = t[b] % delay
            for s in range(n_agents):
                for d in range(n_agents):
                    if s == d:
                        continue
                    c = -1
                    cnt = 0
                    if moved[s] and not lost[b, s, d]:
                        c = pos[b, s]
                        cnt = visits[b, s, s, c]
                    if delay > 0:
                        due = queue_cell[b, slot, s, d]
                        due_cnt = queue_count[b, slot, s, d]
                        queue_cell[b, slot, s, d] = c
                        queue_count[b, slot, s, d] = cnt
                        c, cnt = due, due_cnt
                    if c >= 0 and alive[b, d]:
                        was_explored = explored[b, d, c]
                        l_prev = lfusion[b, d, c]
                        deliver(b, d, s, c, cnt, explored, visits, lfusion, left)
                        changed[b, d, c] = t[b]
                        _touch_visit(
                            b, d, c, was_explored, l_prev, explored, lfusion, dirty_mark,
                            dirty_cells, dirty_count,
                        )  # fmt: skip
                        # the delta carries what its sender sensed on entering c
                        if sensing[b] and not sensed[b, d, c]:
                            sensed[b, d, c] = True
                            stamp = sense_into(
                                b, d, c, truth, radius, known, reach, explored, left, base,
                                width, queue, seen, stamp, dirty_mark, dirty_cells, dirty_count,
                                changed, t[b],
                            )  # fmt: skip
            any_snap = False
            for s in range(n_agents):
                for d in range(n_agents):
                    any_snap = any_snap or snap_keep[b, s, d]
            if any_snap:
                # Each sender's map as it is now, before any of this step's merges, at the cells
                # it changed since its oldest snapshot that got through to a receiver of this
                # one: elsewhere those receivers already hold all it has (merges only grow).
                for s in range(n_agents):
                    since = t[b] + 1
                    for d in range(n_agents):
                        # a lost UAV sends no snapshot; nothing is merged into its copy
                        if s != d and snap_keep[b, s, d] and alive[b, s] and alive[b, d]:
                            since = min(since, synced[b, s, d])
                    snap_count[s] = 0
                    if since <= t[b]:
                        snap_count[s] = _snapshot_cells(
                            b, s, since, changed, explored, visits, known, snap_cells[s],
                            snap_ex[s], snap_vis[s], snap_kn[s],
                        )  # fmt: skip
                for d in range(n_agents):
                    for s in range(n_agents):
                        if s == d or not snap_keep[b, s, d] or not alive[b, s] or not alive[b, d]:
                            continue
                        stamp = merge_cells(
                            b, d, snap_cells[s], snap_count[s], snap_ex[s], snap_vis[s],
                            snap_kn[s], explored, visits, lfusion, left, known, reach, base,
                            width, queue, seen, stamp, dirty_mark, dirty_cells, dirty_count,
                            changed, t[b],
                        )  # fmt: skip
                        synced[b, s, d] = t[b]
        # 6. rewards, completion, phases, end of episode
        for i in range(n_agents):
            if illegal_out[b, i] and by_policy[i]:
                r[i] += weights[W_ILLEGAL]
            if by_policy[i] and applied[b, i] == 0 and exploring0[i]:
                r[i] += weights[W_LAZY]
            if bonus[i]:
                r[i] += weights[W_FRONTIER]
        if makespan[b] < 0:  # this step counts towards the makespan, the covering one included
            for i in range(n_agents):
                r[i] += weights[W_MAKESPAN]
        if gt_left[b] == 0 and makespan[b] < 0:
            makespan[b] = t[b]
            for i in range(n_agents):
                r[i] += weights[W_COMPLETION]
        update_phases(
            b, pos, phase, t, max_steps, dist_home, base_flat, left, holder, margin, arrived,
            alive,
        )  # fmt: skip
        all_done = True
        for i in range(n_agents):
            if arrived[i]:
                r[i] += weights[W_HOME]
            rewards[b, i] = r[i]
            returns[b, i] += rewards[b, i]  # the float32 reward, as callers see it
            all_done = all_done and (phase[b, i] == DONE or not alive[b, i])
            if lost_at[b, i] >= 0 and t[b] >= lost_at[b, i] + lease:
                present[b, i] = False
        terminated[b] = all_done
        truncated[b] = (not all_done) and t[b] >= max_steps[b]
        coverage[b] = 1.0 - gt_left[b] / free_count[b]
    return True


#: Counts of episode_counts before the per-agent cells: explored, overlapped (visited by more
#: than one UAV), hidden obstacles, hidden obstacles found.
COUNT_CELLS = 4


@njit(cache=True, nogil=True)
def episode_counts(envs, gt_explored, visited_by, free, declared, known, owner, out):  # type: ignore[no-untyped-def]
    """The cell counts of ``World.episode_stats`` for environments ``envs`` into ``out int64
    [k, COUNT_CELLS + N]``: the COUNT_CELLS counts, then the cells each agent covered first."""
    hw = free.shape[1]
    for k in range(envs.shape[0]):
        b = envs[k]
        for c in range(hw):
            vb = visited_by[b, c]
            out[k, 0] += gt_explored[b, c]
            out[k, 1] += (vb & (vb - 1)) != 0  # several bits: several distinct UAVs
            hidden = not free[b, c] and not declared[b, c]
            out[k, 2] += hidden
            if hidden:
                for m in range(known.shape[1]):
                    if known[b, m, c]:
                        out[k, 3] += 1
                        break
            if owner[b, c] >= 0:
                out[k, COUNT_CELLS + owner[b, c]] += 1


@njit(cache=True, nogil=True)
def map_tables(obstacles, base, nbr, dist, home):  # type: ignore[no-untyped-def]
    """Per-map tables from ``obstacles bool [H, W]`` and the base's flat cell: ``nbr [HW, 5]``
    (the cell each action reaches, -1 off grid or onto an obstacle; action 0 -> itself),
    ``dist [HW]`` (BFS steps to the base, -1 unreachable, as
    :func:`uavfleet.core.planning.distance_from`) and ``home [HW]`` (the first of UP, DOWN, LEFT,
    RIGHT that lowers ``dist`` by one, WAIT at the base or where unreachable, as
    :func:`uavfleet.core.planning.step_downhill`)."""
    h, w = obstacles.shape
    d_row = (0, -1, 1, 0, 0)
    d_col = (0, 0, 0, -1, 1)
    for r in range(h):
        for c in range(w):
            cell = r * w + c
            for a in range(5):
                rr = r + d_row[a]
                cc = c + d_col[a]
                if 0 <= rr < h and 0 <= cc < w and not obstacles[rr, cc]:
                    nbr[cell, a] = rr * w + cc
                else:
                    nbr[cell, a] = -1
            dist[cell] = -1
            home[cell] = 0
    if obstacles[base // w, base % w]:
        return
    queue = np.empty(h * w, dtype=np.int64)
    queue[0] = base
    dist[base] = 0
    head, tail = 0, 1
    while head < tail:
        cell = queue[head]
        head += 1
        for a in range(1, 5):
            n = nbr[cell, a]
            if n >= 0 and dist[n] < 0:
                dist[n] = dist[cell] + 1
                queue[tail] = n
                tail += 1
    for cell in range(h * w):
        if dist[cell] > 0:
            for a in range(1, 5):
                n = nbr[cell, a]
                if n >= 0 and dist[n] == dist[cell] - 1:
                    home[cell] = a
                    break


@njit(cache=True, nogil=True)
def comm_draws(gens, loss, snapshot_every, snapshot_loss, t, offdiag, lost, keep):  # type: ignore[no-untyped-def]
    """This step's draws of the communication model, env by env from its own generator (a numba
    typed list), in the order the numpy code drew them: ``N x N`` delta-loss draws when ``loss``
    > 0 (``lost``), then, on a snapshot step with ``snapshot_loss`` > 0, ``N x N`` snapshot draws
    (``keep``: the snapshot from s reaches d). The numbers are the generators' own stream."""
    n_envs, n_agents, _ = lost.shape
    for b in range(n_envs):
        g = gens[b]
        for s in range(n_agents):
            for d in range(n_agents):
                lost[b, s, d] = loss > 0.0 and g.random() < loss
        snap = snapshot_every > 0 and (t[b] + 1) % snapshot_every == 0
        for s in range(n_agents):
            for d in range(n_agents):
                kept = snap and offdiag[s, d]
                if snap and snapshot_loss > 0.0 and g.random() < snapshot_loss:
                    kept = False
                keep[b, s, d] = kept


@njit(cache=True, nogil=True, inline="always")
def _obs_frontier(obs, b, first, last, x, ex, kn, w, hw, one):  # type: ignore[no-untyped-def]
    """Channel 4 of cell ``x`` in observations ``first..last - 1`` of env b, from one copy's
    explored (``ex``) and known-obstacle (``kn``) layers: explored, not an obstacle, next to an
    unexplored cell not known as an obstacle."""
    f = False
    if ex[x] and not kn[x]:
        c0 = x % w
        f = (
            (x >= w and not ex[x - w] and not kn[x - w])
            or (x + w < hw and not ex[x + w] and not kn[x + w])
            or (c0 > 0 and not ex[x - 1] and not kn[x - 1])
            or (c0 < w - 1 and not ex[x + 1] and not kn[x + 1])
        )
    for i in range(first, last):
        obs[b, i, 4, x] = one if f else 0


@njit(cache=True, nogil=True)
def observe_update(  # type: ignore[no-untyped-def]
    obs,  # [B, N, 7, HW] the observations of the last call (updated)
    rebuilt,  # bool [B] envs whose observations were just built in full
    explored,
    known,
    lfusion,
    pos,
    phase,
    present,
    base_flat,
    one,  # 1 (float32) or 12 (the uint8 encoding)
    visit_unit,  # one visit in the visitation channel: 0.25 or 3
    phase_values,  # the state channel's value per phase, in obs's dtype
    w,
    prev_pos,  # int64 [B, N] positions of the last call (updated)
    prev_present,  # bool [B, N] (updated)
    dirty_mark,
    dirty_cells,
    dirty_count,
):
    """Bring the last observations up to date with what the steps since changed, as
    ``fill_observations`` would write them (tested step by step): at the map cells the step
    kernel noted, channels 0 and 3-5 and the frontier there and at their 4-neighbours, in every
    observation that reads that copy (one per agent, or all agents' with a shared map); at the
    cells UAVs left or entered (or vanished from) the self and teammates channels; the phases on
    the base cell. Clears the notes."""
    n_envs, n_agents, _, hw = obs.shape
    n_copies = explored.shape[1]
    for b in range(n_envs):
        for m in range(n_copies):
            first, last = (m, m + 1) if n_copies > 1 else (0, n_agents)
            ex, kn = explored[b, m], known[b, m]
            for k in range(dirty_count[b, m]):
                x = np.int64(dirty_cells[b, m, k])
                kind = dirty_mark[b, m, x]
                dirty_mark[b, m, x] = 0
                if rebuilt[b]:
                    continue
                if kind & OBS_VISITS:
                    lf = min(lfusion[b, m, x], VISIT_CAP)
                    for i in range(first, last):
                        obs[b, i, 5, x] = lf * visit_unit
                if not kind & OBS_MAP:
                    continue
                for i in range(first, last):
                    obs[b, i, 0, x] = one if kn[x] else 0
                    obs[b, i, 3, x] = one if ex[x] else 0
                # the frontier of x and of its 4-neighbours
                c0 = x % w
                _obs_frontier(obs, b, first, last, x, ex, kn, w, hw, one)
                if x >= w:
                    _obs_frontier(obs, b, first, last, x - w, ex, kn, w, hw, one)
                if x + w < hw:
                    _obs_frontier(obs, b, first, last, x + w, ex, kn, w, hw, one)
                if c0 > 0:
                    _obs_frontier(obs, b, first, last, x - 1, ex, kn, w, hw, one)
                if c0 < w - 1:
                    _obs_frontier(obs, b, first, last, x + 1, ex, kn, w, hw, one)
            dirty_count[b, m] = 0
        if not rebuilt[b]:
            for i in range(n_agents):
                if pos[b, i] != prev_pos[b, i] or present[b, i] != prev_present[b, i]:
                    _obs_uav_cell(obs, b, prev_pos[b, i], pos, present, one)
                    _obs_uav_cell(obs, b, pos[b, i], pos, present, one)
            for i in range(n_agents):
                obs[b, i, 6, base_flat[b]] = phase_values[phase[b, i]]
        for i in range(n_agents):
            prev_pos[b, i] = pos[b, i]
            prev_present[b, i] = present[b, i]


@njit(cache=True, nogil=True)
def _obs_uav_cell(obs, b, x, pos, present, one):  # type: ignore[no-untyped-def]
    """Channels 1 (self) and 2 (teammates shown) of cell ``x`` in every observation of env b."""
    n_agents = pos.shape[1]
    shown = 0
    for j in range(n_agents):
        if present[b, j] and pos[b, j] == x:
            shown += 1
    for i in range(n_agents):
        here = pos[b, i] == x
        obs[b, i, 1, x] = one if here else 0
        obs[b, i, 2, x] = (shown - (1 if here and present[b, i] else 0)) * one
