"""The centralized reference planner: balanced connected regions, then one short tour per region.

1. **Regions.** Every free cell goes to the UAV that minimizes ``d_i(x) + m_i``, where ``d_i`` is
   the BFS (geodesic) distance from UAV i's start and ``m_i`` a per-UAV offset: an additively
   weighted geodesic Voronoi partition. The offsets are tuned so the regions balance, first by
   cell count, then by the length of the tours over them; this is the balancing loop of DARP
   (Kapoutsis, Chatzichristofis and Kosmatopoulos, "DARP: Divide Areas Algorithm for Optimal
   Multi-Robot Coverage Path Planning", J. Intell. Robot. Syst. 2017), which scales each robot's
   distance term until the region sizes agree, here in additive form. Additive weights keep every
   region connected and holding its own start: if x belongs to i, the cell before x on a shortest
   path from i's start scores one less for i and at most one less for anyone else, so it belongs
   to i as well (ties go to the lower index, consistently). Integer distances make whole bands
   of cells flip together, so single boundary cells are then handed from larger regions to
   smaller neighbours (keeping both connected) until the counts agree; a UAV boxed in by its
   teammates' starts may so lose its start cell and fly into its region first. Regions are grown
   twice, from the UAVs' starts and from seeds spread over the map by farthest-point sampling
   (for a fleet that takes off from one place, where start-grown regions are wedges), and the
   plan with the shorter makespan (transit from the starts included) is flown.
2. **Tours.** Each region is covered by the greedy nearest-unvisited walk restricted to the
   region, with the "leave no holes" tie-break (fewest unvisited neighbours, then row-major);
   a region's tour never leaves it, so the UAVs never meet.

It reads the scenario given to :meth:`PartitionPlanner.reset` (centralized, offline: the
declared obstacles only) and then flies the plans; its makespan is the bar decentralized methods
are held to.

Unknown terrain and lost vehicles (docs/evaluation.md):

* ``partition`` keeps a perfect central link: it knows every obstacle any UAV has sensed and
  every cell any UAV has covered. When a UAV's remaining route meets a newly found obstacle it
  tours that UAV's region again around what is known (all regions again if the obstacle cut the
  region in two); when a UAV is lost (its liveliness lapsed: no teammate sees it any more) it
  splits the cells still to cover among the survivors, from where they are.
* ``partition-static`` plans once and never replans, as a ground station that hands out a survey
  does. A route that meets a known obstacle is repaired on the spot: the obstacle cells are cut
  out and the shortest detour on the UAV's known map to the next free cell of its route spliced
  in. A lost teammate's region is not reassigned; it is covered only by the rule both variants
  share: a UAV done with its own route sweeps the route of the one with the most cells left.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from uavfleet.baselines._view import (
    MOVES,
    TEAMMATES,
    AgentView,
    first_step,
    home_action,
    pick_target,
    read_view,
    route_to,
    unexplored_neighbour_counts,
    vanished,
)
from uavfleet.core import (
    Action,
    Cell,
    Phase,
    Scenario,
    action_between,
    distance_field,
    distance_from,
)
from uavfleet.core.grid import ActionMask, move


def assign_regions(
    dists: npt.NDArray[np.float64], offsets: npt.NDArray[np.float64], free: npt.NDArray[np.bool_]
) -> npt.NDArray[np.int64]:
    """Owner per cell, ``int64 [H, W]`` (``-1`` off the free space): ``argmin_i d_i + m_i``."""
    owner = np.argmin(dists + offsets[:, None, None], axis=0)
    return np.where(free, owner, -1)


def region_tour(
    obstacles: npt.NDArray[np.bool_],
    region: npt.NDArray[np.bool_],
    start: tuple[int, int],
    todo: npt.NDArray[np.bool_] | None = None,
) -> list[Cell]:
    """A walk from ``start`` over every cell of the connected ``region`` (``bool [H, W]``; only
    its ``todo`` cells when given): nearest unvisited cell next, ties to the fewest unvisited
    neighbours. It never leaves the region once in it; a start outside the region (a UAV boxed
    in by its teammates' starts) first flies the shortest way in. Returns the cells in order,
    ``start`` first."""
    blocked = obstacles | ~region
    rows, cols = region.shape
    unvisited = region.copy() if todo is None else region & todo
    pos = Cell(int(start[0]), int(start[1]))
    path = [pos]
    if not region[pos]:
        dist = distance_from(obstacles, pos)
        entry = pick_target(dist, region)
        if entry is None:
            raise ValueError("region cannot be reached from the start")
        path.extend(route_to(dist, entry))
        pos = entry
    unvisited[pos] = False
    remaining = int(unvisited.sum())
    while remaining:
        adjacent = [
            nxt
            for nxt in (move(pos, a) for a in MOVES)
            if 0 <= nxt.row < rows and 0 <= nxt.col < cols and unvisited[nxt]
        ]
        if adjacent:
            # Inline "leave no holes" tie-break on the 4 neighbours (no BFS needed).
            ahead = (
                Cell(2 * pos.row - path[-2].row, 2 * pos.col - path[-2].col)
                if len(path) > 1
                else None
            )

            def holes(c: Cell, ahead: Cell | None = ahead) -> tuple[int, bool, int, int]:
                n = sum(
                    1
                    for d in (move(c, a) for a in MOVES)
                    if 0 <= d.row < rows and 0 <= d.col < cols and unvisited[d]
                )
                # then keep going straight (boustrophedon-like lanes), then row-major
                return (n, c != ahead, c.row, c.col)

            pos = min(adjacent, key=holes)
            path.append(pos)
        else:
            dist = distance_from(blocked, pos)
            target = pick_target(dist, unvisited, unexplored_neighbour_counts(unvisited))
            if target is None:
                raise ValueError("region is not connected")  # assign_regions rules this out
            path.extend(route_to(dist, target))
            pos = target
        unvisited[pos] = False
        remaining -= 1
    return path


@dataclass(frozen=True)
class CoveragePlan:
    owner: npt.NDArray[np.int64]
    """``int64 [H, W]``: the UAV each free cell is assigned to, ``-1`` on obstacles."""
    paths: tuple[tuple[Cell, ...], ...]
    """Per UAV, the cells it flies through in order, its start first."""

    @property
    def makespan(self) -> int:
        """Steps until the last cell is covered, if every UAV keeps to its plan."""
        return max(len(p) - 1 for p in self.paths)


_RING = ((-1, -1), (-1, 0), (-1, 1), (0, 1), (1, 1), (1, 0), (1, -1), (0, -1))


def _locally_simple(mine: npt.NDArray[np.bool_], cell: Cell) -> bool:
    """A cheap sufficient test that removing ``cell`` keeps its region connected: its region
    neighbours among the 8 around it form one unbroken arc that holds all its 4-neighbours in
    the region (consecutive ring cells are 4-adjacent, so they stay linked around the cell)."""
    rows, cols = mine.shape
    ring = [
        0 <= cell.row + dr < rows
        and 0 <= cell.col + dc < cols
        and bool(mine[cell.row + dr, cell.col + dc])
        for dr, dc in _RING
    ]
    if not any(ring[1::2]):
        return False  # no 4-neighbour in the region: the cell is the whole region
    if all(ring):
        return True
    # Count arcs of the cyclic ring that hold a 4-neighbour (odd index).
    start = ring.index(False)
    arcs, in_arc, has_edge = 0, False, False
    for k in range(1, 9):
        idx = (start + k) % 8
        if ring[idx]:
            in_arc = True
            has_edge = has_edge or idx % 2 == 1
        elif in_arc:
            arcs += int(has_edge)
            in_arc, has_edge = False, False
    return arcs <= 1


def _leaving_with(
    owner: npt.NDArray[np.int64], region: int, cell: Cell, anchor: Cell | None
) -> npt.NDArray[np.bool_]:
    """The cells of ``region`` that must go with ``cell`` to keep the rest connected: ``cell``
    and every piece cut off from ``anchor`` (the UAV's start, or any other cell)."""
    whole: npt.NDArray[np.bool_] = owner == region
    rest = whole.copy()
    rest[cell] = False
    if anchor is None or anchor == cell or not rest[anchor]:
        cells = np.argwhere(rest)
        if len(cells) == 0:
            return whole
        anchor = Cell(int(cells[0, 0]), int(cells[0, 1]))
    leaving: npt.NDArray[np.bool_] = rest & (distance_from(~rest, anchor) < 0)
    leaving[cell] = True
    return leaving


def _transfer_once(
    owner: npt.NDArray[np.int64],
    donor: int,
    wants: npt.NDArray[np.bool_],
    dists: npt.NDArray[np.float64],
    sizes: npt.NDArray[np.int64],
    anchor: Cell,
    tries: int = 16,
) -> bool:
    """Move a boundary cell of ``donor`` to a neighbouring region ``j`` with ``wants[j]``,
    keeping both connected. Cells relatively nearest the receiving UAV go first (the Voronoi
    rule at one-cell resolution, which keeps regions compact). A cell whose removal would cut
    the donor (a doorway) goes only with the piece behind it, and only when that still lowers
    the larger of the two sizes. Returns whether anything moved."""
    rows, cols = owner.shape
    mine = owner == donor
    receivers = np.full(owner.shape, -1, dtype=np.int64)
    # For each donor cell, a wanting neighbour region (the last direction that offers one).
    for d_row, d_col in ((-1, 0), (1, 0), (0, -1), (0, 1)):
        shifted = np.full(owner.shape, -1, dtype=np.int64)
        src = owner[max(0, d_row) : rows + min(0, d_row), max(0, d_col) : cols + min(0, d_col)]
        shifted[max(0, -d_row) : rows + min(0, -d_row), max(0, -d_col) : cols + min(0, -d_col)] = (
            src
        )
        ok = mine & (shifted >= 0) & wants[np.maximum(shifted, 0)]
        receivers[ok] = shifted[ok]
    candidates = np.argwhere(receivers >= 0)
    if len(candidates) == 0:
        return False
    rr, cc = candidates[:, 0], candidates[:, 1]
    order = np.argsort(dists[receivers[rr, cc], rr, cc] - dists[donor, rr, cc], kind="stable")
    best: tuple[int, npt.NDArray[np.bool_], int] | None = None
    searched = 0
    for k in order:
        cell = Cell(int(candidates[k, 0]), int(candidates[k, 1]))
        receiver = int(receivers[cell])
        if cell != anchor and _locally_simple(mine, cell):
            owner[cell] = receiver  # no BFS needed
            return True
        if searched >= tries:
            continue
        searched += 1
        leaving = _leaving_with(owner, donor, cell, anchor)
        moved = int(leaving.sum())
        if moved == 1:
            owner[cell] = receiver
            return True
        fits = moved < sizes[donor] and sizes[receiver] + moved < sizes[donor]
        if fits and (best is None or moved < best[0]):
            best = (moved, leaving, receiver)
    if best is None:
        return False
    owner[best[1]] = best[2]
    return True


def balance_counts(
    owner: npt.NDArray[np.int64],
    dists: npt.NDArray[np.float64],
    starts: tuple[Cell, ...],
    *,
    max_moves: int = 10_000,
) -> npt.NDArray[np.int64]:
    """Hand boundary cells from the largest region to smaller neighbours until the sizes differ
    by at most one (or no move keeps the regions connected)."""
    owner = owner.copy()
    n = len(starts)
    for _ in range(max_moves):
        sizes = np.bincount(owner[owner >= 0], minlength=n)
        moved = False
        for donor in np.argsort(-sizes, kind="stable"):
            wants = sizes < sizes[donor] - 1
            if not wants.any():
                break
            if _transfer_once(owner, int(donor), wants, dists, sizes, starts[donor]):
                moved = True
                break
        if not moved:
            break
    return owner


def _tours(
    obstacles: npt.NDArray[np.bool_],
    owner: npt.NDArray[np.int64],
    starts: tuple[Cell, ...],
    todo: npt.NDArray[np.bool_] | None = None,
) -> tuple[tuple[Cell, ...], ...]:
    return tuple(tuple(region_tour(obstacles, owner == i, s, todo)) for i, s in enumerate(starts))


def spread_seeds(obstacles: npt.NDArray[np.bool_], starts: tuple[Cell, ...]) -> tuple[Cell, ...]:
    """One region seed per UAV, spread over the free space by farthest-point sampling (BFS
    distance), each given to the UAV nearest it: the Voronoi sites for UAVs that all take off
    from one place, where their starts would give wedge-shaped, unbalanced regions."""
    n = len(starts)
    free = ~obstacles
    base = distance_from(obstacles, starts[0]).astype(np.float64)
    first = Cell(*map(int, np.unravel_index(np.argmax(np.where(free, base, -1)), base.shape)))
    seeds = [first]
    nearest = distance_from(obstacles, first).astype(np.float64)
    while len(seeds) < n:
        score = np.where(free & (nearest >= 0), nearest, -1)
        nxt = Cell(*map(int, np.unravel_index(np.argmax(score), score.shape)))
        seeds.append(nxt)
        nearest = np.minimum(nearest, distance_from(obstacles, nxt))
    # Greedy matching, nearest (UAV, seed) pair first.
    from_starts = [distance_from(obstacles, s) for s in starts]
    pairs = sorted(
        (int(from_starts[i][seed]), i, k) for i in range(n) for k, seed in enumerate(seeds)
    )
    given: dict[int, Cell] = {}
    used: set[int] = set()
    for _, i, k in pairs:
        if i not in given and k not in used:
            given[i] = seeds[k]
            used.add(k)
    return tuple(given[i] for i in range(n))


def plan_coverage(
    scenario: Scenario, *, count_iterations: int = 200, tour_moves: int = 24
) -> CoveragePlan:
    """Balanced regions and their tours for ``scenario``'s declared obstacles (deterministic):
    the better of the plans grown from the UAVs' starts and from :func:`spread_seeds` (flown
    from the starts)."""
    return plan_residual(
        np.asarray(scenario.declared_obstacles),
        scenario.starts,
        None,
        count_iterations=count_iterations,
        tour_moves=tour_moves,
    )


def plan_residual(
    obstacles: npt.NDArray[np.bool_],
    starts: tuple[Cell, ...],
    todo: npt.NDArray[np.bool_] | None,
    *,
    count_iterations: int = 200,
    tour_moves: int = 24,
) -> CoveragePlan:
    """:func:`plan_coverage` for UAVs at ``starts`` that still have the ``todo`` cells to cover
    (None: every free cell), on the map ``obstacles``."""
    plans = [
        _plan_from(obstacles, sites, starts, count_iterations, tour_moves, todo)
        for sites in (starts, spread_seeds(obstacles, starts))
    ]
    return min(plans, key=lambda p: p.makespan)


def _plan_from(
    obstacles: npt.NDArray[np.bool_],
    sites: tuple[Cell, ...],
    starts: tuple[Cell, ...],
    count_iterations: int,
    tour_moves: int,
    todo: npt.NDArray[np.bool_] | None = None,
) -> CoveragePlan:
    """Regions grown from ``sites``, toured from ``starts`` (over their ``todo`` cells only when
    given: the offsets then balance those, and single-cell balancing is skipped).

    Offsets first bring the weighted Voronoi regions near equal size (integer distances make
    whole bands of cells flip at once, so they cannot finish the job); single boundary-cell
    transfers then equalize the counts (kept only if their tours beat the plain Voronoi
    split's); last, up to ``tour_moves`` transfers from the region with the longest tour are
    tried and kept when they shorten the makespan.
    """
    # the free space the UAVs can reach (a hidden obstacle walled in by declared ones is not)
    free = distance_from(obstacles, starts[0]) >= 0
    work = free if todo is None else free & todo
    n = len(starts)
    sources = np.zeros((n, *obstacles.shape), dtype=bool)
    for i, s in enumerate(sites):
        sources[i][s] = True
    raw = distance_field(obstacles[None], sources).astype(np.float64)
    dists = np.where(raw >= 0, raw, np.inf)
    target = work.sum() / n
    scale = max(1.0, float(np.sqrt(target)))

    offsets = np.zeros(n)
    best_owner, best_size = assign_regions(dists, offsets, free), np.inf
    for it in range(count_iterations):
        owner = assign_regions(dists, offsets, free)
        sizes = np.bincount(owner[work], minlength=n).astype(np.float64)
        # Offsets that hand a UAV's own start cell to another UAV are not a partition we can
        # fly (that region would be empty); zero offsets never do, so a valid one exists.
        keeps_starts = all(owner[s] == i for i, s in enumerate(sites))
        if keeps_starts and sizes.max() < best_size:
            best_owner, best_size = owner, float(sizes.max())
        if sizes.max() - sizes.min() <= 1:
            break
        offsets += (0.1 / (1.0 + it / 30.0)) * (sizes - target) / scale
    voronoi = CoveragePlan(best_owner, _tours(obstacles, best_owner, starts, todo))
    best = voronoi
    if todo is None:
        owner = balance_counts(best_owner, dists, sites)
        best = CoveragePlan(owner, _tours(obstacles, owner, starts))
        # Cell transfers can leave thin, winding regions whose tours backtrack a lot; keep the
        # plain weighted-Voronoi split when its tours are shorter.
        if voronoi.makespan < best.makespan:
            best = voronoi
    for _ in range(tour_moves):
        lengths = np.array([len(p) - 1 for p in best.paths])
        donor = int(np.argmax(lengths))
        wants = lengths < lengths[donor] - 1
        trial = best.owner.copy()
        if not wants.any() or not _transfer_once(trial, donor, wants, dists, lengths, sites[donor]):
            break
        plan = CoveragePlan(trial, _tours(obstacles, trial, starts, todo))
        if plan.makespan >= best.makespan:
            break
        best = plan
    return best


class PartitionPlanner:
    """Centralized reference: plan in :meth:`reset`, then follow the plan cell by cell.

    A UAV whose own tour is done helps the UAV with the most plan cells still unexplored
    (shared out among helpers), sweeping that plan backwards from its far end, so an uneven
    split costs less than the longest tour. ``replan`` (``partition``) replans on found
    obstacles and lost UAVs; without it (``partition-static``) routes are only repaired (see
    the module docstring).
    """

    def __init__(
        self, *, tour_moves: int = 24, help_others: bool = True, replan: bool = True
    ) -> None:
        self.tour_moves = tour_moves
        self.help_others = help_others
        self.replan = replan
        self.name = "partition" if replan else "partition-static"
        self.plan: CoveragePlan | None = None
        self._paths: list[list[Cell]] = []
        self._index: list[int] = []
        self._blocked: list[int] = []
        self._cells: list[npt.NDArray[np.int64]] = []
        self._known: npt.NDArray[np.bool_] | None = None
        self._lost: set[int] = set()
        self._trail: dict[int, list[tuple[Cell, Cell]]] = {}
        self._rng = np.random.default_rng(0)

    def reset(self, scenario: Scenario, seed: int) -> None:
        self._rng = np.random.default_rng(seed)
        self.plan = plan_coverage(scenario, tour_moves=self.tour_moves)
        self._set_paths(range(scenario.num_agents), self.plan.paths)
        self._blocked = [0] * scenario.num_agents
        self._known = None
        self._lost = set()
        self._trail = {}

    def _set_paths(self, agents: Iterable[int], paths: Iterable[Sequence[Cell]]) -> None:
        for i, path in zip(agents, paths, strict=True):
            if i == len(self._paths):
                self._paths.append([])
                self._index.append(0)
                self._cells.append(np.zeros((0, 2), dtype=np.int64))
            self._paths[i] = list(path)
            self._index[i] = 0
            self._cells[i] = np.array(path, dtype=np.int64).reshape(-1, 2)

    def act(self, obs: npt.NDArray[np.float32], masks: ActionMask) -> npt.NDArray[np.int64]:
        if self.plan is None:
            raise RuntimeError("PartitionPlanner.act called before reset")
        n = len(obs)
        views = [read_view(o) for o in obs]
        self._update(obs, views)
        actions = np.zeros(n, dtype=np.int64)
        next_cells: set[Cell] = set()
        helped = np.zeros(n)
        taken: set[Cell] = set()
        for i in range(n):
            view = views[i]
            if i in self._lost:
                action = Action.WAIT  # a lost UAV has no say
            elif view.phase is not Phase.EXPLORING:
                action = home_action(view, masks[i])
            else:
                own = self._follow(i, view.position, view.obstacles, view.unexplored, masks[i])
                if own is not None:
                    action = own
                elif self.help_others:
                    action = self._help(i, obs[i], view.unexplored, masks[i], helped, taken)
                else:
                    action = Action.WAIT
            nxt = move(view.position, action)
            if action != Action.WAIT and (not masks[i][action] or nxt in next_cells):
                action = Action.WAIT
            if action != Action.WAIT:
                next_cells.add(nxt)
            actions[i] = action
        return actions

    def _update(self, obs: npt.NDArray[np.float32], views: list[AgentView]) -> None:
        """Fold in what changed since the last step: obstacles found (by any UAV: the central
        link is perfect) and UAVs lost (no teammate sees them any more)."""
        known = np.logical_or.reduce([v.obstacles for v in views])
        found = known if self._known is None else known & ~self._known
        self._known = known
        positions = [v.position for v in views]
        lost = vanished(obs)
        if not self.replan:
            if found.any():
                for i in range(len(self._paths)):
                    self._repair(i, known)
            return
        explored = np.logical_or.reduce([v.explored for v in views])
        todo = ~explored & ~known
        if lost - self._lost:
            self._lost |= lost
            self._replan_all(known, positions, todo)
            return
        if not found.any():
            return
        for i in range(len(self._paths)):
            rest = self._cells[i][self._index[i] + 1 :]
            if i in self._lost or not found[rest[:, 0], rest[:, 1]].any():
                continue
            region = (self.plan.owner == i) & ~known if self.plan is not None else ~known
            try:
                tour = region_tour(known, region, positions[i], todo)
            except ValueError:  # the obstacle cut the region in two: split the work again
                self._replan_all(known, positions, todo)
                return
            self._set_paths([i], [tour])

    def _replan_all(
        self, known: npt.NDArray[np.bool_], positions: list[Cell], todo: npt.NDArray[np.bool_]
    ) -> None:
        survivors = [i for i in range(len(positions)) if i not in self._lost]
        plan = plan_residual(
            known, tuple(positions[i] for i in survivors), todo, tour_moves=self.tour_moves
        )
        owner = np.full_like(plan.owner, -1)
        for k, i in enumerate(survivors):
            owner[plan.owner == k] = i
        self.plan = CoveragePlan(owner, plan.paths)
        self._set_paths(survivors, plan.paths)
        self._set_paths(sorted(self._lost), [[positions[i]] for i in sorted(self._lost)])

    def _repair(self, agent: int, known: npt.NDArray[np.bool_]) -> None:
        """Cut the known obstacles out of the rest of ``agent``'s route and splice in the
        shortest detour on the known map from its last reached cell to the next free one."""
        path = self._paths[agent]
        k = self._index[agent]
        rest = path[k + 1 :]
        if not any(known[c] for c in rest):
            return
        out = path[: k + 1]
        for cell in rest:
            if known[cell]:
                continue
            if abs(cell.row - out[-1].row) + abs(cell.col - out[-1].col) > 1:
                out.extend(route_to(distance_from(known, out[-1]), cell))
            else:
                out.append(cell)
        self._paths[agent] = out
        self._cells[agent] = np.array(out, dtype=np.int64).reshape(-1, 2)

    def _follow(
        self,
        agent: int,
        position: Cell,
        obstacles: npt.NDArray[np.bool_],
        unexplored: npt.NDArray[np.bool_],
        mask: ActionMask,
    ) -> Action | None:
        """The next move along the agent's own plan; ``None`` once the plan is flown."""
        path = self._paths[agent]
        k = self._index[agent]
        if k + 1 >= len(path):
            return None  # flown to its end: helping others may take it off its last cell
        if k + 1 < len(path) and position == path[k + 1]:
            k += 1  # the last move went through
        if position != path[k]:
            # Off the plan after stepping aside: fly back to the last plan cell reached and go
            # on from there (jumping ahead could skip cells nobody else will cover).
            action = first_step(distance_from(obstacles, position), position, path[k])
        else:
            self._index[agent] = k
            if k + 1 >= len(path):
                return None
            action = action_between(position, path[k + 1])
        if mask[action]:
            self._blocked[agent] = 0
            return action
        # Someone in the way. Two UAVs flying through one door from both sides would wait for
        # each other forever: after two blocked steps, step aside at random (seeded back-off).
        self._blocked[agent] += 1
        moves = [a for a in MOVES if mask[a]]
        if self._blocked[agent] >= 2 and moves and self._rng.random() < 0.5:
            return Action(int(self._rng.choice(moves)))
        return Action.WAIT

    def _help(
        self,
        agent: int,
        obs_i: npt.NDArray[np.float32],
        unexplored: npt.NDArray[np.bool_],
        mask: ActionMask,
        helped: npt.NDArray[np.float64],
        taken: set[Cell],
    ) -> Action:
        left = []
        for j, cells in enumerate(self._cells):
            rest = cells[self._index[j] + 1 :]
            left.append(rest[unexplored[rest[:, 0], rest[:, 1]]] if j != agent else rest[:0])
        counts = np.array([len(c) for c in left], dtype=np.float64)
        if counts.max() == 0:
            return Action.WAIT
        donor = int(np.argmax(counts / (1.0 + helped)))
        target = next(
            (Cell(int(r), int(c)) for r, c in left[donor][::-1] if (r, c) not in taken), None
        )
        if target is None:
            return Action.WAIT
        helped[donor] += 1
        taken.add(target)
        view = read_view(obs_i)
        # Two helpers that dodge each other in step swing back and forth forever: one back
        # where it was two steps ago, with the same target, waits with probability 1/2.
        trail = self._trail.setdefault(agent, [])
        now = (view.position, target)
        swinging = len(trail) == 2 and trail[0] == now and trail[1][0] != view.position
        trail.append(now)
        del trail[:-2]
        if swinging and self._rng.random() < 0.5:
            return Action.WAIT
        # Fly around teammates; if they close the way (a one-cell door), step aside at random
        # rather than stand in front of a UAV that is flying its own plan.
        blocked = view.obstacles | (obs_i[TEAMMATES] > 0.5)
        dist = distance_from(blocked, view.position)
        if dist[target] > 0:
            return first_step(dist, view.position, target)
        moves = [a for a in MOVES if mask[a]]
        return Action(int(self._rng.choice(moves))) if moves else Action.WAIT
