"""Where an env's scenarios come from (a spec, a file, one scenario, a list) and its options."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from sim.comm import CommConfig
from sim.mapgen import sample_many
from sim.rewards import RewardConfig
from sim.world import SimOptions
from uavfleet.core.errors import UavfleetError
from uavfleet.core.faults import DEFAULT_LEASE
from uavfleet.core.scenario import RandomSpec, Scenario, load_suite, parse_spec
from uavfleet.core.sensing import DEFAULT_SENSE_RADIUS, SensingError, check_radius

#: What make_env / make_vector_env accept as their first argument.
ScenarioLike = Scenario | RandomSpec | str | Path | Sequence[Scenario]


class SimConfigError(UavfleetError, ValueError):
    """Scenarios or options that the simulator cannot use, with the reason."""


@dataclass(frozen=True)
class ScenarioSource:
    """A fresh random map per episode (``spec``) or a fixed list of scenarios.

    Episode ``k`` of environment ``i`` in a batch of ``B`` uses ``scenarios[(i + k * B) % L]``,
    so a single env (B = 1) cycles through the list and a batch with ``B == L`` pins scenario ``i``
    to env ``i``.
    """

    label: str
    grid_shape: tuple[int, int]
    num_agents: int
    spec: RandomSpec | None = None
    scenarios: tuple[Scenario, ...] = ()

    def draw(self, env: int, episode: int, num_envs: int, rng: np.random.Generator) -> Scenario:
        return self.draw_many(np.array([env]), np.array([episode]), num_envs, [rng])[0]

    def draw_many(
        self,
        envs: npt.NDArray[np.int64],
        episodes: npt.NDArray[np.int64],
        num_envs: int,
        rngs: Sequence[np.random.Generator],
        typed: Any = None,
    ) -> list[Scenario]:
        """:meth:`draw` for environments ``envs`` at their ``episodes``, ``rngs[k]`` drawing env
        ``envs[k]``'s map: a spec's maps in one compiled call (:mod:`sim.mapgen`; ``typed``, when
        the caller keeps one, is every environment's generator as a numba typed list)."""
        if self.spec is not None:
            index = None if typed is None else np.asarray(envs, dtype=np.int64)
            return sample_many(self.spec, self.label, rngs, typed, index)
        count = len(self.scenarios)
        pairs = zip(envs.tolist(), episodes.tolist(), strict=True)
        return [self.scenarios[(e + k * num_envs) % count] for e, k in pairs]


#: The overlap metric keeps one bit per agent in an int64 per cell.
MAX_AGENTS = 62


def resolve_source(source: ScenarioLike | ScenarioSource) -> ScenarioSource:
    resolved = _resolve(source)
    if resolved.num_agents > MAX_AGENTS:
        raise SimConfigError(
            f"{resolved.label}: {resolved.num_agents} agents; the simulator supports up to "
            f"{MAX_AGENTS}"
        )
    return resolved


def _resolve(source: ScenarioLike | ScenarioSource) -> ScenarioSource:
    if isinstance(source, ScenarioSource):
        return source
    if isinstance(source, RandomSpec):
        return ScenarioSource(source.text or "random", source.grid_shape, source.num_agents, source)
    if isinstance(source, Scenario):
        return _from_list([source], source.name)
    if isinstance(source, str | Path):
        text = str(source)
        if not text.strip():  # Path("") is ".", the current folder: name the real mistake
            raise SimConfigError("empty env spec; give one like random:20x20:0.1:3 or a file")
        if text.startswith("random:"):
            spec = parse_spec(text)
            return ScenarioSource(text, spec.grid_shape, spec.num_agents, spec)
        if not Path(text).exists():
            raise SimConfigError(
                f"{text!r} is neither a spec like random:20x20:0.1:3 nor an existing scenario file"
            )
        return _from_list(load_suite(text), Path(text).stem)
    if isinstance(source, Sequence) and not isinstance(source, str | bytes):
        items = list(source)
        if not items or not all(isinstance(s, Scenario) for s in items):
            raise SimConfigError("a scenario list must be a non-empty list of Scenario objects")
        return _from_list(items, items[0].name if len(items) == 1 else f"{len(items)} scenarios")
    raise SimConfigError(f"cannot make an env from {type(source).__name__}")


def _from_list(items: Sequence[Scenario], label: str) -> ScenarioSource:
    shapes = {s.shape for s in items}
    agents = {s.num_agents for s in items}
    if len(shapes) > 1:
        raise SimConfigError(
            f"all scenarios of one env must share a grid shape, got {sorted(shapes)}; "
            "pad them (Scenario.padded) to one shape"
        )
    if len(agents) > 1:
        raise SimConfigError(f"all scenarios of one env must have one agent count, got {agents}")
    return ScenarioSource(label, items[0].shape, items[0].num_agents, None, tuple(items))


_OPTION_KEYS = (
    "rewards",
    "auto_return",
    "return_margin",
    "comm",
    "comm_loss",
    "comm_delay",
    "snapshot_every",
    "snapshot_loss",
    "obs_noise",
    "hidden_obstacles",
    "sense_radius",
    "lose_uavs",
    "loss_lease",
)


def spec_options(source: ScenarioSource, **kwargs: Any) -> dict[str, Any]:
    """``kwargs`` over the simulator options a spec string names (``:hidden=1:sense=1:lose=1``);
    a keyword that contradicts the spec raises :class:`SimConfigError`."""
    if source.spec is None:
        return kwargs
    merged = dict(source.spec.env_options)
    for key, value in kwargs.items():
        if key in merged and merged[key] != value:
            raise SimConfigError(
                f"{source.label}: the spec sets {key}={merged[key]}, the option says {value}"
            )
        merged[key] = value
    return merged


def make_options(options: SimOptions | None = None, **kwargs: Any) -> SimOptions:
    """Build :class:`SimOptions` from the keyword options of ``make_env``; unknown names and
    out-of-range values raise :class:`SimConfigError`."""
    unknown = set(kwargs) - set(_OPTION_KEYS)
    if unknown:
        raise SimConfigError(
            f"unknown env option(s) {sorted(unknown)}; known: {', '.join(_OPTION_KEYS)}"
        )
    if options is not None:
        if kwargs:
            raise SimConfigError("pass either options=SimOptions(...) or keyword options")
        return options
    rewards = kwargs.get("rewards")
    if rewards is None:
        rewards = RewardConfig()
    elif isinstance(rewards, Mapping):
        rewards = RewardConfig.from_dict(dict(rewards))
    elif not isinstance(rewards, RewardConfig):
        raise SimConfigError("rewards must be a RewardConfig or a dict of term weights")
    comm_mode = kwargs.get("comm", "shared")
    if isinstance(comm_mode, CommConfig):
        comm = comm_mode
    else:
        comm = CommConfig(
            mode=comm_mode,
            loss=float(kwargs.get("comm_loss", 0.0)),
            delay=int(kwargs.get("comm_delay", 0)),
            snapshot_every=int(kwargs.get("snapshot_every", 20)),
            snapshot_loss=kwargs.get("snapshot_loss"),
        )
    noise = float(kwargs.get("obs_noise", 0.0))
    if not 0.0 <= noise <= 1.0:
        raise SimConfigError(f"obs_noise must be a probability in [0, 1], got {noise}")
    margin = int(kwargs.get("return_margin", 2))
    if margin < 0:
        raise SimConfigError(f"return_margin must be >= 0, got {margin}")
    hidden = float(kwargs.get("hidden_obstacles", 0.0))
    if not 0.0 <= hidden <= 1.0:
        raise SimConfigError(f"hidden_obstacles must be a share in [0, 1], got {hidden}")
    try:
        radius = check_radius(kwargs.get("sense_radius", DEFAULT_SENSE_RADIUS))
    except SensingError as exc:
        raise SimConfigError(str(exc)) from None
    lose = kwargs.get("lose_uavs", 0)
    lease = kwargs.get("loss_lease", DEFAULT_LEASE)
    for name, value, least in (("lose_uavs", lose, 0), ("loss_lease", lease, 1)):
        if isinstance(value, bool) or not isinstance(value, int) or value < least:
            raise SimConfigError(f"{name} must be a whole number >= {least}, got {value!r}")
    return SimOptions(
        rewards=rewards,
        auto_return=bool(kwargs.get("auto_return", True)),
        return_margin=margin,
        comm=comm,
        obs_noise=noise,
        hidden_obstacles=hidden,
        sense_radius=radius,
        lose_uavs=lose,
        loss_lease=lease,
    )
