"""Multi-agent PPO on the batched simulator: IPPO, parameter sharing and a MAPPO central critic.

Read in algorithm order (CleanRL's ``ppo.py`` shape, and its names: ``advantages``, ``logratio``,
``approx_kl``, ``b_*`` for the flattened batch, ``mb_*`` for a minibatch): seeding, env, networks
and optimizer, storage ``(num_steps, num_envs, num_agents)``, then the loop of :meth:`updates`:
rollout (:meth:`Trainer.collect`), GAE and the minibatch epochs (:meth:`Trainer.learn`), one
metrics row per update. What comes before and after PPO (resume, imitation, checkpoints, export)
is ``uavfleet.train.pipeline``; the networks per mode are ``uavfleet.train.agents``.

Modes (see docs/training.md):
* ``ippo``: one actor and one critic per agent index, each trained on its own agent's transitions;
  with ``share_experience`` each learner also trains on its teammates' transitions (the paper's
  option; the PPO ratio is then taken against that learner's own old policy on those samples).
* ``shared``: one actor and one critic; agents are just more batch rows.
* ``mappo``: shared (or per-agent) actors on local observations, and a central critic on
  ``venv.state()`` with one value head per agent. Only the actors are exported.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Iterator
from typing import Any

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from uavfleet.core.claims import claim_in_order
from uavfleet.core.grid import NUM_ACTIONS
from uavfleet.train.agents import MultiAgentNets
from uavfleet.train.buffer import RolloutBuffer, compute_gae, float_obs
from uavfleet.train.checkpoint import load_init
from uavfleet.train.config import ConfigError, TrainConfig
from uavfleet.train.metrics import episode_summary
from uavfleet.train.networks import masked_logits
from uavfleet.train.teacher import NO_LABEL, Teacher, exploring

__all__ = ["Trainer"]


def _log_probs(logits: torch.Tensor, masks: torch.Tensor) -> torch.Tensor:
    return F.log_softmax(masked_logits(logits, masks), dim=-1)


def _teacher_cross_entropy(logp_all: torch.Tensor, labels: torch.Tensor) -> torch.Tensor:
    """Mean cross-entropy to the teacher's choice, ``logp_all [M, K, N, 5]`` and ``labels
    [M, N]``, over the labelled samples only (a UAV no longer exploring has none)."""
    labelled = (labels != NO_LABEL).unsqueeze(1).expand(logp_all.shape[:3])
    target = labels.clamp(min=0).unsqueeze(1).expand(logp_all.shape[:3])
    nll = -logp_all.gather(-1, target.unsqueeze(-1)).squeeze(-1)
    return _mean_over(nll, labelled)


def _mean_over(x: torch.Tensor, where: torch.Tensor | None) -> torch.Tensor:
    """The mean of ``x``, or of its entries ``where`` is set (0 when none is)."""
    if where is None:
        return x.mean()
    return torch.where(where, x, 0.0).sum() / where.sum().clamp(min=1)


def _team_mixed(rewards: np.ndarray, share: float) -> torch.Tensor:
    """``rewards [B, N]`` with each agent's replaced by ``share`` of the team's mean."""
    r = torch.from_numpy(rewards)
    if share == 0.0:
        return r
    return (1.0 - share) * r + share * r.mean(dim=-1, keepdim=True)


class Trainer:
    """The state of one PPO run (env, networks, optimizer, generators, counters) and its loop."""

    def __init__(self, cfg: TrainConfig, *, env: Any | None = None, command: str = "") -> None:
        self.cfg = cfg
        self.command = command
        """the command that trained this run, for the model card"""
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
            self._param_groups(), lr=cfg.learning_rate, eps=1e-5, weight_decay=cfg.weight_decay
        )
        self.teacher = (
            Teacher(cfg.kickstart_teacher, env.num_envs) if cfg.kickstart_teacher else None
        )
        """labels every state the student visits, for the kickstarting term"""
        self.init_steps = 0
        """env steps and seconds of the run ``init_from`` started from (they count in the card)"""
        self.init_wall_s = 0.0
        if cfg.init_from:
            self.init_steps, self.init_wall_s, before = load_init(self.nets, cfg.init_from)
            if before and before not in self.command:
                self.command = f"{before}  # then: {self.command}" if self.command else before
        # ---- storage and counters
        self.buffer = self.allocate_buffer()
        self.update = 0
        self.global_step = 0
        self.imitated = False
        """the DAgger rounds of ``cfg.imitate_teacher`` are done (they run once, before PPO)"""
        self.wall_time_prev = 0.0
        """seconds of training before the current :meth:`updates` loop (earlier sessions of a
        resumed run, imitation)"""
        self._loop_start: float | None = None
        self.next_obs: torch.Tensor | None = None
        self.next_masks: torch.Tensor | None = None
        self.next_state: torch.Tensor | None = None
        self.collector: Callable[[Trainer], tuple[list[Any], float]] | None = None
        """rollouts collected elsewhere (``uavfleet.train.ray_rollout``) instead of by
        :meth:`collect`; it fills :attr:`buffer`, ``next_*`` and ``global_step`` the same way"""

    def _param_groups(self) -> list[dict[str, Any]]:
        """One group, or with ``actor_lr_scale`` the actors apart from the critics and value
        heads; each group's ``lr_scale`` multiplies the run's learning rate."""
        if self.cfg.actor_lr_scale == 1.0:
            return [{"params": list(self.nets.parameters()), "lr_scale": 1.0}]
        actor = [p for a in self.nets.actors for p in a.parameters()]
        ids = {id(p) for p in actor}
        critic = [p for p in self.nets.parameters() if id(p) not in ids]
        return [
            {"params": actor, "lr_scale": self.cfg.actor_lr_scale},
            {"params": critic, "lr_scale": 1.0},
        ]

    def allocate_buffer(self) -> RolloutBuffer:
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
            labels=self.teacher is not None,
            # field networks: the rollout's planned rows, which the update then reuses
            planned_size=self.nets.plan_size if self.nets.plannable else 0,
            counted=self.cfg.sampling_uavs > 0 or self.cfg.claims,
        )

    # ------------------------------------------------------------------ env plumbing

    def _observe(self, obs: np.ndarray) -> None:
        # as the env gives it (float32 or the uint8 encoding); float_obs() before a network
        self.next_obs = torch.from_numpy(np.ascontiguousarray(obs))
        self.next_masks = torch.from_numpy(
            np.ascontiguousarray(self.env.action_masks(), dtype=bool)
        )
        if self.state_shape is not None:
            self.next_state = torch.from_numpy(np.ascontiguousarray(self.env.state(), np.float32))

    def reset_env(self, seed: int | None = None) -> None:
        """Fresh episodes in every environment (seeded by ``cfg.seed`` unless told)."""
        self._observe(self.env.reset(self.cfg.seed if seed is None else seed))
        if self.teacher is not None:
            self.teacher.started = False  # restarted on the new episodes by the next collect

    # ------------------------------------------------------------------ ALGO LOGIC: rollout

    def collect(self) -> tuple[list[Any], float]:
        """Fill the buffer with ``num_steps`` steps; returns finished episodes and live coverage."""
        cfg, buf = self.cfg, self.buffer
        episodes: list[Any] = []
        coverage = 0.0
        assert self.next_obs is not None and self.next_masks is not None
        teacher = self.teacher
        if teacher is not None and not teacher.started:
            teacher.start(self.env.scenarios)
        for step in range(cfg.num_steps):
            buf.obs[step] = self.next_obs
            buf.masks[step] = self.next_masks
            obs_f = float_obs(self.next_obs)  # decoded once, for the networks and the teacher
            if teacher is not None:
                assert buf.labels is not None
                labels = teacher.labels(obs_f.numpy(), self.next_masks.numpy())
                buf.labels[step] = torch.from_numpy(labels)
            if buf.states is not None:
                assert self.next_state is not None
                buf.states[step] = self.next_state
            with torch.inference_mode():  # no autograd bookkeeping at all (a no_grad'ed forward
                # still tracks versions); nothing made here is used by a backward pass
                x = self._network_input(obs_f)
                logits, values = self.nets.logits_and_values(
                    x, self.next_state, planned=self.nets.plannable
                )
                if buf.planned is not None:
                    buf.planned[step] = x
                logp_all = _log_probs(logits / cfg.policy_temperature, self.next_masks)
                action, counted = self._choose(logp_all, obs_f)
                if buf.counted is not None:
                    buf.counted[step] = counted
                buf.actions[step] = action
                buf.logprobs[step] = logp_all.gather(-1, action.unsqueeze(-1)).squeeze(-1)
                buf.values[step] = values
            out = self.env.step(action.numpy())
            buf.rewards[step] = _team_mixed(np.asarray(out.rewards, np.float32), cfg.team_reward)
            done = np.asarray(out.terminated) | np.asarray(out.truncated)
            buf.dones[step] = torch.from_numpy(done.astype(np.float32)).unsqueeze(-1)
            if teacher is not None:
                teacher.episodes_ended(done, self.env.scenarios)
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
            group["lr"] = lr * group.get("lr_scale", 1.0)
        # kickstarting: the teacher's weight decays linearly to 0 at kickstart_until
        kick_coef = 0.0
        if self.teacher is not None:
            kick_coef = cfg.kickstart_coef * max(0.0, 1.0 - frac_done / cfg.kickstart_until)
        ent_coef = cfg.ent_coef
        if cfg.ent_coef_final is not None:
            ent_coef = cfg.ent_coef + (cfg.ent_coef_final - cfg.ent_coef) * frac_done

        with torch.no_grad():
            x = self._network_input(float_obs(self.next_obs))  # type: ignore[arg-type]
            next_value = nets.logits_and_values(x, self.next_state, planned=nets.plannable)[1]
            advantages, returns = compute_gae(
                buf.rewards, buf.values, buf.dones, next_value, cfg.gamma, cfg.gae_lambda
            )

        # flatten the batch: (T, B) -> S env-steps, agents stay a column axis
        n = cfg.num_agents
        # Field networks read the rows the rollout planned (weightless distance fields), not
        # the observations: planned once per sample, for the rollout and every epoch.
        planned = buf.planned is not None
        b_obs = buf.obs if buf.planned is None else buf.planned
        b_obs = b_obs.reshape(-1, *b_obs.shape[2:])
        obs_of = (lambda idx: b_obs[idx]) if planned else (lambda idx: float_obs(b_obs[idx]))
        b_states = None if buf.states is None else buf.states.reshape(-1, *buf.states.shape[2:])
        b_masks = buf.masks.reshape(-1, n, NUM_ACTIONS)
        b_actions = buf.actions.reshape(-1, n)
        b_labels = None if buf.labels is None else buf.labels.reshape(-1, n)
        b_acting = self._acting(buf.obs)
        if buf.counted is not None:
            b_acting = buf.counted if b_acting is None else b_acting & buf.counted
        b_acting = None if b_acting is None else b_acting.reshape(-1, 1, n)
        b_advantages = advantages.reshape(-1, 1, n)
        b_returns = returns.reshape(-1, 1, n)
        size = b_obs.shape[0]
        if nets.share_experience:
            # each learner's own old policy and value on every agent's sample, for its ratio
            old_lp, old_v = [], []
            with torch.no_grad():
                for lo in range(0, size, 1024):
                    sl = slice(lo, lo + 1024)
                    logits, values = nets.evaluate(obs_of(sl), None, planned=planned)
                    lp = _log_probs(logits / cfg.policy_temperature, b_masks[sl].unsqueeze(1))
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
        stats = {"pg": 0.0, "v": 0.0, "ent": 0.0, "kl": 0.0, "old_kl": 0.0, "kick": 0.0}
        steps_done = 0
        for _epoch in range(cfg.update_epochs):
            order = torch.from_numpy(self.rng.permutation(size))
            for start in range(0, size, mb_envsteps):
                mb_inds = order[start : start + mb_envsteps]
                mb_states = None if b_states is None else b_states[mb_inds]
                logits, newvalue = nets.evaluate(obs_of(mb_inds), mb_states, warmup, planned)
                mb_masks = b_masks[mb_inds].unsqueeze(1)
                logp_all = _log_probs(logits / cfg.policy_temperature, mb_masks)
                mb_actions = b_actions[mb_inds].unsqueeze(1).expand(-1, logits.shape[1], -1)
                newlogprob = logp_all.gather(-1, mb_actions.unsqueeze(-1)).squeeze(-1)
                entropy = -(logp_all.exp() * logp_all.masked_fill(~mb_masks, 0.0)).sum(-1)

                logratio = newlogprob - b_logprobs[mb_inds]
                ratio = logratio.exp()
                with torch.no_grad():
                    old_approx_kl = (-logratio).mean()
                    approx_kl = ((ratio - 1) - logratio).mean()
                    clipfracs.append(float(((ratio - 1.0).abs() > cfg.clip_coef).float().mean()))

                # the samples whose action flew (all, unless exploring_only)
                acting = None if b_acting is None else b_acting[mb_inds]
                mb_advantages = b_advantages[mb_inds]
                flown = mb_advantages if acting is None else mb_advantages[acting]
                if cfg.norm_adv and flown.numel() > 1:
                    mb_advantages = (mb_advantages - flown.mean()) / (flown.std() + 1e-8)
                mb_advantages = mb_advantages.expand_as(ratio)
                acting = None if acting is None else acting.expand_as(ratio)

                # clipped surrogate
                pg_loss1 = -mb_advantages * ratio
                pg_loss2 = -mb_advantages * torch.clamp(ratio, 1 - cfg.clip_coef, 1 + cfg.clip_coef)
                pg_loss = _mean_over(torch.max(pg_loss1, pg_loss2), acting)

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

                entropy_loss = _mean_over(entropy, acting)
                loss = v_loss * cfg.vf_coef
                if not warmup:
                    loss = loss + pg_loss - ent_coef * entropy_loss
                if b_labels is not None:
                    kick = _teacher_cross_entropy(logp_all, b_labels[mb_inds])
                    stats["kick"] += kick.item()
                    if not warmup and kick_coef > 0.0:
                        loss = loss + kick_coef * kick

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
            **(
                {"charts/kickstart_coef": kick_coef, "losses/kickstart": stats["kick"] / k}
                if self.teacher is not None
                else {}
            ),
        }

    def _choose(
        self, logp_all: torch.Tensor, obs: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """The rollout's moves ``int64 [B, N]`` from the masked log-probabilities, and which of
        them the policy loss counts: with ``sampling_uavs`` only the drawn ones (the others are
        the argmax), with ``claims`` only those flown as chosen."""
        cfg = self.cfg
        b, n = logp_all.shape[:2]
        drawn = torch.ones((b, n), dtype=torch.bool)
        if cfg.sampling_uavs:
            drawn = torch.rand(b, n, generator=self.gen).argsort(-1).argsort(-1) < cfg.sampling_uavs
        if not cfg.claims:
            action = torch.multinomial(logp_all.exp().reshape(b * n, -1), 1, generator=self.gen)
            action = action.reshape(b, n)
            if cfg.sampling_uavs:
                action = torch.where(drawn, action, logp_all.argmax(-1))
            return action, drawn
        # Gumbel-max, as the runtime samples: the first choice is a draw from the policy and
        # the order of the perturbed scores is the claim's fallback order.
        u = torch.rand(logp_all.shape, generator=self.gen).clamp_(1e-12, 1.0 - 1e-12)
        scores = torch.where(drawn.unsqueeze(-1), logp_all - (-u.log()).log(), logp_all)
        assert self.next_masks is not None
        legal = scores.masked_fill(~self.next_masks, float("-inf")).double().numpy()
        obs_np = obs.numpy()
        claimed = np.stack([claim_in_order(legal[k], obs_np[k]) for k in range(b)])
        action = torch.from_numpy(claimed)
        return action, drawn & (action == torch.from_numpy(legal.argmax(-1)))

    def _network_input(self, obs: torch.Tensor) -> torch.Tensor:
        """What the networks read: float observations, or for field networks the rows planned
        from them (once, for actor and critic alike; calls then pass ``planned``)."""
        return self.nets.plan(obs) if self.nets.plannable else obs

    def _acting(self, obs: torch.Tensor) -> torch.Tensor | None:
        """``bool [T, B, N]``: the samples the policy loss counts with ``exploring_only`` (the
        UAVs still exploring); None: every one."""
        if not (self.cfg.exploring_only and self.cfg.auto_return):
            return None
        return torch.from_numpy(exploring(obs.numpy()))

    # ------------------------------------------------------------------ the loop

    def updates(self) -> Iterator[dict[str, float]]:
        """The PPO loop: rollout, GAE and update, until ``total_steps`` (or ``time_limit_s``) is
        spent; yields the metrics row of each update (``uavfleet.train.metrics.COLUMNS``)."""
        cfg = self.cfg
        self._loop_start = time.monotonic()
        while True:
            frac_done = self.update / cfg.num_updates if cfg.num_updates else 1.0
            if cfg.time_limit_s is not None:
                frac_done = max(frac_done, self.wall_time_s() / cfg.time_limit_s)
            if frac_done >= 1.0:
                return
            t0 = time.monotonic()
            if self.collector is not None and self.teacher is not None:
                raise ConfigError("kickstart_teacher: the teacher labels local rollouts only")
            episodes, live_coverage = (self.collector or Trainer.collect)(self)
            losses = self.learn(frac_done)
            self.update += 1
            yield {
                "update": self.update,
                "global_step": self.global_step,
                "agent_steps": self.global_step * cfg.num_agents,
                "time/elapsed_s": self.wall_time_s(),
                "charts/SPS": cfg.num_steps
                * self.env.num_envs
                * cfg.num_agents
                / max(1e-9, time.monotonic() - t0),
                "coverage/live": live_coverage,
                **episode_summary(episodes),
                **losses,
            }

    def wall_time_s(self) -> float:
        """Seconds of training so far, earlier sessions and imitation included."""
        if self._loop_start is None:
            return self.wall_time_prev
        return self.wall_time_prev + time.monotonic() - self._loop_start
