"""The fast paths the simulator added to uavfleet.core give the same results as plain loops."""

import numpy as np
import pytest

from uavfleet.core.fusion import frontier_of
from uavfleet.core.planning import dilate4, distance_field


def dilate_oracle(mask):
    out = mask.copy()
    *_, h, w = mask.shape
    for r in range(h):
        for c in range(w):
            for dr, dc in ((1, 0), (-1, 0), (0, 1), (0, -1)):
                if 0 <= r + dr < h and 0 <= c + dc < w:
                    out[..., r, c] |= mask[..., r + dr, c + dc]
    return out


@pytest.mark.parametrize(
    "shape",
    [
        (300, 4, 5),
        (64, 1, 9, 8),
        (5000, 1),
        (1, 5000),
        (40, 2, 50),
        (1, 1),
        (2, 2),
        (3, 1, 1),
        (7, 20),
    ],
)
def test_batched_dilation_matches_the_oracle(shape):
    rng = np.random.default_rng(sum(shape))
    mask = rng.random(shape) < 0.2
    np.testing.assert_array_equal(dilate4(mask), dilate_oracle(mask))
    view = np.swapaxes(np.swapaxes(mask, -1, -2).copy(), -1, -2)  # not C-contiguous
    np.testing.assert_array_equal(dilate4(view), dilate_oracle(mask))


def frontier_oracle(explored, obstacles):
    h, w = explored.shape
    out = np.zeros((h, w), bool)
    for r in range(h):
        for c in range(w):
            if not explored[r, c] or obstacles[r, c]:
                continue
            for dr, dc in ((1, 0), (-1, 0), (0, 1), (0, -1)):
                rr, cc = r + dr, c + dc
                if 0 <= rr < h and 0 <= cc < w and not explored[rr, cc] and not obstacles[rr, cc]:
                    out[r, c] = True
    return out


@pytest.mark.parametrize("shape", [(1, 1), (1, 8), (8, 1), (6, 9)])
def test_frontier_matches_its_definition(shape):
    # explored obstacles (observation noise can mark them) are never frontier, nor do they
    # count as an unexplored neighbour; one obstacle map broadcasts over several map copies
    rng = np.random.default_rng(shape[0] * 10 + shape[1])
    obstacles = rng.random((5, 1, *shape)) < 0.3
    explored = rng.random((5, 3, *shape)) < 0.5
    front = frontier_of(explored, obstacles)
    assert front.shape == explored.shape
    for b in range(5):
        for m in range(3):
            want = frontier_oracle(explored[b, m], obstacles[b, 0])
            np.testing.assert_array_equal(front[b, m], want)


def test_batched_distance_field_and_frontier_match_single_maps():
    rng = np.random.default_rng(0)
    obstacles = rng.random((40, 9, 13)) < 0.2
    explored = rng.random((40, 9, 13)) < 0.5
    sources = rng.random((40, 9, 13)) < 0.02
    batch = distance_field(obstacles, sources)
    front = frontier_of(explored, obstacles)
    for i in range(40):
        np.testing.assert_array_equal(batch[i], distance_field(obstacles[i], sources[i]))
        np.testing.assert_array_equal(front[i], frontier_of(explored[i], obstacles[i]))


@pytest.mark.parametrize("shape", [(1, 1), (1, 9), (9, 1), (6, 11), (30, 17)])
def test_single_map_distance_field_matches_the_batched_wavefront(shape):
    rng = np.random.default_rng(shape[0] * 100 + shape[1])
    for trial in range(12):
        obstacles = rng.random(shape) < rng.uniform(0.0, 0.5)
        sources = rng.random(shape) < (0.0 if trial == 0 else rng.uniform(0.01, 0.2))
        single = distance_field(obstacles, sources)  # the 2-D fast path
        batch = distance_field(obstacles[None], sources[None])[0]  # the wavefront
        assert single.dtype == np.int32
        np.testing.assert_array_equal(single, batch)
        assert (single[obstacles] == -1).all()
    assert (distance_field(np.zeros(shape, bool), np.zeros(shape, bool)) == -1).all()
