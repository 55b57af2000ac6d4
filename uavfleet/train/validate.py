"""A short validation loop for exported policies, on maps of their own (not an evaluation
suite's): used to choose a card's ``decision`` and ``temperature`` without tuning on the suite.

    python -m uavfleet.train.validate POLICY_DIR [--maps 30] [--seed 40000]
    python -m uavfleet.train.validate --write-suite runs/val-20x20.json --maps 100

The second form writes the maps as a suite file, for ``uavfleet eval --suite FILE`` (the
fine-tuning comparisons of docs/training.md fly these 100 maps).

The benchmark proper is ``uavfleet eval`` (uavfleet.evaluate); this only runs the exported file
on ``sim.make_vector_env(list_of_scenarios)`` with the runtime's own ``act``.
"""

from __future__ import annotations

import argparse
import dataclasses
from pathlib import Path
from typing import Any

import numpy as np

from uavfleet.argtypes import non_negative_int, out_file, positive_int
from uavfleet.core.scenario import Scenario, generate_scenario, save_suite


def validation_scenarios(
    count: int, seed: int = 40_000, shape: tuple[int, int] = (20, 20), agents: int = 3
) -> list[Scenario]:
    """Random maps (10 % obstacles) from seeds ``seed + i``: far from training seeds (small) and
    from the built-in suites' (20 000-23 999)."""
    return [
        generate_scenario(np.random.default_rng(seed + i), *shape, 0.1, agents, name=f"val-{i:03d}")
        for i in range(count)
    ]


def run_policy(
    runtime: Any, scenarios: list[Scenario], seed: int = 0, **comm: Any
) -> dict[str, float]:
    """One episode per scenario with ``runtime.act`` (its card's decision); summary figures."""
    import sim
    from uavfleet.evaluate.runner import fly_episodes
    from uavfleet.evaluate.table import median_with_failures

    grid = runtime.grid_shape
    padded = [s.padded(*grid) for s in scenarios]
    env = sim.make_vector_env(padded, num_envs=len(padded), **comm)
    obs = env.reset(seed=seed)
    runtime.reset(padded[0], seed)
    eps = fly_episodes(env, [runtime] * len(padded), obs)
    cov = np.array([e.coverage for e in eps])
    ratios = [e.makespan / e.lower_bound for e in eps if e.makespan is not None]
    median = median_with_failures(ratios, len(eps) - len(ratios))
    return {
        "maps": len(eps),
        "coverage_mean": float(cov.mean()),
        "full_coverage_rate": float((cov >= 1.0).mean()),
        "makespan_ratio_median": float("nan") if median is None else median,
        "overlap_mean": float(np.mean([e.overlap for e in eps])),
    }


def main() -> None:
    from uavfleet.onboard.runtime import PolicyRuntime

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("policy", type=Path, nargs="?")
    parser.add_argument("--maps", type=positive_int, default=30)
    parser.add_argument("--seed", type=non_negative_int, default=40_000)
    parser.add_argument("--temperatures", default="1.0,0.5,0.3")
    parser.add_argument(
        "--write-suite",
        type=out_file,
        metavar="FILE",
        help="write the maps as a suite file and stop",
    )
    args = parser.parse_args()
    scenarios = validation_scenarios(args.maps, args.seed)
    if args.write_suite is not None:
        if args.write_suite.exists():
            parser.error(
                f"--write-suite {args.write_suite}: already exists; remove it or give another FILE"
            )
        args.write_suite.parent.mkdir(parents=True, exist_ok=True)
        save_suite(args.write_suite, scenarios)
        print(f"wrote {len(scenarios)} maps to {args.write_suite}")
        return
    if args.policy is None:
        parser.error("give a POLICY_DIR (or --write-suite FILE)")
    runtime = PolicyRuntime.load(args.policy)
    choices = [("greedy", 1.0)] + [
        ("sample", float(t)) for t in args.temperatures.split(",") if t.strip()
    ]
    for decision, temperature in choices:
        runtime.card = dataclasses.replace(runtime.card, decision=decision, temperature=temperature)
        res = run_policy(runtime, scenarios)
        print(
            f"{decision:6s} T={temperature:<4} " + " ".join(f"{k}={v:.4g}" for k, v in res.items()),
            flush=True,
        )


if __name__ == "__main__":
    main()
