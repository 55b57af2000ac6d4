"""The networks of one run, laid out per algorithm mode: who has an actor, who a critic.

``networks.py`` builds one network (``make_actor``, ``make_critic``: every net of a run is made
through them, whatever the architecture behind them); this module decides how many of them a
run has and which agent's samples go through which, so the PPO loop, imitation, checkpoints and
export see one module with one calling convention, ``obs [M, N, C, H, W]``:

* ``ippo``: one actor and one critic per agent index (``share_experience``: every learner also
  reads every agent's samples, see :meth:`MultiAgentNets.evaluate`);
* ``shared``: one actor and one critic for all agents;
* ``mappo``: shared (or per-agent) actors and one central critic on the global state;
* ``shared_trunk``: instead of a critic network, a value head on each actor's last hidden layer.

Its parameter names (``actors.0.conv.0.weight``, ...) are the keys of every checkpoint's
``nets`` state dict, so they must not change.
"""

from __future__ import annotations

from typing import Any, cast

import torch
from torch import nn

from uavfleet.train.config import ConfigError, TrainConfig
from uavfleet.train.fieldnet import FieldNet
from uavfleet.train.networks import ConvNet, make_actor, make_critic, make_value_head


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
        self.plannable = all(isinstance(net, FieldNet) for net in [*self.actors, *self.critics])
        """every network is a field network: :meth:`plan` can do their weightless planning
        once for all of them (the ``planned`` calls below then read its rows)"""
        if cfg.channels_last:
            self.to(memory_format=torch.channels_last)  # type: ignore[call-overload]

    def critics_from_actors(self) -> str:
        """Start each critic from its actor's weights (all but the output layer), so that a
        critic added to an imitated actor begins from features that already read the task;
        returns what was done, for the log. A central critic reads the state: it starts fresh."""
        if self.central or not self.critics:
            return "start fresh"
        for k, critic in enumerate(self.critics):
            actor = cast(ConvNet, self.actors[k if len(self.actors) > 1 else 0])
            out = next(name for name, m in actor.named_modules() if m is actor.out_layer())
            trunk = {n: t for n, t in actor.state_dict().items() if not n.startswith(f"{out}.")}
            critic.load_state_dict(trunk, strict=False)
        return "start from the actors' trunks"

    def _fmt(self, x: torch.Tensor) -> torch.Tensor:
        if self.channels_last:
            return x.contiguous(memory_format=torch.channels_last)
        return x

    @property
    def plan_size(self) -> int:
        """The width of :meth:`plan`'s rows."""
        return cast(FieldNet, self.actors[0]).plan_size

    def plan(self, obs: torch.Tensor) -> torch.Tensor:
        """``obs [..., C, H, W]`` (float) -> the planned rows ``[..., P]`` that the calls below
        take with ``planned=True`` (only when :attr:`plannable`)."""
        rows = cast(FieldNet, self.actors[0]).plan_flat(obs.reshape(-1, *obs.shape[-3:]))
        return rows.reshape(*obs.shape[:-3], -1)

    def _run(self, net: nn.Module, x: torch.Tensor, planned: bool = False) -> torch.Tensor:
        """``net`` on ``x [..., C, H, W]`` (or planned rows ``[..., P]``) -> ``[..., out]``."""
        if planned:
            y: torch.Tensor = cast(FieldNet, net).forward_planned(x.reshape(-1, x.shape[-1]))
            return y.reshape(*x.shape[:-1], y.shape[-1])
        lead = x.shape[:-3]
        y = net(self._fmt(x.reshape(-1, *x.shape[-3:])))
        return y.reshape(*lead, y.shape[-1])

    def _both(
        self, k: int, x: torch.Tensor, detach_trunk: bool = False, planned: bool = False
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """Logits and value of actor k with its value head (shared trunk), ``x [..., C, H, W]``
        (or planned rows); ``detach_trunk``: the value loss trains the head only, not the
        actor's features."""
        if planned:
            lead = x.shape[:-1]
            f = cast(FieldNet, self.actors[k]).features_planned(x.reshape(-1, x.shape[-1]))
        else:
            lead = x.shape[:-3]
            f = cast(ConvNet, self.actors[k]).features(self._fmt(x.reshape(-1, *x.shape[-3:])))
        logits = cast(ConvNet, self.actors[k]).out_layer()(f)
        value = self.value_heads[k](f.detach() if detach_trunk else f)
        return logits.reshape(*lead, -1), value.reshape(lead)

    def logits(self, obs: torch.Tensor, planned: bool = False) -> torch.Tensor:
        """Own-policy logits ``[M, N, 5]``: actor k on agent k (or the one actor on all)."""
        if len(self.actors) == 1:
            return self._run(self.actors[0], obs, planned)
        return torch.stack(
            [self._run(a, obs[:, k], planned) for k, a in enumerate(self.actors)], dim=1
        )

    def logits_and_values(
        self,
        obs: torch.Tensor,
        state: torch.Tensor | None,
        detach_trunk: bool = False,
        planned: bool = False,
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """Own-policy logits ``[M, N, 5]`` and own-critic values ``[M, N]``."""
        p = planned
        if self.shared_trunk:
            if len(self.actors) == 1:
                return self._both(0, obs, detach_trunk, p)
            pairs = [self._both(k, obs[:, k], detach_trunk, p) for k in range(len(self.actors))]
            return torch.stack([x[0] for x in pairs], 1), torch.stack([x[1] for x in pairs], 1)
        logits = self.logits(obs, p)
        if self.central:
            assert state is not None
            return logits, self.critics[0](self._fmt(state))
        if len(self.critics) == 1:
            return logits, self._run(self.critics[0], obs, p).squeeze(-1)
        values = torch.stack(
            [self._run(c, obs[:, k], p).squeeze(-1) for k, c in enumerate(self.critics)], dim=1
        )
        return logits, values

    def evaluate(
        self,
        obs: torch.Tensor,
        state: torch.Tensor | None,
        detach_trunk: bool = False,
        planned: bool = False,
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """What the update trains: ``logits [M, K, N, 5]`` and ``values [M, K, N]``; ``obs``
        are :meth:`plan`'s rows when ``planned``.

        K is 1 (each agent's sample trains its own learner) unless experience is shared, in which
        case every learner k sees every agent's sample (K = N learners)."""
        p = planned
        if not self.share_experience:
            logits, values = self.logits_and_values(obs, state, detach_trunk, p)
            return logits.unsqueeze(1), values.unsqueeze(1)
        if self.shared_trunk:
            pairs = [self._both(k, obs, detach_trunk, p) for k in range(len(self.actors))]
            return torch.stack([x[0] for x in pairs], 1), torch.stack([x[1] for x in pairs], 1)
        logits = torch.stack([self._run(a, obs, p) for a in self.actors], dim=1)
        values = torch.stack([self._run(c, obs, p).squeeze(-1) for c in self.critics], dim=1)
        return logits, values
