"""``uavfleet eval``: baselines and learned policies on one seeded scenario suite.

Writes ``OUT/results.jsonl`` (one row per method, scenario and seed), ``OUT/table.md`` (the
paper's Table 1 form), ``OUT/bar_<metric>.png``, ``OUT/coverage_maps.png`` (scenario 0, every
method side by side), ``OUT/config.json`` and, with ``--sweep``, ``OUT/sweep_*.png``.
"""

from __future__ import annotations

import argparse
import json
import shlex
import sys
from collections.abc import Sequence
from dataclasses import asdict, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

from uavfleet.argtypes import (
    int_in,
    non_negative_int,
    out_folder,
    positive_int,
    refuse_overwrite,
)
from uavfleet.baselines import expand_baseline_names
from uavfleet.core.atomic import atomic_write_text
from uavfleet.evaluate.conditions import add_terrain_arguments, terrain_kwargs
from uavfleet.evaluate.robustness import (
    conditions_of,
    robustness_conditions,
    robustness_md,
    robustness_plots,
)
from uavfleet.evaluate.runner import EvalError, EvalOptions, MethodSpec, evaluate, with_loss
from uavfleet.evaluate.sim_args import add_sim_arguments, comm_mode
from uavfleet.evaluate.suites import BUILTIN_SUITES, SUITE_CONDITIONS, resolve_suite
from uavfleet.ray_cluster import add_engine_arguments, engine_session

if TYPE_CHECKING:
    from uavfleet.core import Scenario
    from uavfleet.evaluate.table import Summary

#: Most repeats per map: ten thousand runs of each map are past any use.
MAX_SEEDS = 10_000

#: What a run writes into ``--out`` and what ``--force`` allows it to replace.
OUTPUTS = ("results.jsonl", "table.md", "config.json")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--suite",
        required=True,
        help=f"a built-in suite ({', '.join(BUILTIN_SUITES)}) or a suite/scenario JSON file",
    )
    parser.add_argument(
        "--policy",
        action="append",
        default=[],
        metavar="DIR",
        help="an exported policy folder (policy.pt + card.json); repeatable",
    )
    parser.add_argument(
        "--baselines",
        default="all",
        help="comma-separated baselines (random, frontier-walk, greedy, greedy-noholes, "
        "partition), 'all' (default) or 'none'",
    )
    parser.add_argument("--out", type=out_folder, default=Path("eval-out"), help="output folder")
    parser.add_argument(
        "--force", action="store_true", help="replace the results of an earlier run in --out"
    )
    parser.add_argument(
        "--maps", type=positive_int, default=None, metavar="K", help="first K maps only"
    )
    parser.add_argument(
        # Every (method, repeat, chunk) task is listed before the first runs: a huge count
        # (a typo) would fill the memory instead of starting.
        "--seeds",
        type=int_in(1, MAX_SEEDS),
        default=1,
        metavar="S",
        help="repeats per map",
    )
    parser.add_argument("--seed", type=non_negative_int, default=0, help="base seed")
    add_sim_arguments(parser)
    add_terrain_arguments(parser)
    parser.add_argument(
        "--robustness",
        action="store_true",
        help="run each condition alone and all together (hidden obstacles, a lost UAV, lossy "
        "late maps) plus a sweep of each; writes the robustness table and robustness_*.png",
    )
    parser.add_argument(
        "--sweep",
        action="store_true",
        help="also run every loss rate of --sweep-losses and plot against it",
    )
    parser.add_argument(
        "--sweep-losses",
        default="0,0.1,0.3,0.5",
        metavar="P,P,...",
        help="loss rates of --sweep (default 0,0.1,0.3,0.5)",
    )
    parser.add_argument(
        "--fallback",
        type=non_negative_int,
        default=None,
        metavar="K",
        help="wrap learned policies in the frontier fallback with patience K",
    )
    parser.add_argument(
        "--no-auto-return",
        action="store_true",
        help="policies fly home themselves (the simulator's RTL off)",
    )
    parser.add_argument(
        "--workers",
        type=positive_int,
        default=None,
        help="worker processes (default: 2 when the run is big enough); with --engine ray and "
        "no --ray-address, the CPUs of the local Ray instance (default: all)",
    )
    add_engine_arguments(parser, "scenario chunks")
    parser.add_argument(
        "--chunk-size", type=positive_int, default=10, help="scenarios per batched environment"
    )
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    parser.add_argument(
        "--against",
        metavar="METHOD",
        action="append",
        default=[],
        help="also compare every method map by map with METHOD (a baseline's name or a policy "
        "folder's name in this run): the geometric mean of the per-map makespan ratio, with a "
        "bootstrap 90 %% interval; repeatable",
    )
    parser.add_argument(
        "--record",
        action="store_true",
        help="also write the figures into the evaluated policy's card (evaluation.runs; "
        "a run of the same command is replaced); needs exactly one --policy",
    )


def _losses(text: str) -> list[float]:
    try:
        values = [float(x) for x in text.split(",") if x.strip()]
    except ValueError:
        raise EvalError(f"--sweep-losses must be comma-separated numbers, got {text!r}") from None
    if not values or any(not 0.0 <= v <= 1.0 for v in values):
        raise EvalError(f"--sweep-losses must be probabilities in [0, 1], got {text!r}")
    return values


def _options(args: argparse.Namespace, suite: dict[str, Any]) -> EvalOptions:
    if args.comm is None and not (args.comm_loss or args.comm_delay) and "comm" in suite:
        # the suite's own map sharing, unless the command names one
        args = argparse.Namespace(**{**vars(args), **{k: suite[k] for k in _SUITE_COMM}})
    comm = comm_mode(args)
    opts = EvalOptions(
        comm=comm,
        comm_loss=args.comm_loss,
        comm_delay=args.comm_delay,
        obs_noise=args.obs_noise,
        auto_return=not args.no_auto_return,
        seeds=args.seeds,
        base_seed=args.seed,
        chunk_size=args.chunk_size,
        **terrain_kwargs(args, suite),
    )
    import sim

    sim.make_options(**opts.sim_kwargs())  # raises SimConfigError on out-of-range values
    return opts


_SUITE_COMM = ("comm", "comm_loss", "comm_delay")


def _methods(args: argparse.Namespace) -> list[MethodSpec]:
    names = [] if args.baselines.strip() == "none" else expand_baseline_names(args.baselines)
    methods = [MethodSpec.for_baseline(n) for n in names]
    for directory in args.policy:
        if not Path(directory).exists():
            raise EvalError(f"--policy {directory}: no such folder")
        if not Path(directory).is_dir():
            raise EvalError(
                f"--policy {directory} is a file; give the policy folder (policy.pt + card.json)"
            )
        methods.append(MethodSpec.for_policy(directory, args.fallback))
    if not methods:
        raise EvalError("nothing to evaluate: give --policy DIR and/or --baselines")
    return methods


def card_run(suite: str, maps: int, command: str, summaries: Sequence[Summary]) -> dict[str, Any]:
    """One evaluation run as the card's ``evaluation.runs`` entry: per condition, per method."""
    by_condition: dict[tuple[Any, ...], dict[str, Any]] = {}
    for s in summaries:
        entry = by_condition.setdefault(
            conditions_of(s),
            {
                "comm": s.comm,
                "comm_loss": s.comm_loss,
                "comm_delay": s.comm_delay,
                "obs_noise": s.obs_noise,
                **(
                    {"hidden_share": s.hidden_share, "sense_radius": s.sense_radius}
                    if s.hidden_share
                    else {}
                ),
                **({"lose_uavs": s.lose_uavs} if s.lose_uavs else {}),
            },
        )
        entry[s.method] = {
            "maps": s.episodes,
            "coverage_mean": round(s.coverage, 4),
            "full_coverage_rate": round(s.full, 4),
            "makespan_median": s.makespan_median,
            "makespan_ratio_median": None if s.ratio_median is None else round(s.ratio_median, 3),
            **({"survivor_ratio_median": _rounded(s.survivor_ratio_median)} if s.lose_uavs else {}),
            "overlap_mean": round(s.overlap, 4),
            "return_rate": round(s.returned, 4),
        }
    return {
        "suite": suite,
        "maps": maps,
        "command": command,
        "conditions": list(by_condition.values()),
    }


def _rounded(value: float | None) -> float | None:
    return None if value is None else round(value, 3)


def record_in_card(
    policy_dir: str,
    suite: str,
    scenarios: Sequence[Scenario],
    command: str,
    summaries: Sequence[Summary],
) -> None:
    """The run's figures into the card's ``evaluation.runs``, and the suite's grid and fleet
    sizes into its ``validated`` list (one entry per size, replacing the suite's earlier ones)."""
    from uavfleet.core.card import read_card, update_card

    card = read_card(policy_dir)
    evaluation = dict(card.evaluation)
    runs = [r for r in evaluation.get("runs", []) if r.get("command") != command]
    runs.append(card_run(suite, len(scenarios), command, summaries))
    evaluation["runs"] = runs
    sizes = sorted({(*s.shape, s.num_agents) for s in scenarios})
    validated = [v for v in card.validated if v.get("suite") != suite]
    validated += [{"suite": suite, "rows": r, "cols": c, "uavs": n} for r, c, n in sizes]
    update_card(policy_dir, evaluation=evaluation, validated=validated)


def run(args: argparse.Namespace) -> int:
    from uavfleet.evaluate.paired import paired, paired_md
    from uavfleet.evaluate.plots import bar_charts, coverage_maps, paired_plot, sweep_plots
    from uavfleet.evaluate.table import render_table_md, summarize

    suite, scenarios = resolve_suite(args.suite, args.maps)
    methods = _methods(args)
    if args.record and len(args.policy) != 1:
        raise EvalError("--record writes into one policy's card: give exactly one --policy")
    names = [m.name for m in methods]
    for reference in args.against:
        if reference not in names:
            raise EvalError(f"--against {reference}: not a method of this run ({', '.join(names)})")
    base = _options(args, SUITE_CONDITIONS.get(suite, {}))
    conditions = [base]
    if args.sweep and args.robustness:
        raise EvalError("--sweep and --robustness are two studies: run them apart")
    if args.sweep:
        conditions = [with_loss(base, p) for p in _losses(args.sweep_losses)]
    fleet = min(s.num_agents for s in scenarios)
    robust = robustness_conditions(base, fleet) if args.robustness else []
    if robust:
        conditions = [c.options for c in robust]
    out: Path = args.out
    refuse_overwrite(out, OUTPUTS, args.force)
    out.mkdir(parents=True, exist_ok=True)
    total = len(methods) * len(scenarios) * base.seeds * len(conditions)
    bar = None
    if not args.no_progress:
        from tqdm import tqdm

        bar = tqdm(total=total, unit="episode", desc=f"eval {suite}", file=sys.stderr)
    rows: list[dict[str, Any]] = []
    owners: dict[str, Any] = {}
    try:
        with engine_session(args.engine, args.ray_address, args.workers):
            for opts in conditions:
                result = evaluate(
                    methods,
                    scenarios,
                    opts,
                    workers=args.workers,
                    progress=bar.update if bar is not None else None,
                    engine=args.engine,
                    ray_address=args.ray_address,
                )
                for row in result.rows:
                    row["suite"] = suite
                rows.extend(result.rows)
                if not owners:
                    owners = result.owners
    finally:
        if bar is not None:
            bar.close()

    # The command that reproduces the figures (--force changes none of them).
    command = (
        "uavfleet eval " + " ".join(shlex.quote(a) for a in sys.argv[2:] if a != "--force")
        if (len(sys.argv) > 1 and sys.argv[1] == "eval")
        else None
    )
    atomic_write_text(out / "results.jsonl", "".join(json.dumps(row) + "\n" for row in rows))
    table = render_table_md(
        rows, suite=suite, maps=len(scenarios), seeds=base.seeds, command=command
    )
    summaries = summarize(rows)
    if robust:
        table += "\n" + robustness_md(summaries, robust)
        robustness_plots(summaries, robust, out, suite)
    for reference in args.against:
        against = paired(rows, reference)
        table += "\n" + paired_md(against, summaries)
        paired_plot(against, out, suite)
    atomic_write_text(out / "table.md", table)
    first = [s for s in summaries if conditions_of(s) == conditions_of(conditions[0])]
    bar_charts(first, out, suite)
    coverage_maps(scenarios[0], owners, out / "coverage_maps.png")
    if args.sweep:
        sweep_plots(summaries, out, suite)
    config = {
        "suite": suite,
        "maps": len(scenarios),
        "methods": [asdict(m) for m in methods],
        "conditions": [asdict(replace(c)) for c in conditions],
    }
    atomic_write_text(out / "config.json", json.dumps(config, indent=1))
    if args.record:
        record_in_card(args.policy[0], suite, scenarios, command or "", summaries)
    print(table)
    print(f"wrote {out}/results.jsonl, table.md and figures")
    return 0
