"""The one implementation of the grid world: B environments stepped at once.

All state lives in numpy arrays shaped ``[B, N, ...]`` (B environments, N agents; cells are flat
indices ``row * W + col``); one compiled kernel (:mod:`sim.kernels`) applies a step's rules to all
of them, and observations come from the one builder, ``uavfleet.core.build_observations``
(through its flat-cell entry ``fill_observations``, the layout the world keeps).
The PettingZoo env is this world with B = 1 and the vector env is this world with B > 1, so
both have the same semantics by construction. Per-environment randomness (the communication
model's losses, observation noise) is drawn from one ``np.random.Generator`` per environment, in
a fixed order, so environment ``i`` of a batch replays exactly like a single env given the same
generator.

Order of one step (documented in docs/simulator.md):

1. DONE agents WAIT; RETURNING agents with ``auto_return`` take the BFS step home.
2. Legality: off grid, obstacle, a cell now occupied by another UAV, or a cell another UAV also
   moves into are refused (the UAV stays); the base cell is exempt from both occupancy rules.
3. Frontier-approach bonus, measured on each agent's map *before* the step.
4. Moves apply; entered cells are marked in the maps (own copy, or the shared map) and in the
   ground truth; the step counter advances; deltas and snapshots travel (per-agent comm).
5. Completion bonus, phase changes (EXPLORING -> RETURNING -> DONE), termination/truncation.

Unknown terrain: each map copy knows the declared obstacles from the start and learns hidden
ones by sensing (Chebyshev ``sense_radius`` around every cell a UAV enters) or from teammates'
deltas and snapshots; it keeps the set of cells reachable over what it does not know as
obstacles, and its ``left`` count is the unexplored part of that set. Lost UAVs stop at their
loss step and vanish from their teammates' view ``loss_lease`` steps later (docs/simulator.md).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numba.typed
import numpy as np
import numpy.typing as npt

from sim import kernels, loading
from sim.comm import CommConfig
from sim.rewards import RewardConfig
from uavfleet.core.faults import DEFAULT_LEASE, LOSS_WINDOW, check_losses
from uavfleet.core.fusion import frontier_of
from uavfleet.core.grid import ACTION_MASK_DTYPE, NUM_ACTIONS, ActionMask
from uavfleet.core.observation import (
    NUM_CHANNELS,
    OBS_FIXED_POINT,
    PHASE_FIXED,
    PHASE_VALUES,
    VISIT_NORM,
    Phase,
    fill_observations,
)
from uavfleet.core.scenario import Scenario
from uavfleet.core.sensing import DEFAULT_SENSE_RADIUS, check_radius

EXPLORING, RETURNING, DONE = int(Phase.EXPLORING), int(Phase.RETURNING), int(Phase.DONE)


@dataclass(frozen=True, slots=True)
class SimOptions:
    """Everything that changes the world's rules (the same for the single and the vector env)."""

    rewards: RewardConfig = field(default_factory=RewardConfig)
    """Reward weights."""
    auto_return: bool = True
    """A RETURNING agent's action is replaced by the BFS step home (an autopilot RTL)."""
    return_margin: int = 2
    """An exploring agent turns home when steps left <= its BFS distance home + this margin."""
    comm: CommConfig = field(default_factory=CommConfig)
    """Map sharing between UAVs."""
    obs_noise: float = 0.0
    """Probability that a cell of an agent's observed explored map is flipped (observation only)."""
    hidden_obstacles: float = 0.0
    """Share of each map's (declared) obstacles hidden at load, drawn per episode; 0 keeps the
    scenario's own declared set."""
    sense_radius: int = DEFAULT_SENSE_RADIUS
    """Chebyshev radius of what a UAV senses around its cell (>= 1)."""
    lose_uavs: int = 0
    """UAVs lost per episode, at seeded steps in :data:`uavfleet.core.faults.LOSS_WINDOW`."""
    loss_lease: int = DEFAULT_LEASE
    """Steps after a loss until the teammates learn of it (its liveliness lapses)."""

    def __post_init__(self) -> None:
        check_radius(self.sense_radius)
        if not 0.0 <= self.hidden_obstacles <= 1.0:
            raise ValueError(f"hidden_obstacles must be in [0, 1], got {self.hidden_obstacles}")
        if self.lose_uavs < 0 or self.loss_lease < 1:
            raise ValueError(
                f"lose_uavs must be >= 0 and loss_lease >= 1, got {self.lose_uavs}, "
                f"{self.loss_lease}"
            )


def state_channel_names(num_agents: int) -> tuple[str, ...]:
    """Channels of the global state (centralized critic), ``float32 [C_s, H, W]``."""
    return (
        "obstacle",
        "explored",
        "frontier",
        "visitation",
        "base",
        "time_left",
        *(f"uav_{i}" for i in range(num_agents)),
        *(f"phase_{i}" for i in range(num_agents)),
    )


@dataclass
class StepOutcome:
    """What one batched step produced, before any automatic reset (the world's buffers, reused
    by its next step)."""

    rewards: npt.NDArray[np.float32]  # [B, N]
    terminated: npt.NDArray[np.bool_]  # [B]
    truncated: npt.NDArray[np.bool_]  # [B]
    coverage: npt.NDArray[np.float32]  # [B] ground truth
    illegal: npt.NDArray[np.bool_]  # [B, N]
    new_cell: npt.NDArray[np.bool_]  # [B, N]
    applied_actions: npt.NDArray[np.int64]  # [B, N] after DONE/auto-return overrides


@dataclass
class EpisodeStats:
    """Metrics of one finished episode (see docs/simulator.md for the definitions)."""

    env_index: int
    scenario: str
    coverage: float
    overlap: float
    makespan: int | None
    steps: int
    lower_bound: int
    survivor_lower_bound: int
    """The lower bound given the episode's losses (= lower_bound when nobody is lost)."""
    lost_agents: list[int]
    hidden_obstacles: int
    """Obstacles of the map not declared at take-off."""
    obstacles_found: int
    """Hidden obstacles some UAV's map knew by the end."""
    returned: int
    all_returned: bool
    returned_agents: list[int]
    illegal_moves: int
    episode_return: list[float]
    cells_per_agent: list[int]
    terminated: bool
    truncated: bool
    owner: npt.NDArray[np.int16] = field(repr=False)

    def to_dict(self) -> dict[str, Any]:
        out = {k: getattr(self, k) for k in self.__dataclass_fields__ if k != "owner"}
        out["owner"] = self.owner.tolist()
        return out


class World:
    """B grid worlds of N agents on one ``H x W`` grid, stepped together."""

    def __init__(
        self,
        num_envs: int,
        num_agents: int,
        grid_shape: tuple[int, int],
        options: SimOptions | None = None,
    ) -> None:
        self.options = options or SimOptions()
        self.B, self.N = int(num_envs), int(num_agents)
        if not 1 <= self.N <= 62:
            raise ValueError(f"1 to 62 agents are supported (one bit each per cell), got {self.N}")
        self.H, self.W = int(grid_shape[0]), int(grid_shape[1])
        B, N, HW = self.B, self.N, self.H * self.W
        self.per_agent = self.options.comm.per_agent
        M = N if self.per_agent else 1
        self.M = M
        # Which map copy each agent reads and writes.
        self.holder = np.arange(N) if self.per_agent else np.zeros(N, dtype=np.int64)
        self._offdiag = ~np.eye(N, dtype=bool)
        # --- static, per map (filled by load)
        self.obstacles = np.ones((B, self.H, self.W), dtype=bool)
        self.free = np.zeros((B, HW), dtype=bool)
        self.base = np.zeros((B, 2), dtype=np.int64)
        self.base_flat = np.zeros(B, dtype=np.int64)
        self.max_steps = np.ones(B, dtype=np.int64)
        self.dist_home = np.zeros((B, HW), dtype=np.int32)
        self.home_action = np.zeros((B, HW), dtype=np.int8)
        # the narrowest cell index: the BFS walks these rows, a quarter of the bytes of int64
        cell_index = np.int16 if HW <= np.iinfo(np.int16).max else np.int32
        self.nbr = np.full((B, HW, NUM_ACTIONS), -1, dtype=cell_index)
        self.free_count = np.ones(B, dtype=np.int64)
        self.lower_bound = np.zeros(B, dtype=np.int64)
        self.survivor_lb = np.zeros(B, dtype=np.int64)
        self.declared = np.ones((B, HW), dtype=bool)
        self.sensing = np.zeros(B, dtype=bool)  # the map has hidden obstacles
        self.lost_at = np.full((B, N), -1, dtype=np.int64)
        self.names = [""] * B
        # --- dynamic
        self.pos = np.zeros((B, N), dtype=np.int64)
        self.pos_rc = np.zeros((B, N, 2), dtype=np.int64)  # kept in step with pos
        self.phase = np.zeros((B, N), dtype=np.int8)
        self.t = np.zeros(B, dtype=np.int64)
        self.explored = np.zeros((B, M, HW), dtype=bool)
        self.visits = np.zeros((B, M, N, HW), dtype=np.uint16)
        self.lfusion = np.zeros((B, M, HW), dtype=np.int32)
        self.left = np.zeros((B, M), dtype=np.int64)  # unexplored cells of `reach` per copy
        self.known = np.zeros((B, M, HW), dtype=bool)  # obstacles each copy knows
        self.reach = np.zeros((B, M, HW), dtype=bool)  # reachable over ~known from the base
        self.alive = np.ones((B, N), dtype=bool)
        self.present = np.ones((B, N), dtype=bool)  # shown to teammates
        # Ground truth: with one shared map, its explored layer is the truth (it holds only
        # visited cells); the count of cells left is kept apart (the map's own counts reachable
        # unknown cells too).
        self.gt_explored = np.zeros((B, HW), dtype=bool) if self.per_agent else self.explored[:, 0]
        self.gt_left = np.zeros(B, dtype=np.int64)
        self.visited_by = np.zeros((B, HW), dtype=np.int64)  # bit i: agent i was here
        self.owner = np.full((B, HW), -1, dtype=np.int16)
        self.makespan = np.full(B, -1, dtype=np.int64)
        self.illegal_count = np.zeros((B, N), dtype=np.int64)
        self.returns = np.zeros((B, N), dtype=np.float64)
        k = self.options.comm.delay
        self._queue_cell = np.full((B, max(k, 1), N, N), -1, dtype=np.int64)
        self._queue_count = np.zeros((B, max(k, 1), N, N), dtype=np.uint16)
        self._noise_rngs: list[np.random.Generator | None] = [None] * B
        self._no_comm = np.zeros((B, N, N), dtype=bool)
        self._no_draws = np.random.default_rng(0)  # stands in where nothing is drawn
        self._lost = np.zeros((B, N, N), dtype=bool)
        self._keep = np.zeros((B, N, N), dtype=bool)
        self._gens: Any = None  # numba typed list of the generators in self._gen_src
        self._gen_src: list[np.random.Generator] = []
        # Observations are kept and brought up to date from what each step changed: the step
        # kernel notes the map cells it changed (dirty_*), observe() redoes those and the UAVs'
        # cells; an env loaded since (or every env, after a change of dtype) is built in full.
        self._obs: npt.NDArray[Any] | None = None
        self._obs_stale = np.ones(B, dtype=bool)
        self._prev_pos = np.zeros((B, N), dtype=np.int64)
        self._prev_present = np.ones((B, N), dtype=bool)
        self._dirty_mark = np.zeros((B, M, HW), dtype=np.uint8)
        self._dirty_cells = np.zeros((B, M, HW), dtype=np.int32)
        self._dirty_count = np.zeros((B, M), dtype=np.int64)
        self._sensed = np.zeros((B, M, HW), dtype=bool)  # the window around it is known
        # Snapshots send only what changed: the step at which each copy's cell last changed, and
        # the step of the last snapshot from s that reached d.
        self._changed = np.full((B, M, HW), -1, dtype=np.int32)
        self._synced = np.zeros((B, N, N), dtype=np.int64)
        self._outcome = StepOutcome(
            rewards=np.zeros((B, N), dtype=np.float32),
            terminated=np.zeros(B, dtype=bool),
            truncated=np.zeros(B, dtype=bool),
            coverage=np.zeros(B, dtype=np.float32),
            illegal=np.zeros((B, N), dtype=bool),
            new_cell=np.zeros((B, N), dtype=bool),
            applied_actions=np.zeros((B, N), dtype=np.int64),
        )
        w = self.options.rewards
        self._weights = np.array(
            [
                w.new_cell,
                w.frontier_approach,
                w.revisit,
                w.illegal,
                w.lazy,
                w.completion,
                w.return_home,
                w.lfusion_lambda,
                w.makespan,
            ],
            dtype=np.float64,
        )  # in the order of sim.kernels.W_*

    def __setstate__(self, state: dict[str, Any]) -> None:
        # Pickle stores views as separate arrays: with one shared map, the ground truth must be
        # the shared copy itself again (a checkpointed env keeps counting coverage).
        self.__dict__.update(state)
        if not self.per_agent:
            self.gt_explored = self.explored[:, 0]
        self._obs_stale[:] = True
        self._gens, self._gen_src = None, []

    def __getstate__(self) -> dict[str, Any]:
        state = self.__dict__.copy()
        state["_gens"], state["_gen_src"], state["_obs"] = None, [], None  # rebuilt on demand
        return state

    # ------------------------------------------------------------------ loading

    def load(self, b: int, scn: Scenario, rng: np.random.Generator | None = None) -> Scenario:
        """Put scenario ``scn`` into environment ``b`` and reset that environment's state; returns
        the scenario as flown (with the obstacles hidden this episode marked undeclared).

        With observation noise, the episode's noise generator is drawn from ``rng`` here, so the
        noise of the observation returned at the end of an episode (which the single env makes
        and the vector env skips) does not shift the next episode's random stream. Then, in this
        order and only when set, the hidden obstacles and the losses are drawn from ``rng``.
        """
        return self.load_many(np.array([b]), [scn], None if rng is None else [rng])[0]

    def load_many(
        self,
        envs: npt.NDArray[np.int64],
        scenarios: Sequence[Scenario],
        rngs: Sequence[np.random.Generator] | None = None,
        typed: Any = None,
    ) -> list[Scenario]:
        """:meth:`load` of ``scenarios[k]`` into environment ``envs[k]``, each drawing from its
        generator ``rngs[k]``, in one compiled call (``typed``: when the caller keeps one, the
        numba typed list of every environment's generator, so that ``typed[envs[k]]`` is
        ``rngs[k]``)."""
        opts, N, H, W = self.options, self.N, self.H, self.W
        envs = np.asarray(envs, dtype=np.int64)
        for scn in scenarios:
            if scn.shape != (H, W) or scn.num_agents != N:
                raise ValueError(
                    f"scenario {scn.name!r} is {scn.shape} with {scn.num_agents} agents; this "
                    f"world is {(H, W)} with {N}"
                )
        if rngs is None:
            if opts.obs_noise > 0.0 or opts.hidden_obstacles > 0.0 or opts.lose_uavs:
                raise ValueError("observation noise, hidden obstacles and losses need a generator")
            rngs = [self._no_draws] * len(envs)
        if opts.lose_uavs:
            check_losses(N, opts.lose_uavs)
        gens, index = self._generators_of(envs, rngs, typed)
        if opts.obs_noise > 0.0:  # first of each episode's draws (see load)
            for b, rng in zip(envs, rngs, strict=True):
                self._noise_rngs[b] = np.random.default_rng(int(rng.integers(0, 2**63)))
        count = len(envs)
        grids = np.empty((count, H, W), dtype=bool)
        declared = np.empty((count, H, W), dtype=bool)
        areas = np.empty((count, 2), dtype=np.int64)
        cells = np.empty((count, N + 1), dtype=np.int64)
        budgets = np.empty(count, dtype=np.int64)
        for k, scn in enumerate(scenarios):
            grids[k] = scn.obstacles
            declared[k] = scn.declared_obstacles
            areas[k] = scn.area or (H, W)
            cells[k, 0] = scn.base[0] * W + scn.base[1]
            cells[k, 1:] = [r * W + c for r, c in scn.starts]
            budgets[k] = scn.max_steps
            self.names[int(envs[k])] = scn.name
        loading.load_envs(
            envs, gens, index, grids, declared, areas, cells, budgets, opts.hidden_obstacles,
            opts.sense_radius, opts.lose_uavs, *LOSS_WINDOW, opts.return_margin, self.per_agent,
            self.holder, self.obstacles.reshape(self.B, -1), self.free, self.base,
            self.base_flat, self.max_steps, self.nbr, self.dist_home, self.home_action,
            self.free_count, self.lower_bound, self.survivor_lb, self.declared, self.sensing,
            self.lost_at, self.pos, self.pos_rc, self.phase, self.t, self.explored, self.visits,
            self.lfusion, self.left, self.known, self.reach, self.alive, self.present,
            self.gt_explored, self.gt_left, self.visited_by, self.owner, self.makespan,
            self.illegal_count, self.returns, self._queue_cell, self._queue_count,
            self._obs_stale, self._sensed, self._changed, self._synced,
        )  # fmt: skip
        if opts.hidden_obstacles == 0.0:
            return list(scenarios)
        # as flown: the obstacles hidden this episode marked undeclared
        return [
            Scenario._valid_by_construction(
                scn.name,
                scn.obstacles,
                scn.starts,
                scn.base,
                scn.max_steps,
                self.declared[b].reshape(H, W).copy(),
                scn.area,
            )
            for b, scn in zip(envs, scenarios, strict=True)
        ]

    # ------------------------------------------------------------------ queries

    def positions_rc(self) -> npt.NDArray[np.int64]:
        """``int64 [B, N, 2]`` (row, col) of every UAV (a copy)."""
        return self.pos_rc.copy()

    def coverage(self) -> npt.NDArray[np.float32]:
        """Ground-truth coverage ``float32 [B]``."""
        return (1.0 - self.gt_left / self.free_count).astype(np.float32)

    def action_masks(self) -> ActionMask:
        """``int8 [B, N, 5]`` (1 legal): WAIT always; a move unless off grid, onto an obstacle or
        onto a cell another UAV occupies now (the base cell excepted; a lost UAV whose lease
        lapsed occupies nothing). DONE and lost agents: WAIT only."""
        mask = np.empty((self.B, self.N, NUM_ACTIONS), dtype=ACTION_MASK_DTYPE)
        kernels.action_masks(
            self.pos, self.phase, self.nbr, self.base_flat, self.alive, self.present, mask
        )
        return mask

    def observe(
        self, out: npt.NDArray[Any] | None = None, dtype: npt.DTypeLike = np.float32
    ) -> npt.NDArray[Any]:
        """Every agent's observation ``[B, N, 7, H, W]`` through the one builder (``float32``,
        or its ``uint8`` fixed-point encoding; ``out``'s dtype wins when given)."""
        B, N, H, W = self.B, self.N, self.H, self.W
        if self.options.obs_noise > 0.0:  # fresh noise every call: nothing to keep
            flips = np.stack(
                [rng.random((N, H * W)) < self.options.obs_noise for rng in self._noise_rngs]  # type: ignore[union-attr]
            )
            explored = np.broadcast_to(self.explored, (B, N, H * W)) ^ flips
            if out is None:
                out = np.empty((B, N, NUM_CHANNELS, H, W), dtype=dtype)
            return self._build(out, slice(None), explored)
        kept = self.kept_observations(dtype if out is None else out.dtype)
        if out is None:
            return kept.copy()
        np.copyto(out, kept)
        return out

    def kept_observations(self, dtype: npt.DTypeLike = np.float32) -> npt.NDArray[Any]:
        """What :meth:`observe` returns, without the copy: the world's own buffer, brought up to
        date and handed out read-only (the next call overwrites it). Not with observation
        noise, which is drawn afresh for every call."""
        B, N, H, W = self.B, self.N, self.H, self.W
        if self.options.obs_noise > 0.0:
            raise ValueError("observations with noise are drawn afresh: use observe()")
        kind = np.dtype(dtype)
        if self._obs is None or self._obs.dtype != kind:
            self._obs = np.empty((B, N, NUM_CHANNELS, H, W), dtype=kind)
            self._obs_stale[:] = True
        obs = self._obs
        stale = np.flatnonzero(self._obs_stale)
        if len(stale) == B:
            self._build(obs, slice(None), self.explored)
        elif len(stale):
            obs[stale] = self._build(np.empty_like(obs[: len(stale)]), stale, self.explored[stale])
        # one, one visit, the phases: in the fixed-point encoding or in float32
        scale: tuple[int, float, npt.NDArray[Any]] = (
            (OBS_FIXED_POINT, OBS_FIXED_POINT / VISIT_NORM, PHASE_FIXED)
            if kind == np.uint8
            else (1, 1 / VISIT_NORM, PHASE_VALUES)
        )
        kernels.observe_update(
            obs.reshape(B, N, NUM_CHANNELS, H * W), self._obs_stale, self.explored, self.known,
            self.lfusion, self.pos, self.phase, self.present, self.base_flat, *scale, W,
            self._prev_pos, self._prev_present, self._dirty_mark, self._dirty_cells,
            self._dirty_count,
        )  # fmt: skip
        self._obs_stale[:] = False
        view = obs.view()
        view.flags.writeable = False
        return view

    def forget_observations(self) -> None:
        """Free the kept observations (the next call builds them in full)."""
        self._obs = None

    def _build(
        self, out: npt.NDArray[Any], envs: Any, explored: npt.NDArray[np.bool_]
    ) -> npt.NDArray[Any]:
        """The builder on environments ``envs`` (an index or a slice), in the world's own flat
        layout; ``explored`` is theirs, as observed."""
        present = self.present[envs]
        return fill_observations(
            out,
            self.known[envs],
            explored,
            self.lfusion[envs],
            self.pos[envs],
            self.phase[envs],
            self.base_flat[envs],
            None if present.all() else present,
        )

    def state(self) -> npt.NDArray[np.float32]:
        """Global state for a centralized critic, ``float32 [B, C_s, H, W]`` with the channels of
        :func:`state_channel_names` (ground-truth maps)."""
        B, N, H, W = self.B, self.N, self.H, self.W
        out = np.zeros((B, 6 + 2 * N, H * W), dtype=np.float32)
        out[:, 0] = ~self.free
        out[:, 1] = self.gt_explored
        out[:, 2] = frontier_of(self.gt_explored.reshape(B, H, W), self.obstacles).reshape(B, H * W)
        lf = _gt_lfusion(self) if self.per_agent else self.lfusion[:, 0]
        out[:, 3] = np.minimum(lf, VISIT_NORM) / VISIT_NORM
        out[np.arange(B), 4, self.base_flat] = 1.0
        out[:, 5] = ((self.max_steps - self.t) / self.max_steps)[:, None]
        bi = np.repeat(np.arange(B), N)
        ch = np.tile(6 + np.arange(N), B)
        out[bi, ch, self.pos.reshape(-1)] = 1.0
        out[:, 6 + N :] = PHASE_VALUES[self.phase][:, :, None]
        return out.reshape(B, 6 + 2 * N, H, W)

    def episode_stats(self, b: int, terminated: bool, truncated: bool) -> EpisodeStats:
        """Metrics of environment ``b``'s current episode."""
        return self.episode_stats_many(
            np.array([b]), np.array([terminated]), np.array([truncated])
        )[0]

    def episode_stats_many(
        self,
        envs: npt.NDArray[np.int64],
        terminated: npt.NDArray[np.bool_],
        truncated: npt.NDArray[np.bool_],
    ) -> list[EpisodeStats]:
        """:meth:`episode_stats` of environments ``envs`` (their cell counts in one compiled
        call)."""
        envs = np.asarray(envs, dtype=np.int64)
        if not len(envs):
            return []
        counts = np.zeros((len(envs), kernels.COUNT_CELLS + self.N), dtype=np.int64)
        kernels.episode_counts(
            envs, self.gt_explored, self.visited_by, self.free, self.declared, self.known,
            self.owner, counts,
        )  # fmt: skip
        # every number as a Python list in one numpy call each, over the batch
        explored, multi, hidden, found = counts[:, : kernels.COUNT_CELLS].T.tolist()
        done = self.phase[envs] == DONE
        lost = self.lost_at[envs] >= 0
        coverage = (1.0 - self.gt_left[envs] / self.free_count[envs]).tolist()
        makespan = self.makespan[envs].tolist()
        owners = self.owner[envs].reshape(len(envs), self.H, self.W)
        columns = zip(
            envs.tolist(), coverage, explored, multi, hidden, found, makespan,
            self.t[envs].tolist(), self.lower_bound[envs].tolist(),
            self.survivor_lb[envs].tolist(), lost.tolist(), done.tolist(),
            done.sum(axis=1).tolist(), (done | lost).all(axis=1).tolist(),
            self.illegal_count[envs].sum(axis=1).tolist(), self.returns[envs].tolist(),
            counts[:, kernels.COUNT_CELLS :].tolist(), np.asarray(terminated).tolist(),
            np.asarray(truncated).tolist(), owners,
            strict=True,
        )  # fmt: skip
        return [
            EpisodeStats(
                env_index=b,
                scenario=self.names[b],
                coverage=cov,
                overlap=n_multi / max(1, n_explored),
                makespan=span if span >= 0 else None,
                steps=steps,
                lower_bound=lb,
                survivor_lower_bound=slb,
                lost_agents=[i for i, x in enumerate(lost_b) if x],
                hidden_obstacles=n_hidden,
                obstacles_found=n_found,
                returned=n_done,
                all_returned=all_back,  # every survivor is DONE
                returned_agents=[i for i, x in enumerate(done_b) if x],
                illegal_moves=illegal,
                episode_return=ret,
                cells_per_agent=cells,
                terminated=term,
                truncated=trunc,
                owner=owner,
            )
            for (
                b, cov, n_explored, n_multi, n_hidden, n_found, span, steps, lb, slb, lost_b,
                done_b, n_done, all_back, illegal, ret, cells, term, trunc, owner,
            ) in columns
        ]  # fmt: skip

    # ------------------------------------------------------------------ dynamics

    def step(
        self,
        actions: npt.ArrayLike,
        rngs: list[np.random.Generator] | None = None,
    ) -> StepOutcome:
        """Advance every environment by one step (``actions int [B, N]``); ``rngs`` (one per
        environment) drive the communication model's losses.

        The outcome's arrays are the world's own, overwritten by the next step: copy what you
        keep. (Fresh arrays every step cost one env about 4 us of its 40.)
        """
        B, N = self.B, self.N
        act = np.ascontiguousarray(actions, dtype=np.int64).reshape(B, N)
        lost, snap_keep = self._comm_draws(rngs)
        res = self._outcome
        opts = self.options
        ok = kernels.step(
            act, self.pos, self.phase, self.t, self.max_steps, self.nbr, self.home_action,
            self.base_flat, self.dist_home, self.explored, self.visits, self.lfusion, self.left,
            self.gt_explored, self.gt_left, self.visited_by, self.owner, self.makespan,
            self.illegal_count, self.holder, self.per_agent, opts.auto_return,
            opts.return_margin, self._weights, lost, snap_keep, self._queue_cell,
            self._queue_count, opts.comm.delay, res.rewards, res.illegal, res.new_cell,
            res.applied_actions, res.terminated, res.truncated, self.pos_rc, res.coverage,
            self.free_count, self.W, self.returns, self.obstacles.reshape(B, -1), self.known,
            self.reach, self.sensing, opts.sense_radius, self.lost_at, self.alive, self.present,
            opts.loss_lease, self._dirty_mark, self._dirty_cells, self._dirty_count,
            self._sensed, self._changed, self._synced,
        )  # fmt: skip
        if not ok:
            raise ValueError(f"actions must be in 0..{NUM_ACTIONS - 1}, got {act.tolist()}")
        return res

    def _update_phases(self, b: int) -> None:
        kernels.update_phases(
            b, self.pos, self.phase, self.t, self.max_steps, self.dist_home, self.base_flat,
            self.left, self.holder, self.options.return_margin, np.empty(self.N, dtype=bool),
            self.alive,
        )  # fmt: skip

    def _comm_draws(
        self, rngs: list[np.random.Generator] | None
    ) -> tuple[npt.NDArray[np.bool_], npt.NDArray[np.bool_]]:
        """This step's random draws of the communication model, per environment in order:
        which deltas are lost ``[B, sender, receiver]``, then which snapshots arrive."""
        comm, B, N = self.options.comm, self.B, self.N
        if not self.per_agent:
            return self._no_comm, self._no_comm
        if (comm.loss > 0.0 or comm.effective_snapshot_loss > 0.0) and rngs is None:
            raise ValueError("message loss needs the per-environment generators")
        p = comm.effective_snapshot_loss
        if comm.loss > 0.0 or (p > 0.0 and comm.snapshot_every > 0):
            # every env's draws in one compiled call, from its own generator's stream
            kernels.comm_draws(
                self._typed_generators(rngs),  # type: ignore[arg-type]
                comm.loss, comm.snapshot_every, p, self.t, self._offdiag, self._lost, self._keep,
            )  # fmt: skip
            return (self._lost if comm.loss > 0.0 else self._no_comm), self._keep
        keep = self._no_comm  # nothing to draw: every snapshot of a snapshot step arrives
        if comm.snapshot_every > 0:
            snap = ((self.t + 1) % comm.snapshot_every) == 0
            if snap.any():
                keep = np.broadcast_to(self._offdiag, (B, N, N)) & snap[:, None, None]
        return self._no_comm, np.ascontiguousarray(keep)

    def _typed_generators(self, rngs: Sequence[np.random.Generator]) -> Any:
        """``rngs`` (one per environment) as a numba typed list, built again only when a
        generator changes (building one costs about 25 us a generator)."""
        if len(rngs) != self.B:
            raise ValueError(f"{len(rngs)} generators for {self.B} environments")
        # list == compares generators by identity (they define no __eq__), in C
        if len(self._gen_src) != self.B or self._gen_src != list(rngs):
            self._gens = numba.typed.List(rngs)
            self._gen_src = list(rngs)
        return self._gens

    typed_generators = _typed_generators

    def _generators_of(
        self, envs: npt.NDArray[np.int64], rngs: Sequence[np.random.Generator], typed: Any
    ) -> tuple[Any, npt.NDArray[np.int64]]:
        """A numba typed list holding ``rngs[k]`` at ``index[k]``: the caller's list of every
        environment's generators, the world's own when ``envs`` is every environment, or else
        a fresh one of ``rngs``."""
        if typed is not None:
            return typed, envs
        if len(envs) == self.B and (envs == np.arange(self.B)).all():
            return self._typed_generators(rngs), envs
        return numba.typed.List(rngs), np.arange(len(envs))


def _gt_lfusion(world: World) -> npt.NDArray[np.int32]:
    """Ground-truth L-fusion in per-agent mode: agent i's own counters live in its own copy."""
    own = world.visits[:, np.arange(world.N), np.arange(world.N)]  # [B, N, HW]
    total: npt.NDArray[np.int32] = own.sum(axis=1, dtype=np.int32)
    return total


__all__ = [
    "DONE",
    "EXPLORING",
    "NUM_CHANNELS",
    "RETURNING",
    "EpisodeStats",
    "SimOptions",
    "StepOutcome",
    "World",
    "state_channel_names",
]
