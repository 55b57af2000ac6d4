"""``uavfleet train``: train a coverage policy with multi-agent PPO.

Config precedence: defaults <- ``--preset`` <- ``--config FILE.toml`` <- ``--set key=value`` <-
explicit flags (``--env``, ``--total-steps``, ``--seed``, ``--mode``).
"""

from __future__ import annotations

import argparse
import math
import shlex
import sys
from pathlib import Path
from typing import Any

from uavfleet.argtypes import non_negative_int, out_folder, positive_int
from uavfleet.core.atomic import atomic_write_text
from uavfleet.core.errors import UavfleetError
from uavfleet.ray_cluster import add_engine_arguments, check_engine
from uavfleet.train.config import PRESETS, build_config, field_docs, init_fields, to_toml


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.formatter_class = argparse.RawDescriptionHelpFormatter
    settable = init_fields()
    parser.epilog = "config keys for --set (see docs/training.md):\n" + "\n".join(
        f"  {k}: {' '.join(v.split())}" for k, v in field_docs().items() if k in settable
    )
    parser.add_argument("--preset", choices=sorted(PRESETS), help="start from a preset")
    parser.add_argument("--config", metavar="FILE", help="TOML config file")
    parser.add_argument(
        "--env",
        action="append",
        metavar="SPEC",
        help="training env spec, e.g. random:20x20:0.1:3 (repeat to mix specs)",
    )
    parser.add_argument(
        "--out", type=out_folder, required=True, metavar="DIR", help="run directory"
    )
    parser.add_argument(
        "--total-steps",
        type=non_negative_int,
        metavar="N",
        help="environment steps in all (0: imitation only)",
    )
    parser.add_argument("--seed", type=non_negative_int, help="seed (recorded in the card)")
    parser.add_argument("--mode", choices=("ippo", "shared", "mappo"), help="algorithm mode")
    parser.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override a config key (TOML value syntax; rewards.NAME=x for a reward weight)",
    )
    parser.add_argument(
        "--resume",
        action="store_true",
        help="continue from DIR/checkpoint.pt with its config (only --total-steps may change)",
    )
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    parser.add_argument("--no-export", action="store_true", help="skip the export to DIR/policy")
    add_engine_arguments(parser, "rollouts")
    parser.add_argument(
        "--rollout-workers",
        type=positive_int,
        default=2,
        metavar="W",
        help="with --engine ray: rollout actors, each collecting num_envs / W environments",
    )


def run(args: argparse.Namespace) -> int:
    from uavfleet.train.pipeline import CHECKPOINT_NAME, TrainError, load_checkpoint_file, train

    check_engine(args.engine, args.ray_address)
    out = Path(args.out)
    if args.resume:
        _refuse_resume_changes(args)
        # The checkpoint's config wins, so a resumed run is the same run (total steps may grow).
        from uavfleet.train.config import from_dict

        state = load_checkpoint_file(out / CHECKPOINT_NAME)
        data = state["config"]
        if args.total_steps is not None:
            data = {**data, "total_steps": args.total_steps}
        cfg = from_dict(data)
        command = state.get("command") or ""
        command = f"{command}  # resumed: {_command(args)}" if command else _command(args)
    else:
        cfg = build_config(
            args.preset,
            args.config,
            args.set,
            env=tuple(args.env) if args.env else None,
            total_steps=args.total_steps,
            seed=args.seed,
            mode=args.mode,
        )
        if (out / CHECKPOINT_NAME).exists():
            raise TrainError(
                f"{out} already holds a run (checkpoint.pt); use --resume or another --out"
            )
        command = _command(args)
    if args.engine == "ray":
        from uavfleet.train.ray_rollout import worker_configs

        worker_configs(cfg, args.rollout_workers)  # a bad share is refused before any write
    out.mkdir(parents=True, exist_ok=True)
    atomic_write_text(out / "config.toml", to_toml(cfg))

    bar = None
    if not args.no_progress:
        from tqdm import tqdm

        bar = tqdm(
            total=cfg.num_updates * cfg.num_envs * cfg.num_steps + cfg.imitation_total_steps,
            unit="step",
            unit_scale=True,
            dynamic_ncols=True,
            file=sys.stderr,
        )
    ema: dict[str, float] = {}
    seen = {"episodes": 0.0, "live": math.nan}

    def on_update(row: dict[str, float]) -> None:
        for key in ("coverage/mean", "charts/episodic_return", "coverage/full_rate"):
            value = row.get(key, math.nan)
            if not math.isnan(value):
                ema[key] = value if key not in ema else 0.9 * ema[key] + 0.1 * value
        seen["episodes"] += row.get("charts/episodes", 0.0)
        seen["live"] = row.get("coverage/live", math.nan)
        if bar is not None:
            bar.n = int(row["global_step"])
            # The running episodes' coverage moves from the first update; the episode figures
            # only once an episode has ended (up to steps=N env steps later).
            postfix = {"live": f"{100 * seen['live']:.1f}%"}
            if ema:
                postfix.update(
                    cov=f"{100 * ema.get('coverage/mean', math.nan):.1f}%",
                    full=f"{100 * ema.get('coverage/full_rate', math.nan):.0f}%",
                    ret=f"{ema.get('charts/episodic_return', math.nan):.1f}",
                )
            else:
                postfix["episodes"] = "none ended yet"
            postfix["sps"] = f"{row['charts/SPS']:.0f}"
            bar.set_postfix(postfix, refresh=False)
            bar.refresh()

    imitated = {"steps": 0}

    def on_imitation(event: dict[str, Any]) -> None:
        # A round takes minutes: the bar moves while it flies and fits, a line ends each round.
        stage = f"DAgger {int(event['round']) + 1}/{cfg.imitate_rounds}"
        if event["event"] != "round":
            if bar is not None:
                if event["event"] == "collect":
                    bar.n = imitated["steps"] + int(event["done"]) * cfg.num_envs
                    bar.set_postfix(stage=f"{stage} flying", refresh=False)
                else:
                    pct = 100 * int(event["done"]) // max(1, int(event["total"]))
                    bar.set_postfix(stage=f"{stage} fitting {pct}%", refresh=False)
                bar.refresh()
            return
        imitated["steps"] += int(event["env_steps"])
        line = (
            f"imitation round {int(event['round']) + 1}/{cfg.imitate_rounds} "
            f"({'student' if event['student_flies'] else 'teacher'} flew): "
            f"{int(event['samples'])} samples, accuracy {100 * event['imitation/accuracy']:.1f}%"
        )
        if bar is not None:
            bar.n = imitated["steps"]
            bar.write(line, file=sys.stderr)
            bar.refresh()
        else:
            print(line, file=sys.stderr)

    if args.engine == "ray":
        from functools import partial

        from uavfleet.train.ray_rollout import train_on_ray

        train = partial(train_on_ray, workers=args.rollout_workers, address=args.ray_address)
    try:
        result = train(
            cfg,
            out,
            resume=args.resume,
            command=command,
            export=not args.no_export,
            on_update=on_update,
            on_imitation=on_imitation,
        )
    finally:
        if bar is not None:
            bar.close()
    if result.updates == 0:
        print(
            f"imitated {cfg.imitate_teacher} in {cfg.imitate_rounds} rounds, "
            f"{result.global_step} env steps in {result.wall_time_s:.0f} s (no PPO updates)"
        )
    else:
        print(
            f"trained {result.updates} updates, {result.global_step} env steps in "
            f"{result.wall_time_s:.0f} s; {_outcome(ema, seen)}"
        )
    if result.policy_dir is not None:
        print(f"policy exported to {result.policy_dir}")
    return 0


def _outcome(ema: dict[str, float], seen: dict[str, float]) -> str:
    """The end-of-run figures, in words when no episode has ended (a short run)."""
    live = f"coverage of the running episodes {100 * seen['live']:.1f}%"
    if not ema:
        return (
            f"no episode has finished in this run yet ({live}); train longer (--total-steps) for "
            "episode figures"
        )
    return (
        f"{int(seen['episodes'])} episodes ended; recent ones (moving average): coverage "
        f"{100 * ema['coverage/mean']:.1f}%, return {ema['charts/episodic_return']:.1f}; {live}"
    )


def _refuse_resume_changes(args: argparse.Namespace) -> None:
    """A resumed run is the run its checkpoint holds: options that would change its config are
    refused rather than dropped without a word."""
    given = [
        flag
        for flag, value in (
            ("--preset", args.preset),
            ("--config", args.config),
            ("--env", args.env),
            ("--seed", args.seed),
            ("--mode", args.mode),
            ("--set", args.set),
        )
        if value is not None and value != []
    ]
    if given:
        raise UavfleetError(
            f"--resume keeps the config saved in {Path(args.out) / 'checkpoint.pt'}; drop "
            f"{', '.join(given)} (only --total-steps may change), or train into a new --out"
        )


def _command(args: argparse.Namespace) -> str:
    """The command line that reproduces this run, rebuilt from the parsed options."""
    parts = ["uavfleet", "train"]
    if args.preset:
        parts += ["--preset", args.preset]
    if args.config:
        parts += ["--config", args.config]
    for spec in args.env or []:
        parts += ["--env", spec]
    parts += ["--out", str(args.out)]
    for flag, value in (
        ("--total-steps", args.total_steps),
        ("--seed", args.seed),
        ("--mode", args.mode),
    ):
        if value is not None:
            parts += [flag, str(value)]
    for item in args.set:
        parts += ["--set", item]
    if args.resume:
        parts.append("--resume")
    if args.engine == "ray":
        parts += ["--engine", "ray", "--rollout-workers", str(args.rollout_workers)]
    return shlex.join(parts)
