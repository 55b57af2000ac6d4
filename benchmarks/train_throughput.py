"""End-to-end training throughput (agent-steps/s, updates included) and time to 95 % coverage.

    .venv/bin/python benchmarks/train_throughput.py                    # ~1 min: throughput only
    .venv/bin/python benchmarks/train_throughput.py --preset lean      # the leaner learner
    .venv/bin/python benchmarks/train_throughput.py --minutes 20       # also time to 95 %
    .venv/bin/python benchmarks/train_throughput.py --metrics runs/paper-20x20/metrics.csv
    .venv/bin/python benchmarks/train_throughput.py --imitation --set pool_each=false  # DAgger

``--imitation`` times the DAgger rounds of ``imitate_*`` (teacher greedy-noholes unless ``--set
imitate_teacher=...``) and, after each round, evaluates the student as exported on the first
``--maps`` maps of the ``paper-20x20`` suite (maps the training never sees), so the time to 95 %
is measured on the suite itself; the evaluation's own time is not counted as training time.

Throughput: a few PPO updates of the given preset on its own env, timing rollout and update
separately, in wall time and in the process's CPU time (agent-steps per CPU-s: steadier than
wall time on a shared machine, since it leaves out the time other processes had the cores).
Time to 95 %: trains for up to ``--minutes`` (a bounded run; ``--out DIR`` keeps its folder) and
reports the wall time at which the episode-weighted moving average (10 updates) of
end-of-episode coverage first reaches 95 %, or that it was not reached within the bound;
``--metrics`` reads that from an existing run's metrics.csv instead (e.g. the shipped policy's).
Without either, the time to 95 % is not measured, and the output says so.
"""

from __future__ import annotations

import argparse
import math
import platform
import tempfile
import time

import numpy as np
import torch

from uavfleet.train.config import build_config
from uavfleet.train.metrics import read_metrics
from uavfleet.train.networks import count_parameters
from uavfleet.train.pipeline import run
from uavfleet.train.plots import moving_average
from uavfleet.train.ppo import Trainer


def throughput(preset: str, overrides: list[str], updates: int) -> None:
    cfg = build_config(preset, None, ["checkpoint_every=100000", *overrides])
    trainer = Trainer(cfg)
    torch.set_num_threads(cfg.torch_threads)
    trainer.reset_env()
    trainer.collect()  # warm-up (allocations, first episodes)
    trainer.learn(0.0)
    t_roll = t_learn = 0.0
    cpu0 = time.process_time()
    for _ in range(updates):
        t0 = time.perf_counter()
        trainer.collect()
        t1 = time.perf_counter()
        trainer.learn(0.0)
        t2 = time.perf_counter()
        t_roll += t1 - t0
        t_learn += t2 - t1
    cpu = time.process_time() - cpu0
    agent_steps = updates * cfg.num_envs * cfg.num_steps * cfg.num_agents
    total = t_roll + t_learn
    params = count_parameters(trainer.nets.actors[0])
    print(
        f"preset {preset} {' '.join(overrides)}: grid {cfg.grid_shape}, {cfg.num_agents} UAVs, "
        f"B={cfg.num_envs}, T={cfg.num_steps}, mode {cfg.mode}, torch_threads={cfg.torch_threads}"
    )
    print(
        f"  learner: {params:,} actor parameters (conv {list(cfg.conv_channels)}, hidden "
        f"{list(cfg.hidden)}, pool_each={cfg.pool_each}), {cfg.update_epochs} epochs of "
        f"minibatches of {cfg.minibatch_size}"
    )
    print(
        f"  end to end: {agent_steps / total:,.0f} agent-steps/s "
        f"({agent_steps / cfg.num_agents / total:,.0f} env-steps/s) over {updates} updates; "
        f"{agent_steps / cpu:,.0f} agent-steps per CPU-s"
    )
    print(
        f"  rollout {agent_steps / t_roll:,.0f} agent-steps/s, update {100 * t_learn / total:.0f} %"
        " of the time"
    )


def time_to(rows: list[dict[str, float]], level: float) -> tuple[float, float] | None:
    cov = np.array([r["coverage/mean"] for r in rows])
    avg = moving_average(cov, 10, np.array([r["charts/episodes"] for r in rows]))
    for row, value in zip(rows, avg, strict=True):
        if not math.isnan(value) and value >= level:
            return row["time/elapsed_s"], row["global_step"]
    return None


def imitation_to_suite(overrides: list[str], maps: int) -> None:
    """DAgger rounds with a suite evaluation of the exported student after each."""
    from uavfleet.evaluate.runner import EvalOptions, MethodSpec, evaluate
    from uavfleet.evaluate.suites import builtin_suite
    from uavfleet.evaluate.table import summarize
    from uavfleet.train.export import export_policy
    from uavfleet.train.imitation import imitate

    teacher = (
        []
        if any(o.startswith("imitate_teacher=") for o in overrides)
        else ["imitate_teacher='greedy-noholes'"]
    )
    cfg = build_config("fast", None, ["checkpoint_every=100000", *teacher, *overrides])
    torch.set_num_threads(cfg.torch_threads)
    suite = builtin_suite("paper-20x20", maps)
    print(
        f"DAgger from {cfg.imitate_teacher}: {cfg.imitate_rounds} rounds of "
        f"{cfg.imitate_steps:,} env-steps, {cfg.imitate_epochs} epochs; suite paper-20x20, "
        f"first {len(suite)} maps, pure policy (card decision: sample, T=1)"
    )
    with tempfile.TemporaryDirectory() as tmp:
        trainer = Trainer(cfg)
        clock = {"train": 0.0, "since": time.monotonic()}

        def on_round(row: dict[str, object]) -> None:
            if row["event"] != "round":
                return
            clock["train"] += time.monotonic() - clock["since"]
            policy = export_policy(
                trainer.nets, cfg, f"{tmp}/round", grid_shape=cfg.grid_shape, train_steps=0,
                wall_time_s=0.0, command="benchmark",
            )  # fmt: skip
            result = evaluate([MethodSpec.for_policy(policy)], suite, EvalOptions(), workers=1)
            s = summarize(result.rows)[0]
            ratio = "-" if s.ratio_median is None else f"{s.ratio_median:.3f}"
            print(
                f"  round {int(row['round']) + 1}: {clock['train'] / 60:5.1f} min of training, "
                f"accuracy {100 * float(row['imitation/accuracy']):4.1f} %; suite coverage "
                f"{100 * s.coverage:5.1f} %, fully covered {100 * s.full:3.0f} %, "
                f"makespan/LB median {ratio}, overlap {100 * s.overlap:4.1f} %",
                flush=True,
            )
            clock["since"] = time.monotonic()

        imitate(
            trainer.env, trainer.nets, trainer.optimizer, cfg,
            rng=trainer.rng, gen=trainer.gen, on_event=on_round,
        )  # fmt: skip


def bounded_run(
    preset: str, overrides: list[str], minutes: float, out: str | None
) -> list[dict[str, float]]:
    """The metrics of a run of ``preset`` stopped after ``minutes`` of wall time."""
    cfg = build_config(preset, None, ["checkpoint_every=100000", *overrides])
    with tempfile.TemporaryDirectory() as tmp:
        folder = out or tmp
        deadline = time.monotonic() + 60 * minutes

        def on_update(row: dict[str, float]) -> None:
            if time.monotonic() > deadline:
                raise KeyboardInterrupt

        try:
            run(Trainer(cfg), folder, export=False, on_update=on_update)
        except KeyboardInterrupt:
            pass  # the time budget is spent
        rows = read_metrics(f"{folder}/metrics.csv")
    if rows:
        last = rows[-1]
        print(
            f"bounded run of {minutes:g} min: {len(rows)} updates, {last['global_step']:,.0f} "
            f"env-steps, {last['agent_steps'] / last['time/elapsed_s']:,.0f} agent-steps/s"
        )
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--preset", default="fast")
    parser.add_argument("--set", action="append", default=[])
    parser.add_argument("--updates", type=int, default=4)
    parser.add_argument("--minutes", type=float, default=0.0, help="train this long for 95 %%")
    parser.add_argument("--metrics", help="read time to 95 %% from this metrics.csv")
    parser.add_argument("--out", help="keep the --minutes run's folder here")
    parser.add_argument("--imitation", action="store_true", help="time DAgger rounds instead")
    parser.add_argument("--maps", type=int, default=30, help="suite maps per evaluation")
    args = parser.parse_args()
    if args.imitation:
        imitation_to_suite(args.set, args.maps)
        return
    print(
        f"machine: {platform.processor() or platform.machine()}, torch {torch.__version__}, "
        f"{torch.get_num_threads()} default torch threads"
    )
    throughput(args.preset, args.set, args.updates)
    rows = None
    if args.metrics:
        rows = read_metrics(args.metrics)
        print(f"run {args.metrics}: {len(rows)} updates")
    elif args.minutes > 0:
        rows = bounded_run(args.preset, args.set, args.minutes, args.out)
    else:
        print("  time to 95 %: not measured (--minutes M trains up to M minutes to measure it)")
    if rows:
        for level in (0.90, 0.95, 0.99):
            hit = time_to(rows, level)
            if hit is None:
                print(f"  coverage {level:.0%} (moving average of 10 updates): not reached")
            else:
                print(
                    f"  coverage {level:.0%} reached after {hit[0] / 60:.1f} min of training, "
                    f"{hit[1]:,.0f} env-steps"
                )


if __name__ == "__main__":
    main()
