"""Lost vehicles: when UAVs fail in a simulated mission, and what that costs at best.

``lose_uavs = K`` loses K distinct UAVs, each at a step drawn uniformly from the **loss window**
``[ceil(0.1 * LB), floor(0.6 * LB)]`` (LB the map's makespan lower bound; at least step 1), so a
loss happens while there is still area to cover. A lost UAV stops where it is and publishes
nothing more; its teammates learn of the loss only when its liveliness lapses, ``lease`` steps
later, as they would in flight.
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

from uavfleet.core.errors import UavfleetError

LOSS_WINDOW = (0.1, 0.6)
#: Steps between a loss and its teammates learning of it (the liveliness lease).
DEFAULT_LEASE = 3


class FaultError(UavfleetError, ValueError):
    """A loss setting that cannot be used."""


def loss_window(lower_bound: int) -> tuple[int, int]:
    """First and last step (inclusive) at which a UAV may be lost."""
    lo = max(1, math.ceil(LOSS_WINDOW[0] * lower_bound))
    return lo, max(lo, math.floor(LOSS_WINDOW[1] * lower_bound))


def check_losses(num_agents: int, lose: int) -> None:
    """Raise :class:`FaultError` unless losing ``lose`` of ``num_agents`` UAVs leaves one."""
    if not 0 <= lose < num_agents:
        raise FaultError(
            f"lose_uavs must leave at least one of the {num_agents} UAVs flying, got {lose}"
        )


def draw_losses(
    rng: np.random.Generator, num_agents: int, lose: int, lower_bound: int
) -> npt.NDArray[np.int64]:
    """``int64 [N]``: the step at which each UAV is lost, -1 for the ones that survive."""
    check_losses(num_agents, lose)
    steps = np.full(num_agents, -1, dtype=np.int64)
    if lose:
        lo, hi = loss_window(lower_bound)
        who = rng.permutation(num_agents)[:lose]
        steps[who] = rng.integers(lo, hi + 1, size=lose)
    return steps


def survivor_lower_bound(free_cells: int, loss_steps: npt.ArrayLike) -> int:
    """The smallest makespan T with ``(N - K) * T + sum(min(T, t_k)) >= F - N``: each UAV adds at
    most one new cell a step, a lost one only before its loss step ``t_k``, and the N start cells
    are covered at step 0. Equal to the usual ``ceil((F - N) / N)`` when nobody is lost."""
    steps = [int(t) for t in np.asarray(loss_steps).reshape(-1)]
    n = len(steps)
    need = free_cells - n
    if need <= 0:
        return 0
    lost = [t for t in steps if t >= 0]
    survivors = n - len(lost)
    if not lost:
        return -(-need // n)  # ceil((F - N) / N), the usual bound
    # Covered by T: survivors * T + sum over lost of min(T, t_k), increasing in T: bisect.
    lo, hi = 0, need  # T = need always suffices with one survivor
    while lo < hi:
        t = (lo + hi) // 2
        if survivors * t + sum(min(t, k) for k in lost) >= need:
            hi = t
        else:
            lo = t + 1
    return lo
