"""Imitation before PPO: DAgger from a classical baseline (Ross, Gordon and Bagnell, 2011).

Round 0 lets the teacher fly and records its choices; every later round lets the student fly
(sampling from its own softmax, as the exported policy does) while the teacher, fed the same
observations, still says what it would have done. After each round the actor is trained with
cross-entropy on everything gathered so far, so it learns to recover from its own mistakes
instead of only from the states a perfect teacher visits. The value head (or critic) learns the
discounted return of the flown episodes at the same time, so PPO starts with a critic that fits
the policy it inherits.

Samples of UAVs that are no longer exploring carry no label: the simulator flies them home
(the teacher itself is ``uavfleet.train.teacher``).
Observations are stored as ``uint8`` multiples of 1/12, which is exact for every channel value
(0/1 maps, visits in quarters, phases in thirds) and a quarter of the float32 memory.
"""

from __future__ import annotations

import csv
import logging
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt
import torch
import torch.nn.functional as F
from torch import nn

from uavfleet.core import OBS_FIXED_POINT, decode_fixed
from uavfleet.train.buffer import float_obs
from uavfleet.train.networks import masked_logits
from uavfleet.train.teacher import Teacher, exploring

if TYPE_CHECKING:
    from uavfleet.train.agents import MultiAgentNets
    from uavfleet.train.config import TrainConfig

log = logging.getLogger(__name__)

#: ``progress(done, total)`` of a long step (a collection, a fit).
Progress = Callable[[int, int], None]


@dataclass
class Demonstrations:
    """Labelled samples, one row per exploring agent-step."""

    obs: npt.NDArray[np.uint8]  # [S, C, H, W], value * OBS_FIXED_POINT
    masks: npt.NDArray[np.bool_]  # [S, 5]
    actions: npt.NDArray[np.int64]  # [S], the teacher's choice
    returns: npt.NDArray[np.float32]  # [S], discounted return of the flown episode
    env_steps: int = 0
    """environment steps flown to gather these samples"""

    def __len__(self) -> int:
        return len(self.actions)

    @staticmethod
    def concat(parts: list[Demonstrations]) -> Demonstrations:
        return Demonstrations(
            np.concatenate([p.obs for p in parts]),
            np.concatenate([p.masks for p in parts]),
            np.concatenate([p.actions for p in parts]),
            np.concatenate([p.returns for p in parts]),
            sum(p.env_steps for p in parts),
        )


def discounted_returns(
    rewards: npt.NDArray[np.float32], dones: npt.NDArray[np.bool_], gamma: float
) -> npt.NDArray[np.float32]:
    """``rewards [T, B, N]``, ``dones [T, B]`` (the episode ended at that step) -> the return
    from each step to its episode's end; episodes cut off at ``T`` are bootstrapped with 0."""
    out = np.zeros_like(rewards)
    running = np.zeros(rewards.shape[1:], dtype=np.float32)
    for t in range(len(rewards) - 1, -1, -1):
        running = rewards[t] + gamma * running * (~dones[t])[:, None]
        out[t] = running
    return out


class DaggerCollector:
    """Flies the training env with the teacher or the student, labelling with the teacher.

    ``env`` is the batched training env, ``nets`` the student (its actors), ``gen`` the torch
    generator the student samples its actions with; ``cfg`` gives the seed and ``gamma``."""

    def __init__(
        self,
        env: Any,
        nets: MultiAgentNets,
        teacher: str,
        cfg: TrainConfig,
        gen: torch.Generator,
    ) -> None:
        self.env, self.nets, self.gen, self.gamma = env, nets, gen, cfg.gamma
        self.teacher = Teacher(teacher, env.num_envs)
        self.obs = env.reset(cfg.seed + 104_729)
        self.teacher.start(env.scenarios)

    def collect(
        self, env_steps: int, student_flies: bool, progress: Progress | None = None
    ) -> Demonstrations:
        """Fly ``env_steps`` (rounded to whole batched steps); ``progress(done, total)`` is
        called every few steps."""
        env, nets, gen = self.env, self.nets, self.gen
        steps = max(1, env_steps // env.num_envs)
        b_count, n = env.num_envs, env.num_agents
        obs_q = np.empty((steps, b_count, n, *env.obs_shape), dtype=np.uint8)
        masks = np.empty((steps, b_count, n, 5), dtype=bool)
        labels = np.empty((steps, b_count, n), dtype=np.int64)
        rewards = np.empty((steps, b_count, n), dtype=np.float32)
        dones = np.empty((steps, b_count), dtype=bool)
        for t in range(steps):
            # the env may observe in the builder's uint8 encoding already (the trainer's does)
            fixed = self.obs.dtype == np.uint8
            obs = decode_fixed(self.obs) if fixed else self.obs
            mask = env.action_masks()
            obs_q[t] = self.obs if fixed else np.rint(obs * OBS_FIXED_POINT)
            masks[t] = mask
            labels[t] = self.teacher.actions(obs, mask)
            if student_flies:
                with torch.no_grad():
                    logits = nets.logits(torch.from_numpy(obs))
                    probs = F.softmax(masked_logits(logits, torch.from_numpy(mask)), dim=-1)
                    act = torch.multinomial(probs.reshape(b_count * n, -1), 1, generator=gen)
                actions = act.reshape(b_count, n).numpy()
            else:
                actions = labels[t]
            out = env.step(actions)
            rewards[t] = out.rewards
            dones[t] = np.asarray(out.terminated) | np.asarray(out.truncated)
            self.teacher.episodes_ended(dones[t], env.scenarios)
            self.obs = out.obs
            if progress is not None and (t % 8 == 7 or t == steps - 1):
                progress(t + 1, steps)
        returns = discounted_returns(rewards, dones, self.gamma)
        labelled = exploring(obs_q)
        return Demonstrations(
            obs_q[labelled],
            masks[labelled],
            labels[labelled],
            returns[labelled],
            steps * b_count,
        )


def fit(
    nets: MultiAgentNets,
    optimizer: torch.optim.Optimizer,
    data: Demonstrations,
    cfg: TrainConfig,
    rng: np.random.Generator,
    *,
    epochs: int,
    vf_coef: float,
    progress: Progress | None = None,
) -> dict[str, float]:
    """``epochs`` passes of cross-entropy (actor) plus value regression over ``data`` in
    minibatches of ``cfg.minibatch_size``, shuffled by ``rng``; ``progress(done, total)`` is
    called every few minibatches.

    Rows are single agent-steps, fed through actor 0 (shared modes) or, per-agent networks,
    through every agent's actor (each learner imitates the same teacher)."""
    size = len(data)
    mb = cfg.minibatch_size
    loss_sum = acc_sum = v_sum = 0.0
    batches = 0
    total = epochs * (size // mb)
    for _epoch in range(epochs):
        order = rng.permutation(size)
        for start in range(0, size - mb + 1, mb):
            idx = order[start : start + mb]
            obs = float_obs(torch.from_numpy(data.obs[idx]))
            masks = torch.from_numpy(data.masks[idx])
            target = torch.from_numpy(data.actions[idx])
            returns = torch.from_numpy(data.returns[idx])
            # One row per sample; per-agent actors each see every sample (all imitate one teacher).
            x = obs.unsqueeze(1)
            if len(nets.actors) > 1:
                x = x.expand(-1, nets.num_agents, -1, -1, -1)
            if nets.central:  # a central critic reads the global state, which is not stored
                logits, values = nets.logits(x), None
            else:
                # The return's scale (tens to hundreds) would swamp the cross-entropy in a
                # shared trunk: the value loss trains the value head only.
                logits, values = nets.logits_and_values(x, None, detach_trunk=True)
            logits = masked_logits(logits, masks.unsqueeze(1).expand_as(logits))
            labels = target.unsqueeze(1).expand(logits.shape[:2])
            ce = F.cross_entropy(logits.reshape(-1, logits.shape[-1]), labels.reshape(-1))
            v_loss = (
                torch.zeros(())
                if values is None
                else 0.5 * ((values - returns.unsqueeze(1)) ** 2).mean()
            )
            loss = ce + vf_coef * v_loss
            optimizer.zero_grad(set_to_none=True)
            loss.backward()  # type: ignore[no-untyped-call]
            nn.utils.clip_grad_norm_(nets.parameters(), cfg.max_grad_norm)
            optimizer.step()
            with torch.no_grad():
                acc_sum += float((logits.argmax(-1) == labels).float().mean())
            loss_sum += ce.item()
            v_sum += v_loss.item()
            batches += 1
            if progress is not None and (batches % 25 == 0 or batches == total):
                progress(batches, total)
    k = max(1, batches)
    return {
        "imitation/loss": loss_sum / k,
        "imitation/accuracy": acc_sum / k,
        "imitation/value_loss": v_sum / k,
    }


def imitate(
    env: Any,
    nets: MultiAgentNets,
    optimizer: torch.optim.Optimizer,
    cfg: TrainConfig,
    *,
    rng: np.random.Generator,
    gen: torch.Generator,
    on_event: Callable[[dict[str, Any]], None] | None = None,
) -> list[dict[str, Any]]:
    """The DAgger rounds of ``cfg`` (teacher ``cfg.imitate_teacher``) on ``env``, training
    ``nets`` with ``optimizer``; ``rng`` shuffles the minibatches, ``gen`` samples the student's
    actions. Returns one stats row per round.

    ``on_event`` gets ``{"event": "collect" | "fit", "round", "done", "total"}`` every few
    steps (a round takes minutes) and ``{"event": "round", **row}`` at the end of each round."""

    def notify(event: str, rnd: int) -> Progress | None:
        if on_event is None:
            return None
        return lambda done, total: on_event(
            {"event": event, "round": rnd, "done": done, "total": total}
        )

    collector = DaggerCollector(env, nets, cfg.imitate_teacher, cfg, gen)
    parts: list[Demonstrations] = []
    rows: list[dict[str, Any]] = []
    for rnd in range(cfg.imitate_rounds):
        part = collector.collect(cfg.imitate_steps, rnd > 0, notify("collect", rnd))
        parts.append(part)
        data = Demonstrations.concat(parts)
        stats = fit(
            nets, optimizer, data, cfg, rng,
            epochs=cfg.imitate_epochs, vf_coef=cfg.vf_coef, progress=notify("fit", rnd),
        )  # fmt: skip
        row = {
            "round": rnd,
            "env_steps": part.env_steps,
            "samples": len(data),
            "student_flies": rnd > 0,
            **stats,
        }
        rows.append(row)
        log.info("imitation round %d: %s", rnd, row)
        if on_event is not None:
            on_event({"event": "round", **row})
    return rows


def write_rounds(rows: list[dict[str, Any]], path: Path) -> None:
    """One CSV line per DAgger round."""
    with path.open("w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
