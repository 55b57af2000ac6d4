"""A training run, start to end: resume or start, imitate, PPO, export. ``uavfleet train`` runs it.

1. Start fresh episodes, or resume everything from ``DIR/checkpoint.pt`` (``--resume``).
2. Imitate: the DAgger rounds of ``imitate_teacher``, once (``uavfleet.train.imitation``); they
   leave ``imitation.csv``, ``imitation.png`` and ``imitation.pt``.
3. PPO: :meth:`uavfleet.train.ppo.Trainer.updates`, one row of ``metrics.csv`` per update, a
   checkpoint and ``curves.png`` every ``checkpoint_every`` updates and at the end.
4. Export the actor(s) to ``DIR/policy`` (TorchScript and card, ``uavfleet.train.export``).
"""

from __future__ import annotations

import logging
import shutil
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import torch

from uavfleet.train.checkpoint import (
    CHECKPOINT_NAME,
    IMITATION_CHECKPOINT,
    CheckpointError,
    TrainError,
    load_checkpoint_file,
    resume_trainer,
    save_trainer,
)
from uavfleet.train.config import TrainConfig
from uavfleet.train.metrics import MetricsLog
from uavfleet.train.ppo import Trainer

log = logging.getLogger(__name__)

__all__ = [
    "CHECKPOINT_NAME",
    "IMITATION_CHECKPOINT",
    "CheckpointError",
    "RunResult",
    "TrainError",
    "load_checkpoint_file",
    "run",
    "train",
]

IMITATION_LOG = "imitation.csv"


@dataclass
class RunResult:
    out_dir: Path
    policy_dir: Path | None
    updates: int
    global_step: int
    wall_time_s: float
    last_metrics: dict[str, float]


def train(
    cfg: TrainConfig,
    out_dir: str | Path,
    *,
    resume: bool = False,
    env: Any | None = None,
    command: str = "",
    export: bool = True,
    on_update: Callable[[dict[str, float]], None] | None = None,
    on_imitation: Callable[[dict[str, Any]], None] | None = None,
    collector: Callable[[Trainer], tuple[list[Any], float]] | None = None,
) -> RunResult:
    """Train ``cfg`` into the run folder ``out_dir``; see :func:`run`. ``collector`` collects
    the rollouts instead of :meth:`Trainer.collect` (e.g. ``uavfleet.train.ray_rollout``)."""
    trainer = Trainer(cfg, env=env, command=command)
    trainer.collector = collector
    return run(
        trainer,
        out_dir,
        resume=resume,
        export=export,
        on_update=on_update,
        on_imitation=on_imitation,
    )


def run(
    trainer: Trainer,
    out_dir: str | Path,
    *,
    resume: bool = False,
    export: bool = True,
    on_update: Callable[[dict[str, float]], None] | None = None,
    on_imitation: Callable[[dict[str, Any]], None] | None = None,
) -> RunResult:
    """Resume or start, imitate, PPO, export, with ``trainer`` into the folder ``out_dir``.

    ``on_update`` gets each metrics row, ``on_imitation`` the DAgger progress events."""
    cfg, out = trainer.cfg, Path(out_dir)
    checkpoint = out / CHECKPOINT_NAME
    torch.set_num_threads(cfg.torch_threads)
    out.mkdir(parents=True, exist_ok=True)
    metrics = MetricsLog(out / "metrics.csv")
    # 1. start or resume
    if resume and checkpoint.exists():
        resume_trainer(trainer, checkpoint)
        metrics.truncate(trainer.update)
        log.info("resumed at update %d (step %d)", trainer.update, trainer.global_step)
    elif resume:
        raise TrainError(f"--resume: no checkpoint at {checkpoint}")
    else:
        metrics.start()
        trainer.reset_env()
    # 2. imitate
    if cfg.imitate_teacher and not trainer.imitated:
        _imitate(trainer, out, on_imitation)
    # 3. PPO
    last: dict[str, float] = {}
    for row in trainer.updates():
        metrics.append(row)
        last = row
        if on_update is not None:
            on_update(row)
        if trainer.update % cfg.checkpoint_every == 0:
            save_trainer(trainer, checkpoint, row["time/elapsed_s"])
            _plot(out)
    wall = trainer.wall_time_s()
    if trainer.update % cfg.checkpoint_every != 0:
        save_trainer(trainer, checkpoint, wall)
        _plot(out)
    # 4. export
    policy_dir = _export(trainer, out, wall) if export else None
    return RunResult(out, policy_dir, trainer.update, trainer.global_step, wall, last)


def _imitate(
    trainer: Trainer, out: Path, on_event: Callable[[dict[str, Any]], None] | None
) -> None:
    """DAgger from ``cfg.imitate_teacher``; its time counts as training time, its env steps
    as training steps. Leaves ``DIR/imitation.csv`` and ``DIR/imitation.pt`` (the
    checkpoint as PPO starts, exportable on its own)."""
    from uavfleet.train.imitation import imitate, write_rounds

    start = time.monotonic()
    rows = imitate(
        trainer.env, trainer.nets, trainer.optimizer, trainer.cfg,
        rng=trainer.rng, gen=trainer.gen, on_event=on_event,
    )  # fmt: skip
    trainer.imitated = True
    trainer.global_step += sum(int(r["env_steps"]) for r in rows)
    trainer.wall_time_prev += time.monotonic() - start
    write_rounds(rows, out / IMITATION_LOG)
    _plot_imitation(out)
    trainer.reset_env()  # PPO starts on fresh episodes
    save_trainer(trainer, out / CHECKPOINT_NAME, trainer.wall_time_prev)
    shutil.copyfile(out / CHECKPOINT_NAME, out / IMITATION_CHECKPOINT)


def _export(trainer: Trainer, out: Path, wall: float) -> Path:
    from uavfleet.train.export import export_policy

    cfg = trainer.cfg
    try:
        return export_policy(
            trainer.nets,
            cfg,
            out / "policy",
            grid_shape=cfg.grid_shape,
            train_steps=trainer.init_steps + trainer.global_step,
            wall_time_s=trainer.init_wall_s + wall,
            command=trainer.command,
            name=out.name,
        )
    except Exception as exc:
        # torch.jit.script reads the source files again: a run whose code was edited
        # while it trained fails here. The final checkpoint is already written.
        raise TrainError(
            f"export failed ({type(exc).__name__}: {str(exc).splitlines()[0]}); the "
            f"final checkpoint is saved, export it with: uavfleet export {out} "
            f"--out {out / 'policy'}"
        ) from exc


def _plot(out: Path) -> None:
    from uavfleet.train.plots import plot_curves

    try:
        plot_curves(out / "metrics.csv", out / "curves.png")
    except Exception as exc:  # a plot must never kill a long run
        log.warning("training curves not written: %s", exc)


def _plot_imitation(out: Path) -> None:
    from uavfleet.train.plots import plot_imitation

    try:
        plot_imitation(out / IMITATION_LOG, out / "imitation.png")
    except Exception as exc:  # a plot must never kill a long run
        log.warning("imitation plot not written: %s", exc)
