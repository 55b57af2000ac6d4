"""``uavfleet export``: a checkpoint (or a run directory) to a TorchScript policy folder."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from uavfleet.argtypes import out_folder, refuse_overwrite
from uavfleet.core.errors import UavfleetError


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("checkpoint", help="DIR/checkpoint.pt, or the run directory DIR")
    parser.add_argument(
        "--out", type=out_folder, required=True, metavar="DIR", help="policy folder to write"
    )
    parser.add_argument("--force", action="store_true", help="replace the policy already in --out")
    parser.add_argument("--name", help="policy name in the card (default: the folder name)")
    parser.add_argument(
        "--decision",
        choices=("sample", "greedy"),
        default="sample",
        help="how the runtime picks actions by default (sample: as trained)",
    )
    parser.add_argument(
        "--evaluation", metavar="JSON", help="a JSON file whose object goes into the card"
    )


def run(args: argparse.Namespace) -> int:
    from uavfleet.onboard.runtime import CARD_NAME, POLICY_NAME
    from uavfleet.train.checkpoint import CHECKPOINT_NAME, nets_from_checkpoint
    from uavfleet.train.export import export_policy

    refuse_overwrite(args.out, (POLICY_NAME, CARD_NAME), args.force)

    src = Path(args.checkpoint)
    if src.is_dir():
        src = src / CHECKPOINT_NAME
    evaluation = None
    if args.evaluation:
        try:
            evaluation = json.loads(Path(args.evaluation).read_text(encoding="utf-8"))
        except OSError as exc:
            raise UavfleetError(f"--evaluation {args.evaluation}: {exc.strerror}") from None
        except ValueError as exc:  # not JSON, or not UTF-8 text (a UnicodeDecodeError)
            raise UavfleetError(f"--evaluation {args.evaluation}: not JSON text: {exc}") from None
        if not isinstance(evaluation, dict):
            raise UavfleetError(f"--evaluation {args.evaluation}: must hold a JSON object")
    nets, cfg, state = nets_from_checkpoint(src)
    out = export_policy(
        nets,
        cfg,
        args.out,
        grid_shape=cfg.grid_shape,
        train_steps=int(state.get("init_steps", 0)) + int(state["global_step"]),
        wall_time_s=float(state.get("init_wall_s", 0.0)) + float(state["wall_time_s"]),
        command=str(state.get("command", "")),
        name=args.name,
        evaluation=evaluation,
        decision=args.decision,
    )
    print(f"exported {src} (update {state['update']}, step {state['global_step']}) to {out}")
    return 0
