"""The simulated grid world: a PettingZoo ``ParallelEnv`` and a batched numpy twin.

Both are the same :class:`~sim.world.World` (B = 1 or B > 1). The mock MAVLink vehicle lives in
``sim.mock_vehicle`` and is not imported here (the two halves of ``sim`` are independent). The
names below are imported on first use (PEP 562), so ``import sim.mock_vehicle`` does not load
the grid world, numba and PettingZoo (about 0.35 s at every mock vehicle's start).
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from sim.comm import CommConfig, CommConfigError
    from sim.env import CoverageEnv
    from sim.rewards import RewardConfig
    from sim.sources import (
        ScenarioLike,
        ScenarioSource,
        SimConfigError,
        make_options,
        resolve_source,
    )
    from sim.vector import VectorEnv, VectorStep
    from sim.world import EpisodeStats, SimOptions, World, state_channel_names
    from uavfleet.core import OBS_CHANNELS

#: Public name -> the module it lives in.
_LAZY = {
    "CommConfig": "sim.comm",
    "CommConfigError": "sim.comm",
    "CoverageEnv": "sim.env",
    "RewardConfig": "sim.rewards",
    "ScenarioLike": "sim.sources",
    "ScenarioSource": "sim.sources",
    "SimConfigError": "sim.sources",
    "make_options": "sim.sources",
    "resolve_source": "sim.sources",
    "VectorEnv": "sim.vector",
    "VectorStep": "sim.vector",
    "EpisodeStats": "sim.world",
    "SimOptions": "sim.world",
    "World": "sim.world",
    "state_channel_names": "sim.world",
    "OBS_CHANNELS": "uavfleet.core",
}


def __getattr__(name: str) -> Any:
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module 'sim' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value  # later lookups skip this function
    return value


def make_env(
    scenario_or_spec: ScenarioLike,
    *,
    render_mode: str | None = None,
    options: SimOptions | None = None,
    **kwargs: Any,
) -> CoverageEnv:
    """A PettingZoo ParallelEnv over a ``Scenario``, a spec string (``random:20x20:0.1:3``), a
    scenario/suite JSON path or a list of Scenarios (cycled per episode).

    Options (keywords): ``rewards`` (RewardConfig or dict), ``auto_return``, ``return_margin``,
    ``comm`` ("shared" | "per-agent"), ``comm_loss``, ``comm_delay``, ``snapshot_every``,
    ``snapshot_loss``, ``obs_noise``, ``hidden_obstacles`` (share of each map's obstacles not
    declared, 0..1), ``sense_radius`` (Chebyshev, >= 1), ``lose_uavs``, ``loss_lease`` (steps).
    A spec string may name the last ones too (``:hidden=1:sense=1:lose=1``).
    """
    from sim.env import CoverageEnv
    from sim.sources import make_options, resolve_source, spec_options

    source = resolve_source(scenario_or_spec)
    return CoverageEnv(source, make_options(options, **spec_options(source, **kwargs)), render_mode)


def make_vector_env(
    spec_or_scenarios: ScenarioLike,
    num_envs: int,
    *,
    options: SimOptions | None = None,
    reuse_obs_buffer: bool = False,
    obs_dtype: str = "float32",
    **kwargs: Any,
) -> VectorEnv:
    """B environments stepped at once with automatic reset (same options as :func:`make_env`).

    A list of ``num_envs`` scenarios pins scenario i to env i. ``reuse_obs_buffer=True`` returns
    the same observation array every step, read-only (the world's own: no copy; copy it if you
    keep it past the next step).
    ``obs_dtype="uint8"`` returns the lossless fixed-point encoding of the same observations
    (``value * uavfleet.core.OBS_FIXED_POINT``, a quarter of the bytes; divide by 12 to read).
    """
    from sim.sources import make_options, resolve_source, spec_options
    from sim.vector import VectorEnv

    source = resolve_source(spec_or_scenarios)
    return VectorEnv(
        source,
        num_envs,
        make_options(options, **spec_options(source, **kwargs)),
        reuse_obs_buffer=reuse_obs_buffer,
        obs_dtype=obs_dtype,
    )


__all__ = [
    "OBS_CHANNELS",
    "CommConfig",
    "CommConfigError",
    "CoverageEnv",
    "EpisodeStats",
    "RewardConfig",
    "ScenarioLike",
    "ScenarioSource",
    "SimConfigError",
    "SimOptions",
    "VectorEnv",
    "VectorStep",
    "World",
    "make_env",
    "make_options",
    "make_vector_env",
    "resolve_source",
    "state_channel_names",
]
