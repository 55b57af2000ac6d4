"""Multi-agent PPO on the batched simulator: IPPO, parameter sharing and a MAPPO central critic.

Read in algorithm order (CleanRL's ``ppo.py`` shape, and its names: ``advantages``, ``logratio``,
``approx_kl``, ``b_*`` for the flattened batch, ``mb_*`` for a minibatch):
seeding, env and networks, storage ``(num_steps, num_envs, num_agents)``, rollout, GAE, minibatch
epochs, metrics, checkpoints, export.

Modes (see docs/training.md):
* ``ippo``: one actor and one critic per agent index, each trained on its own agent's transitions;
  with ``share_experience`` each learner also trains on its teammates' transitions (the paper's
  option; the PPO ratio is then taken against that learner's own old policy on those samples).
* ``shared``: one actor and one critic; agents are just more batch rows.
* ``mappo``: shared (or per-agent) actors on local observations, and a central critic on
  ``venv.state()`` with one value head per agent. Only the actors are exported.
"""

from __future__ import annotations

import logging
import math
import shutil
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any, cast

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from uavfleet.core.errors import UavfleetError
from uavfleet.core.grid import NUM_ACTIONS
from uavfleet.train.buffer import RolloutBuffer, compute_gae, float_obs
from uavfleet.train.checkpoint import (
    CHECKPOINT_NAME,
    IMITATION_CHECKPOINT,
    CheckpointError,
    env_from_plain,
    env_to_plain,
    load_checkpoint_file,
    save_checkpoint_file,
)
from uavfleet.train.config import ConfigError, TrainConfig, from_dict
from uavfleet.train.metrics import MetricsLog, episode_summary
from uavfleet.train.networks import (
    ConvNet,
    make_actor,
    make_critic,
    make_value_head,
    masked_logits,
)

log = logging.getLogger(__name__)

__all__ = [
    "CHECKPOINT_NAME",
    "IMITATION_CHECKPOINT",
    "CheckpointError",
    "MultiAgentNets",
    "TrainError",
    "Trainer",
    "load_checkpoint_file",
    "nets_from_checkpoint",
    "train",
]

IMITATION_LOG = "imitation.csv"


class TrainError(UavfleetError):
    """A training run that cannot start or resume (bad checkpoint, mismatched config)."""


# ============================================================================ networks per mode


class MultiAgentNets(nn.Module):
    """The actors and critics of one run. ``obs`` is ``[M, N, C, H, W]`` throughout."""

    def __init__(
        self,
        cfg: TrainConfig,
        obs_shape: tuple[int, int, int],
        state_shape: tuple[int, int, int] | None,
    ) -> None:
        super().__init__()
        n = cfg.num_agents
        channels, h, w = obs_shape
        sizes: dict[str, Any] = {
            "conv_channels": tuple(cfg.conv_channels),
            "conv_padding": cfg.conv_padding,
            "hidden": tuple(cfg.hidden),
            "pool_each": cfg.pool_each,
            "arch": cfg.arch,
        }
        per_agent_actors = cfg.mode == "ippo" or (cfg.mode == "mappo" and not cfg.share_actor)
        self.shared_trunk = cfg.shared_trunk
        try:
            self.actors = nn.ModuleList(
                make_actor(channels, (h, w), **sizes) for _ in range(n if per_agent_actors else 1)
            )
            self.value_heads = nn.ModuleList()
            self.critics = nn.ModuleList()
            if cfg.shared_trunk:
                self.value_heads.extend(
                    make_value_head(cast(ConvNet, a).feature_size) for a in self.actors
                )
            elif cfg.mode == "mappo":
                assert state_shape is not None
                self.critics.append(
                    make_critic(state_shape[0], (state_shape[1], state_shape[2]), out=n, **sizes)
                )
            else:
                self.critics.extend(
                    make_critic(channels, (h, w), **sizes)
                    for _ in range(n if cfg.mode == "ippo" else 1)
                )
        except ValueError as exc:
            raise ConfigError(f"networks for grid {h}x{w}: {exc}") from None
        self.num_agents = n
        self.central = cfg.mode == "mappo"
        self.share_experience = cfg.share_experience
        self.channels_last = cfg.channels_last
        if cfg.channels_last:
            self.to(memory_format=torch.channels_last)  # type: ignore[call-overload]

    def _fmt(self, x: torch.Tensor) -> torch.Tensor:
        if self.channels_last:
            return x.contiguous(memory_format=torch.channels_last)
        return x

    def _run(self, net: nn.Module, x: torch.Tensor) -> torch.Tensor:
        """``net`` on ``x [..., C, H, W]`` -> ``[..., out]``."""
        lead = x.shape[:-3]
        y: torch.Tensor = net(self._fmt(x.reshape(-1, *x.shape[-3:])))
        return y.reshape(*lead, y.shape[-1])

    def _both(
        self, k: int, x: torch.Tensor, detach_trunk: bool = False
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """Logits and value of actor k with its value head (shared trunk), ``x [..., C, H, W]``;
        ``detach_trunk``: the value loss trains the head only, not the actor's features."""
        lead = x.shape[:-3]
        actor = cast(ConvNet, self.actors[k])
        f = actor.features(self._fmt(x.reshape(-1, *x.shape[-3:])))
        logits = actor.out_layer()(f)
        value = self.value_heads[k](f.detach() if detach_trunk else f)
        return logits.reshape(*lead, -1), value.reshape(lead)

    def logits(self, obs: torch.Tensor) -> torch.Tensor:
        """Own-policy logits ``[M, N, 5]``: actor k on agent k (or the one actor on all)."""
        if len(self.actors) == 1:
            return self._run(self.actors[0], obs)
        return torch.stack([self._run(a, obs[:, k]) for k, a in enumerate(self.actors)], dim=1)

    def values(self, obs: torch.Tensor, state: torch.Tensor | None) -> torch.Tensor:
        """Own-critic values ``[M, N]``."""
        return self.logits_and_values(obs, state)[1]

    def logits_and_values(
        self, obs: torch.Tensor, state: torch.Tensor | None, detach_trunk: bool = False
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """Own-policy logits ``[M, N, 5]`` and own-critic values ``[M, N]``."""
        if self.shared_trunk:
            if len(self.actors) == 1:
                return self._both(0, obs, detach_trunk)
            pairs = [self._both(k, obs[:, k], detach_trunk) for k in range(len(self.actors))]
            return torch.stack([p[0] for p in pairs], 1), torch.stack([p[1] for p in pairs], 1)
        logits = self.logits(obs)
        if self.central:
            assert state is not None
            return logits, self.critics[0](self._fmt(state))
        if len(self.critics) == 1:
            return logits, self._run(self.critics[0], obs).squeeze(-1)
        values = torch.stack(
            [self._run(c, obs[:, k]).squeeze(-1) for k, c in enumerate(self.critics)], dim=1
        )
        return logits, values

    def evaluate(
        self, obs: torch.Tensor, state: torch.Tensor | None, detach_trunk: bool = False
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """What the update trains: ``logits [M, K, N, 5]`` and ``values [M, K, N]``.

        K is 1 (each agent's sample trains its own learner) unless experience is shared, in which
        case every learner k sees every agent's sample (K = N learners)."""
        if not self.share_experience:
            logits, values = self.logits_and_values(obs, state, detach_trunk)
            return logits.unsqueeze(1), values.unsqueeze(1)
        if self.shared_trunk:
            pairs = [self._both(k, obs, detach_trunk) for k in range(len(self.actors))]
            return torch.stack([p[0] for p in pairs], 1), torch.stack([p[1] for p in pairs], 1)
        logits = torch.stack([self._run(a, obs) for a in self.actors], dim=1)
        values = torch.stack([self._run(c, obs).squeeze(-1) for c in self.critics], dim=1)
        return logits, values


# ============================================================================ the run


@dataclass
class RunResult:
    out_dir: Path
    policy_dir: Path | None
    updates: int
    global_step: int
    wall_time_s: float
    last_metrics: dict[str, float]


def _log_probs(logits: torch.Tensor, masks: torch.Tensor) -> torch.Tensor:
    return F.log_softmax(masked_logits(logits, masks), dim=-1)


def _checkpoint_env(env: Any) -> Any:
    try:
        return env_to_plain(env)
    except TypeError as exc:  # an env with parts a checkpoint cannot hold: resume resets it
        log.warning("environment state not checkpointed (%s); resume will reset episodes", exc)
        return None


def _restore_env(state: dict[str, Any], expect: type, path: Path) -> Any | None:
    """The checkpointed environment, or None when there is none or it no longer fits (a
    checkpoint from before a change to the simulator's classes, or a version 1 checkpoint whose
    environment is a pickle, never loaded): the run then goes on with freshly seeded episodes,
    so the resume is no longer exact, but nothing learned is lost."""
    tree = state.get("env")
    if tree is None:
        return None
    if state["version"] == 1:
        log.warning(
            "%s is a version 1 checkpoint: its environment is a pickle, which is not loaded "
            "(it could run code); resuming on fresh episodes",
            path,
        )
        return None
    try:
        return env_from_plain(tree, expect)
    except ValueError as exc:
        log.warning("checkpointed environment not restored (%s); resuming on fresh episodes", exc)
        return None


class Trainer:
    """One training run; :meth:`run` does the updates, writes metrics and checkpoints."""

    def __init__(
        self,
        cfg: TrainConfig,
        out_dir: str | Path,
        *,
        env: Any | None = None,
        command: str = "",
    ) -> None:
        self.cfg = cfg
        self.out_dir = Path(out_dir)
        self.command = command
        # ---- seeding: one numpy Generator and one torch Generator, both checkpointed
        self.rng = np.random.default_rng(cfg.seed)
        self.gen = torch.Generator().manual_seed(cfg.seed)
        torch.manual_seed(cfg.seed)  # network initialization below
        # ---- env setup
        if env is None:
            from uavfleet.train.envs import make_training_env

            env = make_training_env(cfg)
        self.env = env
        if tuple(env.grid_shape) != tuple(cfg.grid_shape) or env.num_agents != cfg.num_agents:
            raise ConfigError(
                f"env gives grid {tuple(env.grid_shape)} with {env.num_agents} agents, config "
                f"expects {cfg.grid_shape} with {cfg.num_agents}"
            )
        self.obs_shape = tuple(int(x) for x in env.obs_shape)
        self.state_shape = tuple(int(x) for x in env.state_shape) if cfg.critic_uses_state else None
        # ---- networks and optimizer
        self.nets = MultiAgentNets(cfg, self.obs_shape, self.state_shape)  # type: ignore[arg-type]
        self.optimizer = torch.optim.Adam(
            self.nets.parameters(), lr=cfg.learning_rate, eps=1e-5, weight_decay=cfg.weight_decay
        )
        self.init_steps = 0
        self.init_wall_s = 0.0
        if cfg.init_from:
            self._init_nets(cfg.init_from)
        self.buffer = self._allocate_buffer()
        self.update = 0
        self.global_step = 0
        self.imitated = False
        """the DAgger rounds of ``cfg.imitate_teacher`` are done (they run once, before PPO)"""
        self.wall_time_prev = 0.0
        self.next_obs: torch.Tensor | None = None
        self.next_masks: torch.Tensor | None = None
        self.next_state: torch.Tensor | None = None
        self.collector: Callable[[Trainer], tuple[list[Any], float]] | None = None
        """rollouts collected elsewhere (``uavfleet.train.ray_rollout``) instead of by
        :meth:`collect`; it fills :attr:`buffer`, ``next_*`` and ``global_step`` the same way"""

    def _allocate_buffer(self) -> RolloutBuffer:
        """A rollout buffer holding observations in the env's own dtype (uint8 encoding: a
        quarter of the float32 memory; decoded per minibatch)."""
        dtype = np.dtype(getattr(self.env, "obs_dtype", np.float32))
        return RolloutBuffer.allocate(
            self.cfg.num_steps,
            self.env.num_envs,
            self.cfg.num_agents,
            self.obs_shape,
            self.state_shape,
            NUM_ACTIONS,
            obs_dtype=torch.uint8 if dtype == np.uint8 else torch.float32,
        )

    def _init_nets(self, source: str) -> None:
        """Start from another run's networks (not its optimizer, counters or episodes)."""
        path = Path(source)
        if path.is_dir():
            path = path / CHECKPOINT_NAME
        try:
            state = load_checkpoint_file(path)
        except CheckpointError as exc:
            raise TrainError(f"init_from = {source!r}: {exc}") from None
        try:
            self.nets.load_state_dict(state["nets"])
        except RuntimeError as exc:
            first = str(exc).splitlines()[1:2] or [str(exc)]
            raise TrainError(
                f"init_from = {source!r}: its networks do not fit this config ({first[0].strip()})"
            ) from None
        self.init_steps = int(state["global_step"])
        self.init_wall_s = float(state["wall_time_s"])
        before = str(state.get("command") or "")
        if before and before not in self.command:
            self.command = f"{before}  # then: {self.command}" if self.command else before

    # ------------------------------------------------------------------ env plumbing

    def _observe(self, obs: np.ndarray) -> None:
        # as the env gives it (float32 or the uint8 encoding); float_obs() before a network
        self.next_obs = torch.from_numpy(np.ascontiguousarray(obs))
        self.next_masks = torch.from_numpy(
            np.ascontiguousarray(self.env.action_masks(), dtype=bool)
        )
        if self.state_shape is not None:
            self.next_state = torch.from_numpy(np.ascontiguousarray(self.env.state(), np.float32))

    def reset_env(self) -> None:
        self._observe(self.env.reset(self.cfg.seed))

    # ------------------------------------------------------------------ ALGO LOGIC: rollout

    def collect(self) -> tuple[list[Any], float]:
        """Fill the buffer with ``num_steps`` steps; returns finished episodes and live coverage."""
        cfg, buf = self.cfg, self.buffer
        episodes: list[Any] = []
        coverage = 0.0
        assert self.next_obs is not None and self.next_masks is not None
        for step in range(cfg.num_steps):
            buf.obs[step] = self.next_obs
            buf.masks[step] = self.next_masks
            if buf.states is not None:
                assert self.next_state is not None
                buf.states[step] = self.next_state
            with torch.no_grad():
                logits, values = self.nets.logits_and_values(
                    float_obs(self.next_obs), self.next_state
                )
                logp_all = _log_probs(logits, self.next_masks)
                b, n = logp_all.shape[:2]
                action = torch.multinomial(
                    logp_all.exp().reshape(b * n, -1), 1, generator=self.gen
                ).reshape(b, n)
                buf.actions[step] = action
                buf.logprobs[step] = logp_all.gather(-1, action.unsqueeze(-1)).squeeze(-1)
                buf.values[step] = values
            out = self.env.step(action.numpy())
            buf.rewards[step] = torch.from_numpy(np.asarray(out.rewards, dtype=np.float32))
            done = np.asarray(out.terminated) | np.asarray(out.truncated)
            buf.dones[step] = torch.from_numpy(done.astype(np.float32)).unsqueeze(-1)
            episodes.extend(out.episodes)
            coverage = float(np.mean(out.coverage))
            self._observe(out.obs)
        self.global_step += cfg.num_steps * self.env.num_envs
        return episodes, coverage

    # ------------------------------------------------------------------ ALGO LOGIC: update

    def learn(self, frac_done: float) -> dict[str, float]:
        """GAE over the buffer, then ``update_epochs`` passes of clipped PPO in minibatches."""
        cfg, buf, nets = self.cfg, self.buffer, self.nets
        lr = cfg.learning_rate * (1.0 - frac_done) if cfg.anneal_lr else cfg.learning_rate
        for group in self.optimizer.param_groups:
            group["lr"] = lr
        ent_coef = cfg.ent_coef
        if cfg.ent_coef_final is not None:
            ent_coef = cfg.ent_coef + (cfg.ent_coef_final - cfg.ent_coef) * frac_done

        with torch.no_grad():
            next_value = nets.values(float_obs(self.next_obs), self.next_state)  # type: ignore[arg-type]
            advantages, returns = compute_gae(
                buf.rewards, buf.values, buf.dones, next_value, cfg.gamma, cfg.gae_lambda
            )

        # flatten the batch: (T, B) -> S env-steps, agents stay a column axis
        n = cfg.num_agents
        b_obs = buf.obs.reshape(-1, *buf.obs.shape[2:])
        b_states = None if buf.states is None else buf.states.reshape(-1, *buf.states.shape[2:])
        b_masks = buf.masks.reshape(-1, n, NUM_ACTIONS)
        b_actions = buf.actions.reshape(-1, n)
        b_advantages = advantages.reshape(-1, 1, n)
        b_returns = returns.reshape(-1, 1, n)
        size = b_obs.shape[0]
        if nets.share_experience:
            # each learner's own old policy and value on every agent's sample, for its ratio
            old_lp, old_v = [], []
            with torch.no_grad():
                for lo in range(0, size, 1024):
                    sl = slice(lo, lo + 1024)
                    logits, values = nets.evaluate(float_obs(b_obs[sl]), None)
                    lp = _log_probs(logits, b_masks[sl].unsqueeze(1))
                    acts = b_actions[sl].unsqueeze(1).expand(-1, lp.shape[1], -1)
                    old_lp.append(lp.gather(-1, acts.unsqueeze(-1)).squeeze(-1))
                    old_v.append(values)
            b_logprobs, b_values = torch.cat(old_lp), torch.cat(old_v)
        else:
            b_logprobs = buf.logprobs.reshape(-1, 1, n)
            b_values = buf.values.reshape(-1, 1, n)

        # Critic warm-up: only the value loss, the actor's trunk detached, so that advantages
        # from a critic that does not yet fit an inherited policy cannot undo it.
        warmup = self.update < cfg.critic_warmup_updates
        mb_envsteps = max(1, cfg.minibatch_size // n)
        clipfracs: list[float] = []
        stats = {"pg": 0.0, "v": 0.0, "ent": 0.0, "kl": 0.0, "old_kl": 0.0}
        steps_done = 0
        for _epoch in range(cfg.update_epochs):
            order = torch.from_numpy(self.rng.permutation(size))
            for start in range(0, size, mb_envsteps):
                mb_inds = order[start : start + mb_envsteps]
                mb_states = None if b_states is None else b_states[mb_inds]
                logits, newvalue = nets.evaluate(float_obs(b_obs[mb_inds]), mb_states, warmup)
                mb_masks = b_masks[mb_inds].unsqueeze(1)
                logp_all = _log_probs(logits, mb_masks)
                mb_actions = b_actions[mb_inds].unsqueeze(1).expand(-1, logits.shape[1], -1)
                newlogprob = logp_all.gather(-1, mb_actions.unsqueeze(-1)).squeeze(-1)
                entropy = -(logp_all.exp() * logp_all.masked_fill(~mb_masks, 0.0)).sum(-1)

                logratio = newlogprob - b_logprobs[mb_inds]
                ratio = logratio.exp()
                with torch.no_grad():
                    old_approx_kl = (-logratio).mean()
                    approx_kl = ((ratio - 1) - logratio).mean()
                    clipfracs.append(float(((ratio - 1.0).abs() > cfg.clip_coef).float().mean()))

                mb_advantages = b_advantages[mb_inds]
                if cfg.norm_adv:
                    mb_advantages = (mb_advantages - mb_advantages.mean()) / (
                        mb_advantages.std() + 1e-8
                    )
                mb_advantages = mb_advantages.expand_as(ratio)

                # clipped surrogate
                pg_loss1 = -mb_advantages * ratio
                pg_loss2 = -mb_advantages * torch.clamp(ratio, 1 - cfg.clip_coef, 1 + cfg.clip_coef)
                pg_loss = torch.max(pg_loss1, pg_loss2).mean()

                # value loss
                mb_returns = b_returns[mb_inds].expand_as(newvalue)
                if cfg.clip_vloss:
                    v_loss_unclipped = (newvalue - mb_returns) ** 2
                    v_clipped = b_values[mb_inds] + torch.clamp(
                        newvalue - b_values[mb_inds], -cfg.clip_coef, cfg.clip_coef
                    )
                    v_loss_clipped = (v_clipped - mb_returns) ** 2
                    v_loss = 0.5 * torch.max(v_loss_unclipped, v_loss_clipped).mean()
                else:
                    v_loss = 0.5 * ((newvalue - mb_returns) ** 2).mean()

                entropy_loss = entropy.mean()
                loss = v_loss * cfg.vf_coef
                if not warmup:
                    loss = loss + pg_loss - ent_coef * entropy_loss

                self.optimizer.zero_grad(set_to_none=True)
                loss.backward()  # type: ignore[no-untyped-call]
                nn.utils.clip_grad_norm_(nets.parameters(), cfg.max_grad_norm)
                self.optimizer.step()
                steps_done += 1
                stats["pg"] += pg_loss.item()
                stats["v"] += v_loss.item()
                stats["ent"] += entropy_loss.item()
                stats["kl"] += float(approx_kl)
                stats["old_kl"] += float(old_approx_kl)
            if cfg.target_kl is not None and float(approx_kl) > cfg.target_kl:
                break

        y_pred = buf.values.flatten().numpy()
        y_true = returns.flatten().numpy()
        var_y = float(np.var(y_true))
        explained_var = math.nan if var_y == 0 else 1 - float(np.var(y_true - y_pred)) / var_y
        k = max(1, steps_done)
        return {
            "charts/learning_rate": lr,
            "charts/ent_coef": ent_coef,
            "losses/value_loss": stats["v"] / k,
            "losses/policy_loss": stats["pg"] / k,
            "losses/entropy": stats["ent"] / k,
            "losses/old_approx_kl": stats["old_kl"] / k,
            "losses/approx_kl": stats["kl"] / k,
            "losses/clipfrac": float(np.mean(clipfracs)) if clipfracs else 0.0,
            "losses/explained_variance": explained_var,
        }

    # ------------------------------------------------------------------ checkpoints

    @property
    def checkpoint_path(self) -> Path:
        return self.out_dir / CHECKPOINT_NAME

    def save_checkpoint(self, wall_time_s: float) -> None:
        state = {
            "config": self.cfg.to_dict(),
            "update": self.update,
            "global_step": self.global_step,
            "imitated": self.imitated,
            "wall_time_s": wall_time_s,
            "init_steps": self.init_steps,
            "init_wall_s": self.init_wall_s,
            "nets": self.nets.state_dict(),
            "optimizer": self.optimizer.state_dict(),
            "np_rng": self.rng.bit_generator.state,
            "torch_gen": self.gen.get_state(),
            "env": _checkpoint_env(self.env),
            "next_obs": self.next_obs,
            "next_masks": self.next_masks,
            "next_state": self.next_state,
            "command": self.command,
        }
        save_checkpoint_file(self.checkpoint_path, state)

    def load_checkpoint(self, path: Path) -> None:
        state = load_checkpoint_file(path)
        saved = from_dict(state["config"])
        diff = sorted(
            k
            for k, v in saved.to_dict().items()
            if k != "total_steps" and v != self.cfg.to_dict()[k]
        )
        if diff:
            raise TrainError(
                f"{path} was trained with a different config ({', '.join(diff)}); "
                "resume with the same settings or start a new --out directory"
            )
        self.nets.load_state_dict(state["nets"])
        self.optimizer.load_state_dict(state["optimizer"])
        self.rng.bit_generator.state = state["np_rng"]
        self.gen.set_state(state["torch_gen"])
        self.update = int(state["update"])
        self.global_step = int(state["global_step"])
        self.imitated = bool(state.get("imitated", False))
        self.wall_time_prev = float(state["wall_time_s"])
        env = _restore_env(state, type(self.env), path)
        if env is not None:
            self.env = env
            self.buffer = self._allocate_buffer()  # an older run's env may observe in float32
            self.next_obs, self.next_masks = state["next_obs"], state["next_masks"]
            self.next_state = state["next_state"]
        else:
            self._observe(self.env.reset(self.cfg.seed + self.update))

    # ------------------------------------------------------------------ imitation

    def _imitate(self, on_event: Callable[[dict[str, Any]], None] | None) -> None:
        """DAgger from ``cfg.imitate_teacher``; its time counts as training time, its env steps
        as training steps. Leaves ``DIR/imitation.csv`` and ``DIR/imitation.pt`` (the
        checkpoint as PPO starts, exportable on its own)."""
        from uavfleet.train.imitation import imitate, write_rounds

        start = time.monotonic()
        rows = imitate(self, on_event)
        self.imitated = True
        self.global_step += sum(int(r["env_steps"]) for r in rows)
        self.wall_time_prev += time.monotonic() - start
        write_rounds(rows, self.out_dir / IMITATION_LOG)
        _plot_imitation(self.out_dir)
        self.reset_env()  # PPO starts on fresh episodes
        self.save_checkpoint(self.wall_time_prev)
        shutil.copyfile(self.checkpoint_path, self.out_dir / IMITATION_CHECKPOINT)

    # ------------------------------------------------------------------ the loop

    def run(
        self,
        *,
        resume: bool = False,
        export: bool = True,
        on_update: Callable[[dict[str, float]], None] | None = None,
        on_imitation: Callable[[dict[str, Any]], None] | None = None,
    ) -> RunResult:
        cfg = self.cfg
        torch.set_num_threads(cfg.torch_threads)
        self.out_dir.mkdir(parents=True, exist_ok=True)
        metrics = MetricsLog(self.out_dir / "metrics.csv")
        if resume and self.checkpoint_path.exists():
            self.load_checkpoint(self.checkpoint_path)
            metrics.truncate(self.update)
            log.info("resumed at update %d (step %d)", self.update, self.global_step)
        elif resume:
            raise TrainError(f"--resume: no checkpoint at {self.checkpoint_path}")
        else:
            metrics.start()
            self.reset_env()
        if cfg.imitate_teacher and not self.imitated:
            self._imitate(on_imitation)
        start = time.monotonic()
        last: dict[str, float] = {}
        while True:
            frac_done = self.update / cfg.num_updates if cfg.num_updates else 1.0
            if cfg.time_limit_s is not None:
                spent = self.wall_time_prev + time.monotonic() - start
                frac_done = max(frac_done, spent / cfg.time_limit_s)
            if frac_done >= 1.0:
                break
            t0 = time.monotonic()
            episodes, live_coverage = (self.collector or Trainer.collect)(self)
            row = self.learn(frac_done)
            self.update += 1
            elapsed = self.wall_time_prev + time.monotonic() - start
            row = {
                "update": self.update,
                "global_step": self.global_step,
                "agent_steps": self.global_step * cfg.num_agents,
                "time/elapsed_s": elapsed,
                "charts/SPS": cfg.num_steps
                * self.env.num_envs
                * cfg.num_agents
                / max(1e-9, time.monotonic() - t0),
                "coverage/live": live_coverage,
                **episode_summary(episodes),
                **row,
            }
            metrics.append(row)
            last = row
            if on_update is not None:
                on_update(row)
            if self.update % cfg.checkpoint_every == 0:
                self.save_checkpoint(elapsed)
                _plot(self.out_dir)
        wall = self.wall_time_prev + time.monotonic() - start
        if self.update % cfg.checkpoint_every != 0:
            self.save_checkpoint(wall)
            _plot(self.out_dir)
        policy_dir = None
        if export:
            from uavfleet.train.export import export_policy

            try:
                policy_dir = export_policy(
                    self.nets,
                    cfg,
                    self.out_dir / "policy",
                    grid_shape=cfg.grid_shape,
                    train_steps=self.init_steps + self.global_step,
                    wall_time_s=self.init_wall_s + wall,
                    command=self.command,
                    name=self.out_dir.name,
                )
            except Exception as exc:
                # torch.jit.script reads the source files again: a run whose code was edited
                # while it trained fails here. The final checkpoint is already written.
                raise TrainError(
                    f"export failed ({type(exc).__name__}: {str(exc).splitlines()[0]}); the "
                    f"final checkpoint is saved, export it with: uavfleet export {self.out_dir} "
                    f"--out {self.out_dir / 'policy'}"
                ) from exc
        return RunResult(self.out_dir, policy_dir, self.update, self.global_step, wall, last)


def _plot(out_dir: Path) -> None:
    from uavfleet.train.plots import plot_curves

    try:
        plot_curves(out_dir / "metrics.csv", out_dir / "curves.png")
    except Exception as exc:  # a plot must never kill a long run
        log.warning("training curves not written: %s", exc)


def _plot_imitation(out_dir: Path) -> None:
    from uavfleet.train.plots import plot_imitation

    try:
        plot_imitation(out_dir / IMITATION_LOG, out_dir / "imitation.png")
    except Exception as exc:  # a plot must never kill a long run
        log.warning("imitation plot not written: %s", exc)


def nets_from_checkpoint(path: str | Path) -> tuple[MultiAgentNets, TrainConfig, dict[str, Any]]:
    """Rebuild the networks of a checkpoint (for ``uavfleet export``)."""
    state = load_checkpoint_file(path)
    cfg = from_dict(state["config"])
    obs = state["next_obs"]
    obs_shape = tuple(int(x) for x in obs.shape[-3:])
    st = state["next_state"]
    state_shape = None if st is None else tuple(int(x) for x in st.shape[-3:])
    nets = MultiAgentNets(cfg, obs_shape, state_shape)  # type: ignore[arg-type]
    nets.load_state_dict(state["nets"])
    return nets, cfg, state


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
) -> RunResult:
    """Train, log, checkpoint and export; see :class:`Trainer`."""
    trainer = Trainer(cfg, out_dir, env=env, command=command)
    return trainer.run(resume=resume, export=export, on_update=on_update, on_imitation=on_imitation)
