"""The one observation builder, used by the simulator in training and by the agent in flight.

Channels (``float32 [C, H, W]``, in this order; see docs/observation.md):

0. ``obstacle``   1 on the obstacles this agent's map knows: declared, sensed (by it or by a
                  teammate whose news reached it), and padding (cells outside the area); a
                  hidden obstacle nobody has sensed reads 0, like any unexplored free cell
1. ``self``       1 on the agent's own cell
2. ``teammates``  1 on each teammate's cell (a lost teammate, once its liveliness lapsed, none)
3. ``explored``   1 on explored cells (the agent's own fused copy)
4. ``frontier``   1 on explored free cells with an unexplored free 4-neighbour
5. ``visitation`` L-fusion visit count, ``min(L, VISIT_NORM) / VISIT_NORM``
6. ``state``      0 everywhere except the base cell, which holds the agent's phase:
                  ``1/3`` exploring, ``2/3`` returning, ``1`` done

The builder is vectorized over any leading batch axes (environments). ``build_observations``
takes any of them in (row, col) form and hands them, flattened, to ``fill_observations``, which
computes every channel; the batched simulator, whose state is flat already, calls
``fill_observations`` directly, and a single agent in flight reaches it through ``observe``.

Besides ``float32`` it writes a lossless ``uint8`` encoding, ``value * OBS_FIXED_POINT``: every
channel value is a multiple of 1/12 (0/1 maps, visits in quarters, phases in thirds), so
``uint8 / 12`` gives back the float32 observation bit for bit, at a quarter of the bytes. The
batched simulator offers it for training (``obs_dtype="uint8"``); flight uses float32.
"""

from __future__ import annotations

import functools
import math
from enum import IntEnum
from typing import Any

import numpy as np
import numpy.typing as npt

from uavfleet.core.fusion import FusionMap, frontier_of

#: 2: the obstacle channel is the agent's own knowledge (declared | sensed | padding), not the
#: truth. On a fully declared area both versions are the same observation (see
#: :data:`SERVES_SPEC_VERSIONS`).
OBS_SPEC_VERSION = 2
#: Spec versions a policy may have been trained on and still be fed by this builder. Version 1
#: read the true obstacle map, which version 2 reads too wherever every obstacle is declared;
#: where some are hidden it is not the same, and the runtime refuses a version-1 policy there.
SERVES_SPEC_VERSIONS = (1, 2)


def spec_refusal(version: int, *, hidden_terrain: bool) -> str | None:
    """Why this builder cannot serve a policy trained on observation spec ``version`` (None if
    it can); ``hidden_terrain``: the area may hold obstacles that are not declared."""
    if version not in SERVES_SPEC_VERSIONS:
        served = ", ".join(map(str, SERVES_SPEC_VERSIONS))
        return (
            f"trained on observation spec version {version}; this agent builds version "
            f"{OBS_SPEC_VERSION} and serves policies of versions {served}"
        )
    if version < 2 and hidden_terrain:
        return (
            f"trained on observation spec version {version}, whose obstacle channel is the true "
            "map; with hidden obstacles it needs version 2 (re-export it with uavfleet export)"
        )
    return None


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
#: :data:`PHASE_VALUES` in the ``uint8`` encoding.
PHASE_FIXED = np.rint(PHASE_VALUES * OBS_FIXED_POINT).astype(np.uint8)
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
    present: npt.NDArray[np.bool_] | None = None,
) -> npt.NDArray[Any]:
    """Observations for every agent, ``float32 [..., N, 7, H, W]`` (or the ``uint8`` fixed-point
    encoding with ``dtype=np.uint8``; ``out``'s dtype wins when it is given).

    Shapes, with ``...`` any batch axes (environments) and N agents:
    ``obstacles [..., H, W]`` (one known map for all) or ``[..., N, H, W]`` (each agent's own
    knowledge, like ``explored``); ``explored [..., N, H, W]`` and ``lfusion [..., N, H, W]``,
    each agent's own view (broadcast a shared map with ``[..., 1, H, W]``);
    ``positions [..., N, 2]`` as (row, col); ``phases [..., N]``; ``base [..., 2]``;
    ``present [..., N]`` (None = all): UAVs its teammates still see (not known to be lost).
    """
    positions = np.asarray(positions)
    batch = positions.shape[:-2]
    n = positions.shape[-2]
    h, w = obstacles.shape[-2:]
    if out is None:
        out = np.empty((*batch, n, NUM_CHANNELS, h, w), dtype=dtype)
    if not out.flags.c_contiguous:
        out[...] = build_observations(
            obstacles, explored, lfusion, positions, phases, base, dtype=out.dtype, present=present
        )
        return out
    e, hw = math.prod(batch), h * w
    explored, lfusion = np.asarray(explored), np.asarray(lfusion)
    m = max(explored.shape[-3], lfusion.shape[-3])
    per_copy = obstacles.ndim == explored.ndim  # [..., M, H, W]: each copy's own knowledge
    mo = obstacles.shape[-3] if per_copy else 1
    fill_observations(
        out.reshape(e, n, NUM_CHANNELS, h, w),
        _fit(obstacles, (*batch, mo, h, w) if per_copy else (*batch, h, w)).reshape(e, mo, hw),
        _fit(explored, (*batch, m, h, w)).reshape(e, m, hw),
        _fit(lfusion, (*batch, m, h, w)).reshape(e, m, hw),
        (positions @ _row_major(w)).reshape(e, n),
        _fit(phases, (*batch, n)).reshape(e, n),
        _fit(np.asarray(base) @ _row_major(w), batch).reshape(e),
        None if present is None else _fit(present, (*batch, n)).reshape(e, n),
    )
    return out


def fill_observations(
    out: npt.NDArray[Any],
    obstacles: npt.NDArray[np.bool_],
    explored: npt.NDArray[np.bool_],
    lfusion: npt.NDArray[np.integer],
    cells: npt.NDArray[np.integer],
    phases: npt.NDArray[np.integer],
    base_cells: npt.NDArray[np.integer],
    present: npt.NDArray[np.bool_] | None = None,
) -> npt.NDArray[Any]:
    """The builder itself, on E environments with flat cells (``row * W + col``), written into
    ``out [E, N, 7, H, W]`` (C-contiguous ``float32``, or ``uint8`` for the fixed-point encoding),
    which it returns. :func:`build_observations` brings any other layout to this one; the
    simulator, whose state is kept this way, calls it directly.

    ``obstacles [E, HW]`` or ``[E, 1 | M, HW]`` (the known obstacles, per map copy);
    ``explored [E, M, HW]`` with M = 1 (one shared map) or M = N (each agent's own copy) and
    ``lfusion`` of that shape or ``[E, 1, HW]``; ``cells [E, N]``; ``phases [E, N]``;
    ``base_cells [E]``; ``present [E, N]`` (None = all): UAVs shown to their teammates.
    """
    e, n, c, h, w = out.shape
    hw = h * w
    kind = out.dtype
    if kind not in OBS_DTYPES:
        raise TypeError(f"observations are float32 or uint8, not {kind}")
    if not out.flags.c_contiguous:
        raise ValueError("fill_observations writes a C-contiguous buffer")
    fixed = kind == np.uint8
    if fixed and n > UINT8_MAX_AGENTS:
        raise ValueError(f"the uint8 encoding holds up to {UINT8_MAX_AGENTS} UAVs, not {n}")
    m = explored.shape[1]
    if m not in (1, n):
        raise ValueError(f"{m} map copies for {n} agents: give one shared map or one per agent")
    one = OBS_FIXED_POINT if fixed else 1
    flat = out.reshape(e, n, c, hw)
    # The map channels are the same for every agent reading one map: fill them once per map
    # copy, then broadcast the whole block over the agents in one copy.
    block = flat if m == n else np.empty((e, m, c, hw), dtype=kind)
    plane = block.transpose(2, 0, 1, 3)  # plane[k]: channel k of every map copy, [E, M, HW]
    # Channels 0-5 as counts first (0/1 maps, visits capped), scaled below: plain assignments,
    # which cast on the way for a fraction of a ufunc call's cost, the cost one env pays.
    obst = obstacles.reshape(e, -1, hw)
    if obst.shape[1] not in (1, m):
        raise ValueError(f"{obst.shape[1]} obstacle maps for {m} map copies")
    plane[0] = obst
    plane[1] = 0
    plane[3] = explored
    plane[4] = frontier_of(explored.reshape(e, m, h, w), obst.reshape(e, -1, h, w)).reshape(
        e, m, hw
    )
    plane[5] = np.minimum(lfusion, _VISIT_CAP)
    plane[6] = 0
    # Teammates: every agent's cell goes into the block's teammates channel; below, each agent
    # takes itself out of it. A count over all E*HW cells is cheapest for a few environments;
    # for many it would zero and convert a large array, so add one agent index at a time there
    # (within one index no two updates hit one cell).
    self_at, state_at, env_cells = _offsets(e, n, c, hw)
    if e * hw <= _COUNT_ALL_MAX:
        shown = (cells + env_cells).ravel() if present is None else (cells + env_cells)[present]
        plane[2] = np.bincount(shown, minlength=e * hw).reshape(e, 1, hw)
    else:
        plane[2] = 0
        rows = np.arange(e)
        for k in range(n):
            if present is None:
                block[rows, :, 2, cells[:, k]] += 1
            else:
                block[rows, :, 2, cells[:, k]] += present[:, k, None].astype(kind)
    if fixed:  # twelfths: counts * 12, capped visits * 12 / 4 (exact in integers)
        block *= OBS_FIXED_POINT
        plane[5] //= _VISIT_CAP
    else:
        plane[5] *= kind.type(1.0 / VISIT_NORM)
    if block is not flat:
        flat[...] = block
    # Each agent's own cells, as flat indices into ``out``: itself, itself out of the
    # teammates, its phase on the base cell. (env, agent) pairs are distinct: no lost updates.
    values = out.reshape(-1)
    at = self_at + cells
    values[at] = one
    at += hw
    values[at if present is None else at[present]] -= one
    phase_values = PHASE_FIXED if fixed else PHASE_VALUES
    values[state_at + base_cells.reshape(e, 1)] = phase_values[phases]
    return out


def decode_fixed(fixed: npt.NDArray[np.uint8]) -> npt.NDArray[np.float32]:
    """The float32 observations of the builder's ``uint8`` encoding (``value * 12``), bit for
    bit what the builder writes in float32."""
    decoded: npt.NDArray[np.float32] = fixed.astype(np.float32)
    decoded /= np.float32(OBS_FIXED_POINT)
    return decoded


@functools.lru_cache(maxsize=64)
def _row_major(w: int) -> npt.NDArray[np.int64]:
    """``(row, col) @ _row_major(w)`` is the flat cell ``row * w + col``."""
    weights = np.array([w, 1], dtype=np.int64)
    weights.setflags(write=False)
    return weights


@functools.lru_cache(maxsize=64)
def _offsets(e: int, n: int, c: int, hw: int) -> tuple[npt.NDArray[np.intp], ...]:
    """Flat indices into ``[E, N, C, HW]``: cell 0 of each (env, agent) observation's self
    channel and of its state channel, ``[E, N]`` each, and each environment's first cell in
    ``[E, HW]``, ``[E, 1]`` (read-only, shared between calls)."""
    first = (np.arange(e * n, dtype=np.intp) * (c * hw)).reshape(e, n)
    offsets = (first + hw, first + 6 * hw, np.arange(0, e * hw, hw, dtype=np.intp).reshape(e, 1))
    for arr in offsets:
        arr.setflags(write=False)
    return offsets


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

    ``obstacles`` are the declared ones (and padding); the map's sensed obstacles are added to
    them. ``positions [N, 2]`` are all known UAV cells; row ``agent`` is this agent's own.
    """
    positions = np.asarray(positions, dtype=np.int64)
    order = np.r_[agent, np.delete(np.arange(len(positions)), agent)]
    phases = np.zeros(len(positions), dtype=np.int64)
    phases[0] = int(phase)
    obs = build_observations(
        fusion.known_obstacles(obstacles),
        fusion.explored[None],
        fusion.lfusion()[None],
        positions[order],
        phases,
        np.asarray(base),
    )
    single: npt.NDArray[np.float32] = obs[0]
    return single
