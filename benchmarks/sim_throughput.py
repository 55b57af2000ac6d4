"""Simulator throughput: env-steps/s and agent-steps/s through the PettingZoo ParallelEnv and the
batched vector env, side by side in one run (random 20x20 maps, 10 % obstacles, 3 agents, every
reward term on, full observations).

    .venv/bin/python benchmarks/sim_throughput.py [--spec random:20x20:0.1:3] [--seconds 4]

The first rows show what unknown terrain costs the batched env (B = 256, uint8, reused buffer):
the plain batch; every obstacle hidden and sensed at radius 1 with one UAV lost per episode
(shared map); per-agent maps with 10 % delta loss and 2 steps of delay alone; and both together
(the ``robust-20x20`` conditions), each twice to show the noise of a shared machine.

"uint8" rows use ``obs_dtype="uint8"``: the same observations in the builder's lossless
fixed-point encoding (value * 12), a quarter of the bytes. "(reused)" rows hand out the world's
own kept observations (read-only, no copy); the others a fresh copy each step.

"env-steps/s" counts environment steps: one batched step of B environments counts B (and an
agent step is one UAV's step, N per environment step).

Actions are uniform random over the 5 actions (the same for both envs), so episodes run to the
500-step budget and the automatic reset (a fresh random map) is part of the measurement.
"env-steps/cpu-s" divides by this process's CPU time instead of wall time: on a shared machine it
shows what the code costs when other jobs take turns on the cores.
"""

from __future__ import annotations

import argparse
import os
import platform
import time
from collections.abc import Callable
from typing import Any

import numpy as np

import sim
from uavfleet.core.observation import fill_observations


def bench_parallel(spec: str, seconds: float, seed: int) -> tuple[float, float, int]:
    env = sim.make_env(spec)
    env.reset(seed=seed)
    agents = env.possible_agents
    rng = np.random.default_rng(seed)
    actions = rng.integers(0, 5, (4096, len(agents)))
    dicts = [{agent: int(a[i]) for i, agent in enumerate(agents)} for a in actions]
    steps = 0
    start, cpu = time.perf_counter(), time.process_time()
    while True:
        env.step(dicts[steps % len(dicts)])
        if not env.agents:
            env.reset()
        steps += 1
        if steps % 256 == 0 and time.perf_counter() - start > seconds:
            break
    wall, cpu = time.perf_counter() - start, time.process_time() - cpu
    return steps / wall, steps / cpu, len(agents)


TERRAIN: dict[str, object] = {"hidden_obstacles": 1.0, "sense_radius": 1, "lose_uavs": 1}
LOSSY_MAPS: dict[str, object] = {"comm": "per-agent", "comm_loss": 0.1, "comm_delay": 2}
#: label -> make_vector_env options; the last is the robust-20x20 conditions
FACTOR_ROWS: dict[str, dict[str, object]] = {
    "": {},
    ", hidden+sensing+lost": TERRAIN,
    ", lossy per-agent maps": LOSSY_MAPS,
    ", all (robust-20x20)": {**TERRAIN, **LOSSY_MAPS},
}


def bench_vector(
    spec: str,
    num_envs: int,
    seconds: float,
    seed: int,
    reuse: bool,
    obs_dtype: str,
    **options: Any,
) -> tuple[float, float, int]:
    venv = sim.make_vector_env(
        spec, num_envs=num_envs, reuse_obs_buffer=reuse, obs_dtype=obs_dtype, **options
    )
    venv.reset(seed=seed)
    rng = np.random.default_rng(seed)
    actions = rng.integers(0, 5, (64, num_envs, venv.num_agents))
    for t in range(5):  # warm-up
        venv.step(actions[t])
    steps = 0
    start, cpu = time.perf_counter(), time.process_time()
    while True:
        venv.step(actions[steps % len(actions)])
        steps += 1
        if time.perf_counter() - start > seconds:
            break
    wall, cpu = time.perf_counter() - start, time.process_time() - cpu
    return steps * num_envs / wall, steps * num_envs / cpu, venv.num_agents


def bench_parts(spec: str, num_envs: int, seconds: float, seed: int) -> list[tuple[str, float]]:
    """Where a batched step goes: the rules kernel alone, the kernel plus bringing the kept
    uint8 observations up to date (what a step's observation costs), a full build of every
    observation by the builder (what the world does for an env just reset, here for all of them),
    and a scenario draw plus load (one environment's automatic reset), in microseconds."""
    venv = sim.make_vector_env(spec, num_envs=num_envs)
    venv.reset(seed=seed)
    world = venv.world
    rng = np.random.default_rng(seed)
    actions = rng.integers(0, 5, (64, num_envs, venv.num_agents))

    def per_call(fn: Callable[[int], object], most: int = 10**9) -> float:
        calls, start = 0, time.process_time()
        while time.process_time() - start < seconds / 3 and calls < most:
            fn(calls)
            calls += 1
        return (time.process_time() - start) / calls * 1e6

    rngs = venv._rngs
    fresh = np.empty((num_envs, venv.num_agents, *venv.obs_shape), dtype=np.uint8)

    def full_build(_: int) -> object:
        present = world.present
        return fill_observations(
            fresh, world.known, world.explored, world.lfusion, world.pos, world.phase,
            world.base_flat, None if present.all() else present,
        )  # fmt: skip

    def step_and_update(i: int) -> object:
        world.step(actions[i % 64], rngs)
        return world.kept_observations(np.uint8)

    # the first 300 steps of fresh episodes (later, budget-forced returns make steps cheaper)
    kernel = per_call(lambda i: world.step(actions[i % 64], rngs), most=300)
    venv.reset(seed=seed)
    both = per_call(step_and_update, most=300)
    return [
        (f"rules kernel, B={num_envs}", kernel),
        (f"kernel + uint8 obs update, B={num_envs}", both),
        (f"full uint8 build, B={num_envs}", per_call(full_build)),
        ("one reset (draw + load)", per_call(lambda i: venv._load(i % num_envs))),
    ]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--spec", default="random:20x20:0.1:3")
    parser.add_argument("--seconds", type=float, default=4.0, help="per configuration")
    parser.add_argument("--sizes", default="64,256,1024", help="vector env batch sizes")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument(
        "--factors-only", action="store_true", help="only the B=256 uint8 rows, without and with"
    )
    args = parser.parse_args()
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print(
        f"spec {args.spec}; python {platform.python_version()}, numpy {np.__version__}, "
        f"{os.cpu_count()} cpus, load average {load:.1f} at start"
    )
    print(f"{'env':<52}{'env-steps/s':>14}{'agent-steps/s':>16}{'env-steps/cpu-s':>18}")

    def row(label: str, rate: float, per_cpu: float, n: int) -> None:
        print(f"{label:<52}{rate:>14,.0f}{rate * n:>16,.0f}{per_cpu:>18,.0f}", flush=True)

    for label, options in FACTOR_ROWS.items():
        for _ in range(2):  # twice, to see the noise of a shared machine
            rate = bench_vector(args.spec, 256, args.seconds, args.seed, True, "uint8", **options)
            row(f"vector B=256 uint8 (reused){label}", *rate)
    if args.factors_only:
        return
    row("ParallelEnv", *bench_parallel(args.spec, args.seconds, args.seed))
    for size in (int(s) for s in args.sizes.split(",")):
        for obs_dtype in ("float32", "uint8"):
            for reuse in (False, True):
                label = f"vector B={size}" + (" uint8" if obs_dtype == "uint8" else "")
                label += " (reused obs)" if reuse else ""
                rate = bench_vector(args.spec, size, args.seconds, args.seed, reuse, obs_dtype)
                row(label, *rate)
    print("breakdown (CPU time per call):")
    for label, us in bench_parts(args.spec, 256, args.seconds, args.seed):
        print(f"  {label:<40}{us:>10,.0f} us", flush=True)


if __name__ == "__main__":
    main()
