"""numpy ``Generator`` draws that numba does not provide, compiled with numpy's own algorithms, so
a compiled loader draws the same numbers from the same stream as the numpy code it replaces
(tested draw by draw, generator state included: tests/sim/test_compiled_draws.py).

numba runs ``Generator.random``, ``integers`` and ``permutation`` with numpy's algorithms on the
generator's own bit generator; ``choice`` without replacement is ported here from numpy's
``_generator.pyx`` (Floyd's algorithm then a shuffle, or a tail shuffle of a large population).
"""

from __future__ import annotations

import numpy as np
from numba import njit

#: numpy's heuristic: a population above this, sampled for more than 1/50 of it, is tail-shuffled
_FLOYD_MAX_POP = 10000
_TAIL_CUTOFF = 50
_EMPTY = np.uint64(0xFFFFFFFFFFFFFFFF)


@njit(cache=True, nogil=True, inline="always")
def _bounded(g, high):  # type: ignore[no-untyped-def]
    """numpy's ``random_bounded_uint64(0, high)``: uniform on ``0..high`` (no draw when 0)."""
    return np.int64(g.integers(0, high + 1))


@njit(cache=True, nogil=True)
def _gen_mask(value):  # type: ignore[no-untyped-def]
    """The smallest ``2**k - 1`` >= ``value``."""
    mask = np.uint64(value)
    for shift in (1, 2, 4, 8, 16, 32):
        mask |= mask >> np.uint64(shift)
    return mask


@njit(cache=True, nogil=True)
def _shuffle_tail(g, data, first):  # type: ignore[no-untyped-def]
    """numpy's ``_shuffle_int(n, first, data)``: Fisher-Yates from the end down to ``first``."""
    for i in range(data.shape[0] - 1, first - 1, -1):
        j = _bounded(g, i)
        tmp = data[j]
        data[j] = data[i]
        data[i] = tmp


@njit(cache=True, nogil=True)
def choice_without_replacement(g, pop, size):  # type: ignore[no-untyped-def]
    """``g.choice(pop, size, replace=False)`` as ``int64 [size]`` (0 <= size <= pop)."""
    if pop > _FLOYD_MAX_POP and size > pop // _TAIL_CUTOFF:
        idx = np.arange(pop)
        _shuffle_tail(g, idx, max(pop - size, 1))
        return idx[pop - size :].copy()
    out = np.empty(size, dtype=np.int64)
    mask = _gen_mask(np.uint64(1.2 * size))
    table = np.full(np.int64(mask) + 1, _EMPTY, dtype=np.uint64)
    for j in range(pop - size, pop):
        val = np.uint64(_bounded(g, j))
        loc = val & mask
        while table[loc] != _EMPTY and table[loc] != val:
            loc = (loc + np.uint64(1)) & mask
        if table[loc] == _EMPTY:  # val not drawn before
            table[loc] = val
            out[j - pop + size] = np.int64(val)
        else:  # it was: take j instead
            loc = np.uint64(j) & mask
            while table[loc] != _EMPTY:
                loc = (loc + np.uint64(1)) & mask
            table[loc] = np.uint64(j)
            out[j - pop + size] = j
    _shuffle_tail(g, out, 1)
    return out
