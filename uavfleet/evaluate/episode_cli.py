"""``uavfleet sim``: run one simulated episode with a baseline, render it, print its metrics.

It lives above ``sim`` (beside the evaluation) because it combines the simulator with the
baselines, which sit on the layer above the simulator.
"""

from __future__ import annotations

import argparse
import json
import logging
from pathlib import Path
from typing import Any

import numpy as np

from uavfleet.argtypes import non_negative_int, out_folder
from uavfleet.baselines import BASELINE_NAMES, make_baseline
from uavfleet.evaluate.conditions import add_terrain_arguments, terrain_kwargs
from uavfleet.evaluate.sim_args import add_sim_arguments, comm_mode

log = logging.getLogger(__name__)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--env",
        default="random:20x20:0.1:3",
        help="spec (random:HxW:DENSITY:AGENTS[:starts=base][:steps=N]) or a scenario JSON file",
    )
    parser.add_argument(
        "--policy", default="greedy-noholes", choices=BASELINE_NAMES, help="baseline to fly"
    )
    parser.add_argument("--seed", type=non_negative_int, default=0, help="episode seed")
    parser.add_argument("--out", type=out_folder, default=None, help="folder for coverage.png")
    add_sim_arguments(parser)
    add_terrain_arguments(parser)
    parser.add_argument(
        "--no-auto-return", action="store_true", help="the policy must fly home itself"
    )
    parser.add_argument("--json", action="store_true", help="print the metrics as JSON only")


def run(args: argparse.Namespace) -> int:
    import sim
    from sim.render import save_coverage_figure

    comm = comm_mode(args)
    options: dict[str, Any] = {"comm": comm, "obs_noise": args.obs_noise}
    options.update(terrain_kwargs(args))
    if comm == "per-agent":
        options.update(comm_loss=args.comm_loss, comm_delay=args.comm_delay)
    env = sim.make_env(args.env, render_mode="ansi", auto_return=not args.no_auto_return, **options)
    policy = make_baseline(args.policy)
    obs, infos = env.reset(seed=args.seed)
    assert env.scenario is not None
    policy.reset(env.scenario, args.seed)
    agents = list(env.possible_agents)
    tracks: list[list[tuple[int, int]]] = [[tuple(p)] for p in env.world.positions_rc()[0]]
    metrics: dict[str, Any] | None = None
    while env.agents:
        stacked = np.stack([obs[a] for a in agents])
        masks = np.stack([infos[a]["action_mask"] for a in agents])
        actions = policy.act(stacked, masks)
        obs, _, _, _, infos = env.step({a: int(actions[i]) for i, a in enumerate(agents)})
        for i, p in enumerate(env.world.positions_rc()[0]):
            tracks[i].append(tuple(p))
        metrics = env.last_metrics
    assert metrics is not None
    owner = metrics.pop("owner")
    if not args.json:
        print(env.render())
    print(json.dumps(metrics, indent=None if args.json else 1))
    if args.out is not None:
        path = save_coverage_figure(
            Path(args.out) / "coverage.png",
            env.world.obstacles[0],
            owner,
            (int(env.world.base[0, 0]), int(env.world.base[0, 1])),
            tracks=[np.array(t) for t in tracks],
            title=f"{policy.name} on {env.scenario.name}: "
            f"coverage {metrics['coverage']:.0%}, {metrics['steps']} steps",
        )
        if not args.json:
            print(f"wrote {path}")
    return 0
