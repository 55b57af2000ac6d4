"""The one observation builder, used by the simulator in training and by the agent in flight.

Channels (``float32 [C, H, W]``, in this order; see docs/observation.md):

0. ``obstacle``   1 on obstacles and padding (cells outside the area)
1. ``self``       1 on the agent's own cell
2. ``teammates``  1 on each teammate's cell
3. ``explored``   1 on explored cells (the agent's own fused copy)
4. ``frontier``   1 on explored free cells with an unexplored free 4-neighbour
5. ``visitation`` L-fusion visit count, ``min(L, VISIT_NORM) / VISIT_NORM``
6. ``state``      0 everywhere except the base cell, which holds the agent's phase:
                  ``1/3`` exploring, ``2/3`` returning, ``1`` done

The builder is vectorized over any leading batch axes (environments), so the batched simulator
and a single agent in flight call the very same function.

Besides ``float32`` it writes a lossless ``uint8`` encoding, ``value * OBS_FIXED_POINT``: every
channel value is a multiple of 1/12 (0/1 maps, visits in quarters, phases in thirds), so
``uint8 / 12`` gives back the float32 observation bit for bit, at a quarter of the bytes. The
batched simulator offers it for training (``obs_dtype="uint8"``); flight uses float32.
"""

from __future__ import annotations

import math
from enum import IntEnum
from typing import Any

import numpy as np
import numpy.typing as npt

from uavfleet.core.fusion import FusionMap, frontier_of

OBS_SPEC_VERSION = 1
OBS_CHANNELS: tuple[str, ...] = (
    "obstacle",
    "self",
    "teammates",
    "explored",
    "frontier",
    "visitation",
    "state",
)
NUM_CHANNELS = len(OBS_CHANNELS)
#: Visit counts at or above this read as 1.0 in the visitation channel.
VISIT_NORM = 4.0


class Phase(IntEnum):
    EXPLORING = 0
    RETURNING = 1
    DONE = 2


#: Value written on the base cell of the state channel, indexed by :class:`Phase`.
PHASE_VALUES = np.array([1.0 / 3.0, 2.0 / 3.0, 1.0], dtype=np.float32)
_VISIT_CAP = int(VISIT_NORM)
assert _VISIT_CAP == VISIT_NORM, "the visitation cap is a whole number of visits"
#: ``uint8`` observations hold ``value * OBS_FIXED_POINT`` (exact: quarters and thirds).
OBS_FIXED_POINT = 12
#: Most UAVs the ``uint8`` encoding holds: done UAVs share the base cell, and their count * 12
#: in the teammates channel must fit a byte.
UINT8_MAX_AGENTS = 255 // OBS_FIXED_POINT
OBS_DTYPES = (np.dtype(np.float32), np.dtype(np.uint8))
_PHASE_FIXED = np.rint(PHASE_VALUES * OBS_FIXED_POINT).astype(np.uint8)
#: Up to this many cells in a batch, the teammates channel comes from one count over all cells.
_COUNT_ALL_MAX = 16_384


def build_observations(
    obstacles: npt.NDArray[np.bool_],
    explored: npt.NDArray[np.bool_],
    lfusion: npt.NDArray[np.integer],
    positions: npt.NDArray[np.integer],
    phases: npt.NDArray[np.integer],
    base: npt.NDArray[np.integer],
    out: npt.NDArray[Any] | None = None,
    dtype: npt.DTypeLike = np.float32,
) -> npt.NDArray[Any]:
    """Observations for every agent, ``float32 [..., N, 7, H, W]`` (or the ``uint8`` fixed-point
    encoding with ``dtype=np.uint8``; ``out``'s dtype wins when it is given).

    Shapes, with ``...`` any batch axes (environments) and N agents:
    ``obstacles [..., H, W]``; ``explored [..., N, H, W]`` and ``lfusion [..., N, H, W]``, each
    agent's own view (broadcast a shared map with ``[..., 1, H, W]``); ``positions [..., N, 2]``
    as (row, col); ``phases [..., N]``; ``base [..., 2]``.
    """
    positions = np.asarray(positions)
    batch = positions.shape[:-2]
    n = positions.shape[-2]
    h, w = obstacles.shape[-2:]
    hw = h * w
    c = len(OBS_CHANNELS)
    if out is None:
        out = np.empty((*batch, n, c, h, w), dtype=dtype)
    kind = out.dtype
    if kind not in OBS_DTYPES:
        raise TypeError(f"observations are float32 or uint8, not {kind}")
    fixed = kind == np.uint8
    if fixed and n > UINT8_MAX_AGENTS:
        raise ValueError(f"the uint8 encoding holds up to {UINT8_MAX_AGENTS} UAVs, not {n}")
    one = OBS_FIXED_POINT if fixed else 1
    if not out.flags.c_contiguous:
        out[...] = build_observations(
            obstacles, explored, lfusion, positions, phases, base, dtype=kind
        )
        return out
    e = math.prod(batch)
    explored, lfusion = np.asarray(explored), np.asarray(lfusion)
    m = max(explored.shape[-3], lfusion.shape[-3])
    # Flat per-environment views: [E, 1, HW] obstacles, [E, M, HW] maps (M = 1 for a shared map).
    obst = _fit(obstacles, (*batch, h, w)).reshape(e, 1, hw)
    expl = _fit(explored, (*batch, m, h, w)).reshape(e, m, hw)
    lf = _fit(lfusion, (*batch, m, h, w)).reshape(e, m, hw)
    flat = out.reshape(e, n, c, hw)
    # The map channels are the same for every agent reading one map: fill them once per map
    # copy, then broadcast the whole block over the agents in one copy.
    block = flat if m == n else np.empty((e, m, c, hw), dtype=kind)
    cells = (positions[..., 0] * w + positions[..., 1]).reshape(e, n)
    env = np.arange(e)[:, None]
    # Channels 0-5 straight from their sources, scaled on the way (one pass each).
    scale = kind.type(one)
    _put(block[:, :, 0], obst, scale)
    block[:, :, 1] = 0
    _put(block[:, :, 3], expl, scale)
    frontier = frontier_of(expl.reshape(e, m, h, w), obst.reshape(e, 1, h, w))
    _put(block[:, :, 4], frontier.reshape(e, m, hw), scale)
    # integer min straight into the block: exact, and one pass instead of a temporary
    np.minimum(lf, _VISIT_CAP, out=block[:, :, 5], casting="unsafe")
    if fixed:
        block[:, :, 5] *= OBS_FIXED_POINT // _VISIT_CAP
    else:
        block[:, :, 5] *= 1.0 / VISIT_NORM
    block[:, :, 6] = 0
    # Teammates: every agent's cell goes into the block's teammates channel; below, each agent
    # takes itself out of it. A count over all E*HW cells is cheapest for a few environments;
    # for many it would zero and convert a large array, so add one agent index at a time there
    # (within one index no two updates hit one cell).
    if e * hw <= _COUNT_ALL_MAX:
        counts = np.bincount((env * hw + cells).ravel(), minlength=e * hw)
        _put(block[:, :, 2], counts.reshape(e, 1, hw), scale)
    else:
        block[:, :, 2] = 0
        rows = env[:, 0]
        for k in range(n):
            block[rows, :, 2, cells[:, k]] += scale
    if block is not flat:
        flat[...] = block
    agent = np.arange(n)[None, :]
    flat[env, agent, 1, cells] = one
    flat[env, agent, 2, cells] -= one  # (env, agent) pairs are distinct: no lost updates
    base = np.asarray(base)
    base_cell = _fit(base[..., 0] * w + base[..., 1], batch).reshape(e, 1)
    values = (_PHASE_FIXED if fixed else PHASE_VALUES)[_fit(phases, (*batch, n)).reshape(e, n)]
    flat[env, agent, 6, base_cell] = values
    return out


def _put(dst: npt.NDArray[Any], src: npt.NDArray[Any], scale: Any) -> None:
    """``dst[...] = src * scale`` in one pass (a plain copy for float32's scale of 1)."""
    if scale == 1:
        dst[...] = src
    else:
        np.multiply(src, scale, out=dst, casting="unsafe")


def _fit(x: npt.ArrayLike, shape: tuple[int, ...]) -> npt.NDArray[Any]:
    """``x`` as an array of ``shape``, broadcasting only when it is not that shape already."""
    arr = np.asarray(x)
    return arr if arr.shape == shape else np.broadcast_to(arr, shape)


def observe(
    obstacles: npt.NDArray[np.bool_],
    fusion: FusionMap,
    positions: npt.NDArray[np.integer],
    agent: int,
    phase: Phase,
    base: tuple[int, int],
) -> npt.NDArray[np.float32]:
    """One agent's observation ``float32 [7, H, W]`` from its own fusion map copy.

    ``positions [N, 2]`` are all known UAV cells; row ``agent`` is this agent's own.
    """
    positions = np.asarray(positions, dtype=np.int64)
    order = np.r_[agent, np.delete(np.arange(len(positions)), agent)]
    phases = np.zeros(len(positions), dtype=np.int64)
    phases[0] = int(phase)
    obs = build_observations(
        obstacles,
        fusion.explored[None],
        fusion.lfusion()[None],
        positions[order],
        phases,
        np.asarray(base),
    )
    single: npt.NDArray[np.float32] = obs[0]
    return single
