"""Training rollouts on Ray actors; the learner, its networks, checkpoints and export stay ours.

Each :class:`RolloutWorker` actor is a :class:`Trainer` of its own over a share of the batched
environments (so it collects with exactly the trainer's code); every update the learner sends
its weights once (``ray.put``), each actor fills its rollout, and the learner stitches the shares
along the environment axis into its own buffer and runs the same PPO update. Nothing but weights
and rollouts cross the wire, so the run directory, ``policy/`` and the card are those of a local
run and ``uavfleet fly`` takes the policy as it is.

Where each share's episodes stand lives in its actor: a ``--resume`` continues the networks,
optimizer and counters, and the actors start fresh episodes.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

import torch

from uavfleet.ray_cluster import ray_session
from uavfleet.train.buffer import RolloutBuffer
from uavfleet.train.config import ConfigError, TrainConfig, from_dict
from uavfleet.train.pipeline import RunResult, train
from uavfleet.train.ppo import Trainer

#: Worker ``i`` seeds its environments and sampling with ``seed + WORKER_SEED_STRIDE * i``.
WORKER_SEED_STRIDE = 1_000_003


def worker_configs(cfg: TrainConfig, workers: int) -> list[dict[str, Any]]:
    """The config of each worker: its share of ``num_envs`` (every env spec keeps its place in
    each share) and its own seed."""
    if workers < 1:
        raise ConfigError(f"--rollout-workers must be at least 1, got {workers}")
    least = len(cfg.env)
    if cfg.num_envs < workers * least:
        raise ConfigError(
            f"num_envs = {cfg.num_envs} cannot be shared by {workers} rollout workers "
            f"(each needs at least {least}, one per env spec)"
        )
    base, extra = divmod(cfg.num_envs, workers)
    data = cfg.to_dict()
    return [
        {
            **data,
            "num_envs": base + (i < extra),
            "seed": cfg.seed + WORKER_SEED_STRIDE * i,
            "torch_threads": 1,
            "imitate_teacher": "",  # DAgger, if asked for, runs once on the learner
        }
        for i in range(workers)
    ]


class RolloutWorker:
    """One actor: a trainer that only collects, with the weights the learner sends."""

    def __init__(self, config: dict[str, Any]) -> None:
        torch.set_num_threads(1)
        self.trainer = Trainer(from_dict(config))
        self.trainer.reset_env()

    def collect(self, weights: dict[str, torch.Tensor]) -> dict[str, Any]:
        t = self.trainer
        t.nets.load_state_dict(weights)
        episodes, coverage = t.collect()
        buf = {f.name: getattr(t.buffer, f.name) for f in dataclasses.fields(RolloutBuffer)}
        nxt = {"next_obs": t.next_obs, "next_masks": t.next_masks, "next_state": t.next_state}
        return {"buffer": buf, **nxt, "episodes": episodes, "coverage": coverage}


class RayRollouts:
    """The learner's side: the actors, and the collector hook the trainer calls."""

    def __init__(self, ray: Any, cfg: TrainConfig, workers: int) -> None:
        self.ray = ray
        actor = ray.remote(num_cpus=1)(RolloutWorker)
        self.actors = [actor.remote(c) for c in worker_configs(cfg, workers)]

    def __call__(self, trainer: Trainer) -> tuple[list[Any], float]:
        ray = self.ray
        weights = ray.put({k: v.detach().clone() for k, v in trainer.nets.state_dict().items()})
        outs = ray.get([a.collect.remote(weights) for a in self.actors])
        lo = 0
        for out in outs:
            width = int(out["next_obs"].shape[0])
            for name, part in out["buffer"].items():
                mine = getattr(trainer.buffer, name)
                if mine is not None:
                    mine[:, lo : lo + width] = part
            lo += width
        if lo != trainer.env.num_envs:
            raise ConfigError(
                f"rollout workers gave {lo} environments, want {trainer.env.num_envs}"
            )
        trainer.next_obs = torch.cat([o["next_obs"] for o in outs])
        trainer.next_masks = torch.cat([o["next_masks"] for o in outs])
        states = [o["next_state"] for o in outs]
        trainer.next_state = None if states[0] is None else torch.cat(states)
        trainer.global_step += trainer.cfg.num_steps * lo
        episodes = [ep for o in outs for ep in o["episodes"]]
        widths = [int(o["next_obs"].shape[0]) for o in outs]
        coverage = sum(o["coverage"] * w for o, w in zip(outs, widths, strict=True)) / lo
        return episodes, float(coverage)


def train_on_ray(
    cfg: TrainConfig,
    out_dir: str | Path,
    *,
    workers: int = 2,
    address: str | None = None,
    **options: Any,
) -> RunResult:
    """:func:`uavfleet.train.pipeline.train` (with its keyword ``options``), its rollouts
    collected by ``workers`` Ray actors (on the cluster at ``address``, or a local instance of
    ``workers`` CPUs)."""
    worker_configs(cfg, workers)  # a bad share is refused before Ray starts
    with ray_session(address, workers) as ray:
        return train(cfg, out_dir, collector=RayRollouts(ray, cfg, workers), **options)
