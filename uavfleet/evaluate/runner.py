"""Run methods (baselines and learned policies) on a list of scenarios in the simulator.

Every method sees the same scenarios with the same seeds: scenario ``g`` of repeat ``s`` runs in
an environment seeded ``base_seed + 100_000 * s + g`` (the vector env gives env ``i`` of a batch
reset with seed ``x`` the seed ``x + i``, so a chunk starting at ``g0`` is reset with
``base_seed + 100_000 * s + g0``), and the policy is reset with that same number. Scenarios run
in fixed chunks, so results do not depend on how many worker processes share the chunks.
"""

from __future__ import annotations

import logging
import multiprocessing
import os
from collections.abc import Callable, Sequence
from concurrent.futures import Future, ProcessPoolExecutor, as_completed
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from uavfleet.baselines import make_baseline
from uavfleet.baselines.fallback import FrontierFallback
from uavfleet.core import Cell, Policy, Scenario, UavfleetError
from uavfleet.core.card import AreaLimits
from uavfleet.core.grid import ActionMask, move
from uavfleet.ray_cluster import check_engine

log = logging.getLogger(__name__)

SEED_STRIDE = 100_000
"""Seeds of repeat ``s`` start at ``base_seed + s * SEED_STRIDE`` (suites stay below this)."""


class EvalError(UavfleetError, ValueError):
    """An evaluation that cannot run as asked (a policy that does not fit the maps, ...)."""


@dataclass(frozen=True)
class MethodSpec:
    """What to evaluate: a baseline by name, or an exported policy folder."""

    name: str
    """Method name in the results: the baseline name or the policy folder's name."""
    baseline: str | None = None
    policy_dir: str | None = None
    fallback: int | None = None
    """Wrap a learned policy in :class:`FrontierFallback` with this patience."""
    grid_shape: tuple[int, int] | None = None
    """A fixed-grid learned policy's grid: scenarios are padded with obstacles to it."""
    limits: AreaLimits | None = None
    """A size-agnostic learned policy's limits: scenarios fly as they are, within them."""

    @classmethod
    def for_baseline(cls, name: str) -> MethodSpec:
        make_baseline(name)  # validate early, in the parent process
        return cls(name=name, baseline=name)

    @classmethod
    def for_policy(cls, directory: str | Path, fallback: int | None = None) -> MethodSpec:
        """Load the policy once here to check it and learn its grid (raises its PolicyError)."""
        runtime = _load_runtime(str(directory), None)
        grid = (int(runtime.grid_shape[0]), int(runtime.grid_shape[1]))
        return cls(
            name=Path(directory).resolve().name,
            policy_dir=str(directory),
            fallback=fallback,
            grid_shape=None if runtime.size_agnostic else grid,
            limits=runtime.card.limits,
        )


@dataclass(frozen=True)
class EvalOptions:
    """Simulator conditions and seeding, the same for every method."""

    comm: str = "shared"
    comm_loss: float = 0.0
    comm_delay: int = 0
    obs_noise: float = 0.0
    auto_return: bool = True
    seeds: int = 1
    base_seed: int = 0
    chunk_size: int = 10
    hidden_obstacles: float = 0.0
    sense_radius: int = 1
    lose_uavs: int = 0

    def sim_kwargs(self) -> dict[str, Any]:
        return {
            "comm": self.comm,
            "comm_loss": self.comm_loss,
            "comm_delay": self.comm_delay,
            "obs_noise": self.obs_noise,
            "auto_return": self.auto_return,
            "hidden_obstacles": self.hidden_obstacles,
            "sense_radius": self.sense_radius,
            "lose_uavs": self.lose_uavs,
        }


@dataclass
class _Task:
    method: MethodSpec
    method_index: int
    repeat: int
    first: int
    scenarios: list[Scenario]
    options: EvalOptions
    keep_owner: bool = False


@dataclass
class EvalResult:
    rows: list[dict[str, Any]]
    """One per (method, scenario, repeat), in method, repeat, scenario order."""
    owners: dict[str, npt.NDArray[np.int16]] = field(default_factory=dict)
    """Method -> owner map of scenario 0, repeat 0 (cropped to the scenario)."""


# --------------------------------------------------------------------------- policies


def _load_runtime(
    directory: str, expect_grid: tuple[int, int] | None, hidden_terrain: bool = False
) -> Any:
    try:
        from uavfleet.onboard.runtime import PolicyRuntime
    except ImportError as exc:  # pragma: no cover - the runtime ships with the package
        raise EvalError(f"learned policies need uavfleet.onboard.runtime: {exc}") from None
    return PolicyRuntime.load(directory, expect_grid=expect_grid, hidden_terrain=hidden_terrain)


class FallbackPolicy:
    """A policy whose agents each run through a :class:`FrontierFallback`; counts how many
    decisions the fallback took."""

    def __init__(self, inner: Policy, patience: int) -> None:
        self.inner = inner
        self.name = inner.name
        self.patience = patience
        self.fallbacks: list[FrontierFallback] = []
        self.fallback_decisions = 0
        self.decisions = 0

    def reset(self, scenario: Scenario, seed: int) -> None:
        self.inner.reset(scenario, seed)
        self.fallbacks = [
            FrontierFallback(self.patience, seed=seed * 1000 + i)
            for i in range(scenario.num_agents)
        ]
        self.fallback_decisions = 0
        self.decisions = 0

    def act(self, obs: npt.NDArray[np.float32], masks: ActionMask) -> npt.NDArray[np.int64]:
        actions = np.asarray(self.inner.act(obs, masks), dtype=np.int64).copy()
        width = obs.shape[-1]
        chosen: set[Cell] = set()
        for i, fb in enumerate(self.fallbacks):
            action, used = fb.choose(obs[i], masks[i], int(actions[i]))
            here = divmod(int(np.argmax(obs[i, 1])), width)
            nxt = move(here, action)
            if used and action != 0 and nxt in chosen:
                action = 0  # a teammate claimed that cell first (the mesh's next-cell claim)
            if action != 0:
                chosen.add(nxt)
            actions[i] = action
            self.fallback_decisions += int(used)
            self.decisions += 1
        return actions


def _make_policies(spec: MethodSpec, count: int, hidden_terrain: bool) -> list[Policy]:
    if spec.baseline is not None:
        return [make_baseline(spec.baseline) for _ in range(count)]
    assert spec.policy_dir is not None
    # A runtime is a pure function of the observation: one instance serves every env.
    runtime = _load_runtime(spec.policy_dir, spec.grid_shape, hidden_terrain)
    if spec.fallback is None:
        return [runtime] * count
    return [FallbackPolicy(runtime, spec.fallback) for _ in range(count)]


def fit_scenarios(spec: MethodSpec, scenarios: Sequence[Scenario]) -> list[Scenario]:
    """Scenarios as this method sees them: padded with obstacles to a fixed-grid policy's grid,
    as they are for a size-agnostic one (refused beyond its limits) and for a baseline."""
    if spec.limits is not None:
        for scn in scenarios:
            refusal = spec.limits.refusal(*scn.shape, scn.num_agents)
            if refusal is not None:
                raise EvalError(f"policy {spec.name!r}, scenario {scn.name!r}: {refusal}")
    if spec.grid_shape is None:
        return list(scenarios)
    rows, cols = spec.grid_shape
    out = []
    for scn in scenarios:
        h, w = scn.shape
        if h > rows or w > cols:
            raise EvalError(
                f"policy {spec.name!r} was trained on {rows}x{cols} grids and cannot fly "
                f"scenario {scn.name!r} ({h}x{w})"
            )
        out.append(scn.padded(rows, cols))
    return out


# --------------------------------------------------------------------------- one chunk


def fly_episodes(env: Any, policies: Sequence[Policy], obs: npt.NDArray[Any]) -> list[Any]:
    """Step the vector ``env``, just reset to ``obs``, with ``policies[k]`` flying environment
    k (one policy object may fly several) until each has ended an episode; the first episode's
    ``EpisodeStats`` of every environment, in order. Finished environments wait meanwhile."""
    b = env.num_envs
    stats: dict[int, Any] = {}
    limit = max(s.max_steps for s in env.scenarios) + 1
    actions = np.zeros((b, env.num_agents), dtype=np.int64)
    for _ in range(limit):
        masks = env.action_masks()
        for k, policy in enumerate(policies):
            actions[k] = 0 if k in stats else policy.act(obs[k], masks[k])
        out = env.step(actions)
        obs = out.obs
        for ep in out.episodes:
            stats.setdefault(ep.env_index, ep)
        if len(stats) == b:
            return [stats[k] for k in range(b)]
    raise EvalError("an episode did not end within its step budget")  # pragma: no cover


def run_chunk(task: _Task) -> tuple[list[dict[str, Any]], npt.NDArray[np.int16] | None]:
    """Run one episode of each scenario of the chunk; rows in scenario order."""
    import sim  # the simulator is needed only where episodes run

    spec, opts = task.method, task.options
    originals = task.scenarios
    scenarios = fit_scenarios(spec, originals)
    b = len(scenarios)
    seed0 = opts.base_seed + SEED_STRIDE * task.repeat + task.first
    env = sim.make_vector_env(scenarios, num_envs=b, **opts.sim_kwargs())
    obs = env.reset(seed=seed0)
    # the scenarios as flown: a planner sees only the obstacles declared this episode
    flown = [s for s in env.scenarios if s is not None]
    hidden = any(s.hidden_count for s in flown)
    policies = _make_policies(spec, b, hidden)
    for k, (policy, scn) in enumerate(zip(policies, flown, strict=True)):
        policy.reset(scn, seed0 + k)
    stats = fly_episodes(env, policies, obs)
    env.close()
    rows = []
    for k in range(b):
        ep, scn = stats[k], originals[k]
        policy = policies[k]
        rows.append(
            {
                "method": spec.name,
                "scenario": scn.name,
                "scenario_index": task.first + k,
                "repeat": task.repeat,
                "seed": seed0 + k,
                "coverage": float(ep.coverage),
                "overlap": float(ep.overlap),
                "makespan": ep.makespan,
                "steps": int(ep.steps),
                "lower_bound": int(ep.lower_bound),
                "makespan_ratio": (
                    ep.makespan / ep.lower_bound
                    if ep.makespan is not None and ep.lower_bound > 0
                    else None
                ),
                "survivor_lower_bound": int(ep.survivor_lower_bound),
                "survivor_ratio": (
                    ep.makespan / ep.survivor_lower_bound
                    if ep.makespan is not None and ep.survivor_lower_bound > 0
                    else None
                ),
                "lost_agents": list(ep.lost_agents),
                "hidden_obstacles": int(ep.hidden_obstacles),
                "obstacles_found": int(ep.obstacles_found),
                "returned": int(ep.returned),
                "all_returned": bool(ep.all_returned),
                "illegal_moves": int(ep.illegal_moves),
                "cells_per_agent": list(ep.cells_per_agent),
                "fallback_decisions": (
                    policy.fallback_decisions if isinstance(policy, FallbackPolicy) else None
                ),
                "decisions": policy.decisions if isinstance(policy, FallbackPolicy) else None,
                "comm": opts.comm,
                "comm_loss": opts.comm_loss,
                "comm_delay": opts.comm_delay,
                "obs_noise": opts.obs_noise,
                "hidden_share": opts.hidden_obstacles,
                "sense_radius": opts.sense_radius,
                "lose_uavs": opts.lose_uavs,
            }
        )
    owner = None
    if task.keep_owner:
        h, w = originals[0].shape
        owner = np.asarray(stats[0].owner)[:h, :w].astype(np.int16)
    return rows, owner


# --------------------------------------------------------------------------- all of it


def _chunks(scenarios: Sequence[Scenario], size: int) -> list[tuple[int, list[Scenario]]]:
    """Consecutive runs of at most ``size`` scenarios sharing a grid shape and agent count."""
    out: list[tuple[int, list[Scenario]]] = []
    for g, scn in enumerate(scenarios):
        if out:
            items = out[-1][1]
            same = items[0].shape == scn.shape and items[0].num_agents == scn.num_agents
            if same and len(items) < size:
                items.append(scn)
                continue
        out.append((g, [scn]))
    return out


def default_workers(tasks: int, episodes: int) -> int:
    """Two processes when there is enough work to pay for starting them, else one."""
    cores = os.cpu_count() or 1
    return 2 if cores >= 2 and tasks >= 2 and episodes >= 40 else 1


def evaluate(
    methods: Sequence[MethodSpec],
    scenarios: Sequence[Scenario],
    options: EvalOptions,
    *,
    workers: int | None = None,
    progress: Callable[[int], None] | None = None,
    engine: str = "local",
    ray_address: str | None = None,
) -> EvalResult:
    """Run every method on every scenario ``options.seeds`` times; ``progress(n)`` is called as
    each chunk of n episodes finishes. ``engine="ray"`` runs the chunks as Ray tasks (at
    ``ray_address``, or on a local instance of ``workers`` CPUs): the same rows."""
    if not methods:
        raise EvalError("nothing to evaluate: give --baselines and/or --policy")
    if not scenarios:
        raise EvalError("the suite has no scenarios")
    names = [m.name for m in methods]
    if len(set(names)) != len(names):
        raise EvalError(f"two methods share a name: {names}; rename a policy folder")
    check_engine(engine, ray_address)
    if options.seeds < 1:
        raise EvalError(f"--seeds must be at least 1, got {options.seeds}")
    for spec in methods:
        fit_scenarios(spec, scenarios[:1] if spec.policy_dir is None else scenarios)
    tasks = [
        _Task(spec, m, s, first, items, options, keep_owner=(s == 0 and first == 0))
        for m, spec in enumerate(methods)
        for s in range(options.seeds)
        for first, items in _chunks(scenarios, options.chunk_size)
    ]
    episodes = sum(len(t.scenarios) for t in tasks)
    n_workers = default_workers(len(tasks), episodes) if workers is None else max(1, workers)
    results: list[Any] = [None] * len(tasks)
    if engine == "ray":
        from uavfleet.evaluate.ray_engine import run_on_ray

        results = run_on_ray(
            run_chunk,
            tasks,
            address=ray_address,
            num_cpus=workers,
            progress=(lambda i: progress(len(tasks[i].scenarios))) if progress else None,
        )
    elif n_workers == 1:
        for i, task in enumerate(tasks):
            results[i] = run_chunk(task)
            if progress:
                progress(len(task.scenarios))
    else:
        # spawn: a fresh interpreter per worker (safe with torch, which forks badly).
        ctx = multiprocessing.get_context("spawn")
        with ProcessPoolExecutor(max_workers=n_workers, mp_context=ctx) as pool:
            futures: dict[Future[Any], int] = {
                pool.submit(run_chunk, t): i for i, t in enumerate(tasks)
            }
            for fut in as_completed(futures):
                i = futures[fut]
                results[i] = fut.result()
                if progress:
                    progress(len(tasks[i].scenarios))
    rows: list[dict[str, Any]] = []
    owners: dict[str, npt.NDArray[np.int16]] = {}
    for task, (chunk_rows, owner) in zip(tasks, results, strict=True):
        rows.extend(chunk_rows)
        if owner is not None:
            owners[task.method.name] = owner
    rows.sort(key=lambda r: (_method_order(methods, r["method"]), r["repeat"], r["scenario_index"]))
    return EvalResult(rows, owners)


def _method_order(methods: Sequence[MethodSpec], name: str) -> int:
    return next(i for i, m in enumerate(methods) if m.name == name)


def with_loss(options: EvalOptions, loss: float) -> EvalOptions:
    """The same options under the per-agent communication model with loss rate ``loss``."""
    return replace(options, comm="per-agent", comm_loss=float(loss))
