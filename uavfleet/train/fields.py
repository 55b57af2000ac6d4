"""The field network's distance fields, compiled: what :func:`uavfleet.train.fieldnet.wavefront`
computes, as one breadth-first search per source plane.

The exported module plans in torch (TorchScript has nothing else), where a round of the wavefront
is a dozen tensor calls; training plans hundreds of thousands of observations, and a BFS over a
few hundred cells is microseconds. Both give the same integer distances (``H * W`` where nothing
reaches), so :meth:`FieldNet.plan_flat` and the exported module read the same numbers: a test
holds them equal.
"""

from __future__ import annotations

import numpy as np
import torch
from numba import njit


@njit(cache=True, nogil=True)
def _bfs_planes(sources, free):  # type: ignore[no-untyped-def]
    """``sources bool [B, K, H, W]``, ``free bool [B, H, W]`` -> ``float32 [B, K, H, W]``."""
    b_n, k_n, h, w = sources.shape
    big = np.float32(h * w)
    out = np.full((b_n, k_n, h, w), big, dtype=np.float32)
    queue = np.empty(h * w, dtype=np.int32)
    for b in range(b_n):
        for k in range(k_n):
            d = out[b, k]
            tail = 0
            for r in range(h):
                for c in range(w):
                    if sources[b, k, r, c] and free[b, r, c]:
                        d[r, c] = 0.0
                        queue[tail] = r * w + c
                        tail += 1
            head = 0
            while head < tail:
                cell = queue[head]
                head += 1
                r, c = cell // w, cell % w
                nd = d[r, c] + 1.0
                for dr, dc in ((-1, 0), (1, 0), (0, -1), (0, 1)):
                    rr, cc = r + dr, c + dc
                    if 0 <= rr < h and 0 <= cc < w and free[b, rr, cc] and d[rr, cc] > nd:
                        d[rr, cc] = nd
                        queue[tail] = rr * w + cc
                        tail += 1
    return out


def bfs_fields(sources: torch.Tensor, free: torch.Tensor) -> torch.Tensor:
    """:func:`~uavfleet.train.fieldnet.wavefront`'s contract, ``sources bool [B, K, H, W]`` and
    ``free bool [B, 1, H, W]`` -> ``float32 [B, K, H, W]``, by BFS."""
    planes = _bfs_planes(
        np.ascontiguousarray(sources.numpy()), np.ascontiguousarray(free[:, 0].numpy())
    )
    return torch.from_numpy(planes)
