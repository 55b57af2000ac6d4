"""Training configuration: one frozen dataclass, presets, TOML files and ``key=value`` overrides.

Every field carries a one-line docstring (CleanRL style); :func:`field_docs` reads them back for
``uavfleet train --help`` and the docs. Derived sizes are computed once in ``__post_init__``, so a
config is never half-valid: a bad value raises :class:`ConfigError` naming the key and the value.
"""

from __future__ import annotations

import ast
import dataclasses
import inspect
import itertools
import math
import tomllib
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from functools import cache
from pathlib import Path
from typing import Any, get_type_hints

from uavfleet.core.errors import UavfleetError
from uavfleet.core.observation import UINT8_MAX_AGENTS
from uavfleet.core.scenario import ScenarioError, parse_spec

MODES = ("ippo", "shared", "mappo")
#: Network architectures: the paper's fixed-grid CNN, or the size-agnostic FieldNet.
ARCHS = ("conv", "field")
COMM_MODELS = ("shared", "per-agent")


class ConfigError(UavfleetError, ValueError):
    """A training configuration that cannot be used; the message names the key and the value."""


@dataclass(frozen=True, slots=True)
class TrainConfig:
    """Everything a training run depends on; recorded in checkpoints and in the model card."""

    # --- experiment
    seed: int = 1
    """seed of the environments, the network initialization and the action sampling"""
    env: tuple[str, ...] = ("random:20x20:0.1:3",)
    """training env specs; several are mixed by splitting the environments between them"""
    env_weights: tuple[float, ...] = ()
    """share of the environments per spec in `env` (empty: equal shares)"""
    total_steps: int = 2_000_000
    """environment steps of PPO (each one moves every UAV once); the imitation rounds come on top"""
    num_envs: int = 64
    """number of parallel environments in the batched simulator"""
    num_steps: int = 64
    """rollout length per environment between two updates"""
    time_limit_s: float | None = None
    """also stop after this many seconds of training; the lr and entropy schedules then follow
    whichever of steps or time runs out first (a time limit makes a resumed run inexact)"""
    torch_threads: int = 2
    """torch intra-op threads for training (1 is faster on a busy 2-core machine)"""
    checkpoint_every: int = 10
    """write DIR/checkpoint.pt every this many updates (and at the end)"""

    # --- environment options (passed to sim.make_vector_env)
    comm: str = "shared"
    """communication model: 'shared' (one fused map) or 'per-agent' (each UAV its own copy)"""
    comm_loss: float = 0.0
    """probability that a map delta between two UAVs is lost (per-agent comm)"""
    comm_delay: int = 0
    """steps of delay of map deltas between UAVs (per-agent comm)"""
    obs_noise: float = 0.0
    """observation noise level of the simulator"""
    auto_return: bool = True
    """the simulator flies a returning UAV (its map full, or only the way home left in the step
    budget) home by the shortest path"""
    rewards: Mapping[str, float] = field(default_factory=dict)
    """overrides of sim.RewardConfig fields, e.g. {new_cell = 1.0}"""
    policy_temperature: float = 1.0
    """PPO samples and trains softmax(logits / policy_temperature): below 1 the rollout flies
    close to the argmax, so PPO improves the policy a card with ``decision = "greedy"`` flies
    (the exported logits are the network's own)"""
    sampling_uavs: int = 0
    """0: every UAV draws its move from the policy. k >= 1: k UAVs of each env, chosen afresh
    each step, draw theirs and the others fly their argmax; the policy loss and entropy count
    only the drawn moves. PPO then improves a move against teammates that fly as the card does
    (``decision = "greedy"``), not against teammates' sampling noise"""
    claims: bool = False
    """the rollout applies the runtime's next-cell claim (uavfleet.core.claims; the mesh's in
    flight): UAVs choose in index order and one whose cell an earlier teammate claimed takes
    its next choice, a move the policy loss then does not count. Off, a same-cell pair is
    left to the simulator, which refuses one of them"""
    exploring_only: bool = False
    """with auto_return: the policy loss and entropy count only the UAVs still exploring (the
    simulator flies a returning UAV home, so what the policy said for it changed nothing, and
    its advantage is noise that would only move the policy)"""
    team_reward: float = 0.0
    """share of the team's mean reward in each agent's reward: 0 trains each agent on its own
    (the paper's), 1 on the team's alone, where a cell a teammate would have covered pays
    nothing extra and covering the area sooner is all that pays"""

    init_from: str = ""
    """checkpoint (or run folder) whose networks this run starts from, e.g. an imitation run's
    imitation.pt ('' for a fresh initialization); its steps and time count towards the card's"""

    critic_warmup_updates: int = 0
    """the first updates train only the critic (a shared trunk detached), so that a policy
    inherited from imitation or init_from is not undone by advantages of an unfitted critic"""
    actor_lr_scale: float = 1.0
    """the actors' learning rate as a share of learning_rate (the critic's): fine-tuning an
    imitated actor wants it far lower than a critic that still has to fit (PIRLNav: 0.06)"""
    kickstart_teacher: str = ""
    """baseline that labels every state the student visits during PPO ('' for none): a
    cross-entropy to its choice joins the PPO loss (kickstarting, Schmitt et al. 2018)"""
    kickstart_coef: float = 1.0
    """weight of that cross-entropy at the start of PPO"""
    kickstart_until: float = 0.5
    """share of the PPO run over which the weight decays linearly to 0"""

    # --- imitation before PPO (DAgger, see docs/training.md)
    imitate_teacher: str = ""
    """baseline whose actions the actor imitates before PPO starts ('' for none), e.g.
    'greedy-noholes'"""
    imitate_rounds: int = 4
    """DAgger rounds: the teacher flies the first, the student the later ones (teacher labels)"""
    imitate_steps: int = 32_000
    """environment steps collected per imitation round"""
    imitate_epochs: int = 3
    """passes over all imitation data gathered so far after each round"""

    # --- algorithm
    mode: str = "shared"
    """ippo (a network pair per agent), shared (one pair for all agents), mappo (central critic)"""
    share_actor: bool = True
    """mappo only: one actor for all agents (False: one actor per agent index)"""
    share_experience: bool = False
    """ippo only: each agent's learner also trains on its teammates' transitions (paper option)"""
    learning_rate: float = 1e-3
    """Adam learning rate"""
    anneal_lr: bool = False
    """decay the learning rate linearly to 0 over the run"""
    gamma: float = 0.9
    """discount factor"""
    gae_lambda: float = 0.95
    """lambda of generalized advantage estimation"""
    minibatch_size: int = 512
    """samples (agent-steps) per gradient step"""
    update_epochs: int = 4
    """passes over the rollout per update"""
    norm_adv: bool = True
    """normalize advantages per minibatch"""
    clip_coef: float = 0.2
    """PPO surrogate clipping coefficient"""
    clip_vloss: bool = True
    """clip the value loss as PPO does"""
    ent_coef: float = 0.01
    """entropy bonus coefficient at the start"""
    ent_coef_final: float | None = None
    """entropy coefficient at the end, reached linearly (None: constant)"""
    vf_coef: float = 0.5
    """value loss coefficient"""
    max_grad_norm: float = 1.0
    """gradient norm clipping"""
    weight_decay: float = 1e-4
    """L2 regularization (Adam weight decay)"""
    target_kl: float | None = None
    """stop the update epochs early when the approximate KL exceeds this"""

    # --- networks
    arch: str = "conv"
    """network: 'conv' (the paper's CNN, sized to the grid) or 'field' (size-agnostic: planned
    distance fields, an egocentric crop and pooled numbers; see docs/training.md)"""
    conv_channels: tuple[int, int] = (16, 16)
    """filters of the two 3x3 conv layers"""
    conv_padding: int = 0
    """zero padding of the conv layers (0 as in the paper)"""
    hidden: tuple[int, ...] = (256, 256)
    """sizes of the fully connected layers"""
    pool_each: bool = True
    """2x2 max pool after each conv (about 108 k parameters at 20x20); False: one pool after the
    second conv (the layout as drawn, 333 k parameters)"""
    shared_trunk: bool = False
    """ippo/shared: the critic is a value head on the actor's trunk (about half the update cost);
    False: a separate critic network as in the paper"""
    channels_last: bool = True
    """channels_last memory format (1.6-1.7x faster on this CPU)"""

    # --- derived (set in __post_init__)
    env_counts: tuple[int, ...] = field(init=False, default=())
    """environments per env spec"""
    num_agents: int = field(init=False, default=0)
    """UAVs per environment (from the env specs)"""
    grid_shape: tuple[int, int] = field(init=False, default=(0, 0))
    """grid the policy is trained on (from the env specs, padding included)"""
    batch_size: int = field(init=False, default=0)
    """agent-steps per update: num_envs * num_steps * num_agents"""
    num_updates: int = field(init=False, default=0)
    """updates over the run: total_steps // (num_envs * num_steps)"""

    def __post_init__(self) -> None:
        _validate(self)
        specs = []
        for text in self.env:
            try:
                specs.append(parse_spec(text))
            except ScenarioError as exc:
                raise ConfigError(f"env = {text!r}: {exc}") from None
        shapes = {s.grid_shape for s in specs}
        agents = {s.num_agents for s in specs}
        if len(shapes) > 1 or len(agents) > 1:
            raise ConfigError(
                f"env = {list(self.env)}: all specs need one grid and agent count, got grids "
                f"{sorted(shapes)} and agents {sorted(agents)} (use pad=HxW)"
            )
        weights = self.env_weights or (1.0,) * len(self.env)
        if len(weights) != len(self.env) or min(weights) < 0 or sum(weights) <= 0:
            raise ConfigError(
                f"env_weights = {list(self.env_weights)}: need one non-negative weight per env spec"
            )
        counts = _split(self.num_envs, weights)
        if len(self.env) > self.num_envs:
            raise ConfigError(f"num_envs = {self.num_envs}: fewer environments than env specs")
        n = agents.pop()
        if self.imitate_teacher and n > UINT8_MAX_AGENTS:
            raise ConfigError(
                f"imitate_teacher = {self.imitate_teacher!r}: DAgger stores observations in the "
                f"uint8 encoding, which holds up to {UINT8_MAX_AGENTS} UAVs; env has {n}"
            )
        per_update = self.num_envs * self.num_steps
        _set(self, "env_counts", counts)
        _set(self, "num_agents", n)
        _set(self, "grid_shape", shapes.pop())
        _set(self, "batch_size", per_update * n)
        # 0 updates only for imitation alone (total_steps = 0)
        _set(self, "num_updates", max(min(1, self.total_steps), self.total_steps // per_update))
        if not 0 <= self.sampling_uavs <= n:
            raise ConfigError(
                f"sampling_uavs = {self.sampling_uavs}: must be in 0..{n} (the UAVs per env)"
            )
        if self.minibatch_size > self.batch_size:
            raise ConfigError(
                f"minibatch_size = {self.minibatch_size}: larger than the batch "
                f"({self.batch_size} = num_envs * num_steps * num_agents)"
            )

    @property
    def imitation_total_steps(self) -> int:
        """Environment steps the DAgger rounds fly before PPO (0 without a teacher)."""
        if not self.imitate_teacher:
            return 0
        per_round = max(1, self.imitate_steps // self.num_envs) * self.num_envs
        return self.imitate_rounds * per_round

    @property
    def critic_uses_state(self) -> bool:
        return self.mode == "mappo"

    def to_dict(self) -> dict[str, Any]:
        """Init fields only, TOML/JSON friendly (tuples become lists)."""
        out: dict[str, Any] = {}
        for f in dataclasses.fields(self):
            if f.init:
                value = getattr(self, f.name)
                out[f.name] = (
                    list(value)
                    if isinstance(value, tuple)
                    else dict(value)
                    if isinstance(value, Mapping)
                    else value
                )
        return out

    def replace(self, **changes: Any) -> TrainConfig:
        return from_dict({**self.to_dict(), **changes})


def _set(cfg: TrainConfig, name: str, value: Any) -> None:
    object.__setattr__(cfg, name, value)


def _split(total: int, weights: Iterable[float]) -> tuple[int, ...]:
    """Largest-remainder split of ``total`` by ``weights``, each share at least 1."""
    w = list(weights)
    raw = [total * x / sum(w) for x in w]
    counts = [max(1, int(r)) for r in raw]
    while sum(counts) < total:
        i = max(range(len(w)), key=lambda k: raw[k] - counts[k])
        counts[i] += 1
    while sum(counts) > total:
        i = max(range(len(w)), key=lambda k: counts[k])
        counts[i] -= 1
    return tuple(counts)


def _validate(cfg: TrainConfig) -> None:
    def bad(key: str, why: str) -> ConfigError:
        return ConfigError(f"{key} = {getattr(cfg, key)!r}: {why}")

    if cfg.total_steps < (0 if cfg.imitate_teacher else 1):
        raise bad(
            "total_steps", "must be at least 1 (0 only with imitate_teacher: imitation alone)"
        )
    positive = ("num_envs", "num_steps", "torch_threads", "checkpoint_every")
    for key in (*positive, "minibatch_size", "update_epochs"):
        if getattr(cfg, key) < 1:
            raise bad(key, "must be at least 1")
    # Bounds past any real run: a typo beyond them asked for terabytes, or overflowed the
    # seeders, in a traceback (the seed leaves room for the offsets added to it).
    for key, most in (("num_envs", 4096), ("num_steps", 100_000), ("seed", 2**32 - 1)):
        if not 0 <= getattr(cfg, key) <= most:
            raise bad(key, f"must be in {0 if key == 'seed' else 1}..{most}")
    if not cfg.env:
        raise bad("env", "at least one env spec is needed")
    if cfg.mode not in MODES:
        raise bad("mode", f"must be one of {', '.join(MODES)}")
    if cfg.comm not in COMM_MODELS:
        raise bad("comm", f"must be one of {', '.join(COMM_MODELS)}")
    for key in ("comm_loss", "obs_noise"):
        if not 0.0 <= getattr(cfg, key) <= 1.0:
            raise bad(key, "must be in [0, 1]")
    if cfg.comm_delay < 0:
        raise bad("comm_delay", "must be >= 0")
    for key in ("gamma", "gae_lambda"):
        if not 0.0 <= getattr(cfg, key) <= 1.0:
            raise bad(key, "must be in [0, 1]")
    for key in ("learning_rate", "clip_coef", "max_grad_norm"):
        if getattr(cfg, key) <= 0:
            raise bad(key, "must be positive")
    for key in ("ent_coef", "vf_coef", "weight_decay"):
        if getattr(cfg, key) < 0:
            raise bad(key, "must be >= 0")
    if cfg.ent_coef_final is not None and cfg.ent_coef_final < 0:
        raise bad("ent_coef_final", "must be >= 0 or None")
    if cfg.time_limit_s is not None and cfg.time_limit_s <= 0:
        raise bad("time_limit_s", "must be positive or None")
    if cfg.target_kl is not None and cfg.target_kl <= 0:
        raise bad("target_kl", "must be positive or None")
    if len(cfg.conv_channels) != 2 or min(cfg.conv_channels) < 1:
        raise bad("conv_channels", "must be two positive filter counts")
    if not cfg.hidden or min(cfg.hidden) < 1:
        raise bad("hidden", "must be one or more positive layer sizes")
    if cfg.conv_padding not in (0, 1):
        raise bad("conv_padding", "must be 0 or 1")
    if cfg.arch not in ARCHS:
        raise bad("arch", f"must be one of {', '.join(ARCHS)}")
    if cfg.arch == "field" and cfg.mode == "mappo":
        raise bad("arch", "the field network reads one agent's observation, not mappo's state")
    if cfg.shared_trunk and cfg.mode == "mappo":
        raise bad("shared_trunk", "a central critic reads the global state, not the actor's trunk")
    if cfg.share_experience and cfg.mode != "ippo":
        raise bad("share_experience", "only applies to mode = 'ippo' (shared modes pool anyway)")
    if not (math.isfinite(cfg.policy_temperature) and 0.05 <= cfg.policy_temperature <= 10.0):
        raise bad("policy_temperature", "must be in [0.05, 10]")
    if isinstance(cfg.sampling_uavs, bool) or not isinstance(cfg.sampling_uavs, int):
        raise bad("sampling_uavs", "must be an integer")
    if not 0.0 <= cfg.team_reward <= 1.0:
        raise bad("team_reward", "must be in [0, 1]")
    if cfg.critic_warmup_updates < 0:
        raise bad("critic_warmup_updates", "must be >= 0")
    if not 0.0 < cfg.actor_lr_scale <= 1.0:
        raise bad("actor_lr_scale", "must be in (0, 1]")
    if cfg.kickstart_coef < 0.0:
        raise bad("kickstart_coef", "must be >= 0")
    if not 0.0 < cfg.kickstart_until <= 1.0:
        raise bad("kickstart_until", "must be in (0, 1]")
    for key in ("imitate_rounds", "imitate_steps", "imitate_epochs"):
        if getattr(cfg, key) < 1:
            raise bad(key, "must be at least 1")
    if cfg.imitate_teacher:
        from uavfleet.baselines import BASELINE_NAMES

        if cfg.imitate_teacher not in BASELINE_NAMES:
            raise bad("imitate_teacher", f"must be '' or one of {', '.join(BASELINE_NAMES)}")
    if cfg.kickstart_teacher:
        from uavfleet.baselines import BASELINE_NAMES

        if cfg.kickstart_teacher not in BASELINE_NAMES:
            raise bad("kickstart_teacher", f"must be '' or one of {', '.join(BASELINE_NAMES)}")
    if not all(isinstance(v, int | float) and math.isfinite(v) for v in dict(cfg.rewards).values()):
        raise bad("rewards", "values must be finite numbers")


# --------------------------------------------------------------------------- presets

#: The paper's hyperparameters (lr 1e-3, grad clip 1.0, L2 1e-4, gamma 0.9, 500-step horizon).
PAPER: dict[str, Any] = {
    "env": ["random:20x20:0.1:3:steps=500"],
    "mode": "ippo",
    "learning_rate": 1e-3,
    "max_grad_norm": 1.0,
    "weight_decay": 1e-4,
    "gamma": 0.9,
    "auto_return": False,
}

#: What trained best here: one shared network, padded smaller maps mixed in, entropy decayed.
FAST: dict[str, Any] = {
    "env": [
        "random:20x20:0.1:3:steps=500",
        "random:20x20:0.1:3:steps=500:min=10x10:pad=20x20",
    ],
    "env_weights": [3.0, 1.0],
    "mode": "shared",
    "shared_trunk": True,
    "num_envs": 64,
    "num_steps": 64,
    "learning_rate": 7e-4,
    "gamma": 0.95,
    "ent_coef": 0.01,
    "ent_coef_final": 0.002,
    "update_epochs": 3,
    "conv_padding": 1,
    "rewards": {"frontier_approach": 0.3},
    "torch_threads": 1,
}

#: ``fast`` with a leaner learner, for the update's speed on a CPU (benchmarks/README.md):
#: conv filters 8 then 16 (the first conv, at full resolution, is the update's largest cost),
#: fully connected layers of 128 and 2 epochs per update: 70,165 actor parameters at 20x20
#: against fast's 173,077.
LEAN: dict[str, Any] = {
    **FAST,
    "conv_channels": [8, 16],
    "hidden": [128, 128],
    "update_epochs": 2,
}

PRESETS: dict[str, dict[str, Any]] = {"paper": PAPER, "fast": FAST, "lean": LEAN}


# --------------------------------------------------------------------------- building configs


@cache
def field_docs() -> dict[str, str]:
    """Field name -> its docstring, read from this class's source."""
    tree = ast.parse(inspect.getsource(TrainConfig))
    body = tree.body[0].body  # type: ignore[attr-defined]
    docs: dict[str, str] = {}
    for prev, node in itertools.pairwise(body):
        if (
            isinstance(prev, ast.AnnAssign)
            and isinstance(prev.target, ast.Name)
            and isinstance(node, ast.Expr)
            and isinstance(node.value, ast.Constant)
            and isinstance(node.value.value, str)
        ):
            docs[prev.target.id] = node.value.value.strip()
    return docs


def init_fields() -> dict[str, dataclasses.Field[Any]]:
    return {f.name: f for f in dataclasses.fields(TrainConfig) if f.init}


@cache
def _hints() -> dict[str, Any]:
    return get_type_hints(TrainConfig)


def _hint_text(hint: Any) -> str:
    """``float``, ``tuple[str, ...]``, ``int | None``: a type as its annotation reads, not
    ``<class 'float'>``."""
    return hint.__name__ if isinstance(hint, type) else str(hint).replace("typing.", "")


def _coerce(key: str, value: Any) -> Any:
    """Check and convert one value (from TOML or JSON) to the field's type."""
    hint = _hint_text(_hints()[key])
    fail = ConfigError(f"{key} = {value!r}: expected {hint}")
    if key == "rewards":
        if not isinstance(value, Mapping):
            raise fail
        return dict(value)
    if hint.startswith("tuple"):
        if isinstance(value, str):
            value = [value]
        if not isinstance(value, list | tuple):
            raise fail
        elem = float if "float" in hint else int if "int" in hint else str
        try:
            return tuple(_scalar(elem, v, fail) for v in value)
        except ConfigError:
            raise fail from None
    optional = "None" in hint
    if value is None or (optional and isinstance(value, str) and value.lower() == "none"):
        if not optional:
            raise fail
        return None
    base = bool if "bool" in hint else float if "float" in hint else int if "int" in hint else str
    return _scalar(base, value, fail)


def _scalar(kind: type, value: Any, fail: ConfigError) -> Any:
    if kind is bool:
        if isinstance(value, bool):
            return value
        if isinstance(value, str) and value.lower() in ("true", "false", "1", "0", "yes", "no"):
            return value.lower() in ("true", "1", "yes")
        raise fail
    if kind is str:
        if not isinstance(value, str):
            raise fail
        return value
    if isinstance(value, bool):
        raise fail
    if kind is int:
        if isinstance(value, int):
            return value
        if isinstance(value, float) and value.is_integer():
            return int(value)
        if isinstance(value, str):
            try:
                return int(value.replace("_", ""))
            except ValueError:
                raise fail from None
        raise fail
    if isinstance(value, int | float):
        return float(value)
    if isinstance(value, str):
        try:
            return float(value)
        except ValueError:
            raise fail from None
    raise fail


def from_dict(data: Mapping[str, Any]) -> TrainConfig:
    """A config from plain values; unknown keys and wrong types raise :class:`ConfigError`."""
    known = init_fields()
    unknown = sorted(set(data) - set(known))
    if unknown:
        raise ConfigError(f"unknown config key(s) {unknown}; known: {', '.join(sorted(known))}")
    return TrainConfig(**{k: _coerce(k, v) for k, v in data.items()})


def parse_override(text: str) -> tuple[str, Any]:
    """``key=value`` (value in TOML syntax, or a bare string); ``rewards.NAME=x`` sets a reward."""
    if "=" not in text:
        raise ConfigError(f"override {text!r} must look like key=value")
    key, raw = (s.strip() for s in text.split("=", 1))
    try:
        value = tomllib.loads(f"v = {raw}")["v"]
    except tomllib.TOMLDecodeError:
        value = raw
    return key, value


def apply_overrides(data: dict[str, Any], overrides: Iterable[str]) -> dict[str, Any]:
    out = dict(data)
    for text in overrides:
        key, value = parse_override(text)
        if key.startswith("rewards."):
            rewards = dict(out.get("rewards", {}))
            rewards[key.split(".", 1)[1]] = value
            out["rewards"] = rewards
        else:
            if key not in init_fields():
                raise ConfigError(f"override {text!r}: unknown config key {key!r}")
            out[key] = value
    return out


def load_toml(path: str | Path) -> dict[str, Any]:
    """Read a TOML config file (top-level keys are config fields; a [rewards] table)."""
    path = Path(path)
    try:
        return tomllib.loads(path.read_text(encoding="utf-8"))
    except UnicodeDecodeError as exc:
        raise ConfigError(
            f"config {path} is not UTF-8 text (byte {exc.start}); TOML must be"
        ) from None
    except OSError as exc:
        raise ConfigError(f"cannot read config {path}: {exc.strerror or exc}") from None
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"config {path} is not valid TOML: {exc}") from None


def build_config(
    preset: str | None = None,
    config_file: str | Path | None = None,
    overrides: Iterable[str] = (),
    **explicit: Any,
) -> TrainConfig:
    """Defaults <- preset <- TOML file <- ``key=value`` overrides <- explicit keyword values
    (those that are not None)."""
    data: dict[str, Any] = {}
    if preset is not None:
        if preset not in PRESETS:
            raise ConfigError(f"preset = {preset!r}: choose one of {', '.join(PRESETS)}")
        data.update(PRESETS[preset])
    if config_file is not None:
        file_data = load_toml(config_file)
        if "preset" in file_data and preset is None:
            name = file_data.pop("preset")
            if name not in PRESETS:
                raise ConfigError(
                    f"{config_file}: preset = {name!r}: choose one of {list(PRESETS)}"
                )
            data = {**PRESETS[name], **data}
        file_data.pop("preset", None)
        data = _with_layer(data, file_data)
    overrides = list(overrides)
    overridden = apply_overrides(data, overrides)
    named = {parse_override(text)[0].split(".")[0] for text in overrides}
    # --set and the explicit flags are one layer, the command line (the flags win within it).
    command_line = {k: overridden[k] for k in named}
    command_line.update({k: v for k, v in explicit.items() if v is not None})
    return from_dict(_with_layer(data, command_line))


def _with_layer(data: dict[str, Any], layer: Mapping[str, Any]) -> dict[str, Any]:
    """``data`` with the keys of a later layer on top. Env weights belong to the env specs they
    came with: a layer that replaces the specs but not the weights drops the weights (equal
    weights then), so ``--preset fast --env SPEC`` does not keep the preset's two weights."""
    out = {**data, **layer}
    if (
        "env" in layer
        and "env_weights" not in layer
        and _specs(layer["env"]) != _specs(data.get("env"))
    ):
        out.pop("env_weights", None)
    return out


def _specs(value: Any) -> list[Any]:
    return [value] if isinstance(value, str) else list(value or ())


def to_toml(cfg: TrainConfig) -> str:
    """The config as TOML text (what ``--config`` reads back)."""
    lines: list[str] = []
    rewards = {}
    for key, value in cfg.to_dict().items():
        if key == "rewards":
            rewards = value
            continue
        if value is None:
            lines.append(f"# {key} = none (unset)")
            continue
        lines.append(f"{key} = {_toml_value(value)}")
    if rewards:
        lines.append("\n[rewards]")
        lines.extend(f"{k} = {_toml_value(v)}" for k, v in rewards.items())
    return "\n".join(lines) + "\n"


def _toml_value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return '"' + value.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(value, list | tuple):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    return repr(value)
