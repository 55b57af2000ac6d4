"""Export: the actor(s) as a TorchScript file plus a model card, in a policy folder.

Only the actor is exported, wrapped in a tiny module (the Stable-Baselines3 recipe) whose
``forward(obs float32 [N, 7, H, W]) -> logits float32 [N, 5]`` is all the runtime calls. Masking
stays in the runtime. With one actor per agent index (IPPO), row i goes to actor ``i % K``.
The format sits behind this module and :mod:`uavfleet.onboard.runtime`, so moving to
``torch.export`` touches those two only.
"""

from __future__ import annotations

import copy
import types
from pathlib import Path
from typing import Any

import torch
from torch import nn

from uavfleet.core.card import (
    FORMAT,
    POLICY_NAME,
    AreaLimits,
    PolicyCard,
    sha256_file,
    update_card,
)
from uavfleet.core.grid import ACTION_NAMES
from uavfleet.core.observation import OBS_CHANNELS, OBS_SPEC_VERSION
from uavfleet.train.config import TrainConfig
from uavfleet.train.networks import count_parameters, make_actor

__all__ = [
    "FIELD_LIMITS",
    "export_policy",
    "export_untrained_policy",
    "policy_module",
    "update_card",
]

#: What a size-agnostic (``arch = "field"``) policy's card accepts unless export is told
#: otherwise: the sizes and fleets its tests and evaluation suites cover (12x12 to 64x64 areas,
#: 1 to 8 UAVs).
FIELD_LIMITS = AreaLimits(rows=(12, 64), cols=(12, 64), uavs=(1, 8))


class ActorPolicy(nn.Module):
    """One actor for every row."""

    def __init__(self, actor: nn.Module) -> None:
        super().__init__()
        self.actor = actor

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        out: torch.Tensor = self.actor(obs)
        return out


class IndexedActorsPolicy(nn.Module):
    """Per-agent actors: row i goes to actor ``i % K``."""

    def __init__(self, actors: nn.ModuleList) -> None:
        super().__init__()
        self.actors = actors
        self.num_actors = len(actors)

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        out = torch.zeros(obs.shape[0], 5, dtype=obs.dtype)
        rows = torch.arange(obs.shape[0])
        for k, actor in enumerate(self.actors):
            sel = rows[rows % self.num_actors == k]
            if sel.numel() > 0:
                out[sel] = actor(obs[sel])
        return out


def policy_module(nets: Any) -> nn.Module:
    """The eager module that gets scripted (CPU, eval mode, contiguous memory format)."""
    actors = copy.deepcopy(nets.actors).cpu().eval()
    actors = actors.to(memory_format=torch.contiguous_format)
    module = ActorPolicy(actors[0]) if len(actors) == 1 else IndexedActorsPolicy(actors)
    return module.eval()


def algorithm_name(cfg: TrainConfig) -> str:
    """E.g. ``ppo-parameter-sharing``, or ``dagger(greedy-noholes)+ppo-parameter-sharing`` for
    a run that imitated a baseline first (``dagger(greedy-noholes)`` alone with no PPO steps)."""
    if cfg.mode == "ippo":
        ppo = "ippo+shared-experience" if cfg.share_experience else "ippo"
    elif cfg.mode == "mappo":
        ppo = "mappo" if cfg.share_actor else "mappo-per-agent-actors"
    else:
        ppo = "ppo-parameter-sharing"
    if not cfg.imitate_teacher:
        return ppo
    dagger = f"dagger({cfg.imitate_teacher})"
    return f"{dagger}+{ppo}" if cfg.total_steps else dagger


def script(module: nn.Module) -> torch.jit.ScriptModule:
    scripted = torch.jit.script(module)
    frozen: torch.jit.ScriptModule = torch.jit.freeze(scripted.eval())
    return frozen


def export_policy(
    nets: Any,
    cfg: TrainConfig,
    directory: str | Path,
    *,
    grid_shape: tuple[int, int],
    train_steps: int,
    wall_time_s: float,
    command: str,
    name: str | None = None,
    evaluation: dict[str, Any] | None = None,
    decision: str = "sample",
    limits: AreaLimits | None = None,
) -> Path:
    """Write ``policy.pt`` and ``card.json`` into ``directory``; returns the directory.

    A size-agnostic network (``cfg.arch == "field"``) gets ``limits`` (default
    :data:`FIELD_LIMITS`) in its card; a fixed-grid one none (its areas are padded)."""
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    module = policy_module(nets)
    scripted = script(module)
    path = directory / POLICY_NAME
    scripted.save(str(path))
    card = PolicyCard(
        name=name or directory.name,
        format=FORMAT,
        obs_spec_version=OBS_SPEC_VERSION,
        channels=tuple(OBS_CHANNELS),
        grid_shape=(int(grid_shape[0]), int(grid_shape[1])),
        actions=tuple(ACTION_NAMES),
        algorithm=algorithm_name(cfg),
        config=cfg.to_dict(),
        train_steps=int(train_steps),
        wall_time_s=round(float(wall_time_s), 1),
        torch_version=torch.__version__,
        sha256=sha256_file(path),
        command=command,
        evaluation=dict(evaluation or {}),
        num_agents=cfg.num_agents,
        parameters=count_parameters(module),
        decision=decision,
        temperature=cfg.policy_temperature,  # sampling as trained
        limits=(limits or FIELD_LIMITS) if cfg.arch == "field" else None,
    )
    card.write(directory)
    return directory


def export_untrained_policy(
    directory: str | Path, grid_shape: tuple[int, int], *, command: str, **actor_sizes: Any
) -> Path:
    """Export a freshly initialized actor (seeded) for ``grid_shape``: a real policy file for
    tests and timing benchmarks where no trained policy of that grid exists (``arch="field"``:
    a size-agnostic one, ``grid_shape`` then only named in its card)."""
    torch.manual_seed(0)
    actor = make_actor(len(OBS_CHANNELS), grid_shape, **actor_sizes)
    nets = types.SimpleNamespace(actors=nn.ModuleList([actor]))
    return export_policy(
        nets,
        TrainConfig(arch=actor_sizes.get("arch", "conv")),
        directory,
        grid_shape=grid_shape,
        train_steps=0,
        wall_time_s=0.0,
        command=command,
    )
