"""Sensing, the fusion map's obstacle layer and the loss model of uavfleet.core."""

import math

import numpy as np
import pytest

from uavfleet.core import FusionMap
from uavfleet.core.faults import FaultError, draw_losses, loss_window, survivor_lower_bound
from uavfleet.core.fusion import FusionMapError
from uavfleet.core.scenario import ScenarioError, generate_scenario, lower_bound, parse_spec
from uavfleet.core.sensing import (
    SensingError,
    cells_left,
    check_radius,
    sense,
    sense_cells,
)


def test_sensing_is_a_chebyshev_square_clipped_at_the_edge():
    truth = np.ones((5, 6), dtype=bool)
    known = np.zeros_like(truth)
    found = sense(known, truth, (2, 3), 1)
    assert known.sum() == 9 and known[1:4, 2:5].all()
    assert found.tolist() == [[r, c] for r in (1, 2, 3) for c in (2, 3, 4)]
    assert sense(known, truth, (2, 3), 1).shape == (0, 2)  # nothing new the second time
    corner = np.zeros_like(truth)
    sense(corner, truth, (0, 0), 2)
    assert corner.sum() == 9 and corner[:3, :3].all()


def test_sensing_reports_only_obstacles_and_keeps_what_was_known():
    truth = np.zeros((4, 4), dtype=bool)
    truth[0, 1] = truth[3, 3] = True
    known = np.zeros_like(truth)
    known[3, 0] = True  # learnt earlier, elsewhere
    assert sense(known, truth, (1, 1), 1).tolist() == [[0, 1]]
    assert known.sum() == 2 and known[3, 0]


def test_sensed_cells_give_what_sensing_the_map_of_those_cells_gives():
    # The flight side's seam: a reading's hit cells, some beyond the radius or off the grid.
    truth = np.zeros((5, 5), dtype=bool)
    truth[1, 2] = truth[3, 3] = True
    hits = [[1, 2], [3, 3], [4, 0], [-1, 2], [2, 9]]
    from_map, from_hits = np.zeros_like(truth), np.zeros_like(truth)
    sense(from_map, truth, (2, 2), 1)
    found = sense_cells(from_hits, hits, (2, 2), 1)
    assert found.tolist() == [[1, 2], [3, 3]]  # [4, 0] lies two cells away
    assert np.array_equal(from_map, from_hits)
    assert sense_cells(from_hits, np.zeros((0, 2)), (2, 2), 1).shape == (0, 2)


@pytest.mark.parametrize("radius", [0, -1, 1.5, True, 257, 10**20])
def test_a_radius_outside_one_to_the_largest_grid_is_refused(radius):
    # 10**20 reached the compiled kernels and failed there, as a numba typing error
    with pytest.raises(SensingError, match=r"in 1\.\.256"):
        check_radius(radius)
    assert check_radius(256) == 256


def test_the_obstacle_layer_merges_by_or_and_survives_the_codec():
    a, b = FusionMap.empty((3, 4), 2), FusionMap.empty((3, 4), 2)
    a.sense(np.eye(3, 4, dtype=bool), (0, 0), 1)
    b.obstacles[2, 3] = True
    merged = a.copy()
    merged.merge(b)
    assert merged.obstacles.tolist() == (a.obstacles | b.obstacles).tolist()
    again = merged.copy()
    again.merge(a)
    assert again.same_as(merged)  # idempotent
    assert FusionMap.decode(merged.encode()).same_as(merged)
    assert not FusionMap.decode(merged.encode()).same_as(a)


def test_a_version_1_map_decodes_with_nothing_sensed():
    m = FusionMap.empty((3, 3), 2)
    m.visit(1, (2, 2))
    data = bytearray(m.encode())
    data[3] = 1  # version byte
    n_bits = (9 + 7) // 8
    del data[9 + n_bits : 9 + 2 * n_bits]  # drop the obstacle bits (after a 9-byte header)
    old = FusionMap.decode(bytes(data))
    assert old.same_as(m) and not old.obstacles.any()
    with pytest.raises(FusionMapError):
        FusionMap(m.explored, m.visits, np.zeros((2, 2), dtype=bool))


def test_cells_left_drops_cells_walled_in_by_known_obstacles():
    known = np.zeros((3, 5), dtype=bool)
    explored = np.zeros_like(known)
    explored[0, 0] = True
    assert cells_left(explored, known, (0, 0)) == 14
    known[:, 2] = True  # a known wall cuts the east side off
    assert cells_left(explored, known, (0, 0)) == 5


def test_losses_fall_in_the_window_on_distinct_uavs():
    rng = np.random.default_rng(0)
    lo, hi = loss_window(40)
    assert (lo, hi) == (4, 24)
    for _ in range(50):
        steps = draw_losses(rng, 4, 2, 40)
        lost = steps[steps >= 0]
        assert len(lost) == 2 and ((lo <= lost) & (lost <= hi)).all()
    with pytest.raises(FaultError, match="at least one"):
        draw_losses(rng, 3, 3, 40)


@pytest.mark.parametrize("free, steps", [(100, [-1, -1, -1]), (100, [-1, 10, -1]), (57, [3, -1])])
def test_the_survivor_bound_is_the_least_makespan_that_covers_the_map(free, steps):
    bound = survivor_lower_bound(free, steps)

    def covered(t):
        return sum(t if s < 0 else min(t, s) for s in steps)

    assert covered(bound) >= free - len(steps) > covered(bound - 1)
    if all(s < 0 for s in steps):
        assert bound == lower_bound(free, len(steps)) == math.ceil((free - 3) / 3)


def test_hiding_keeps_the_truth_and_pads_declared():
    scn = generate_scenario(np.random.default_rng(1), 6, 6, 0.3, 2).padded(8, 9)
    hidden = scn.with_hidden(1.0, np.random.default_rng(2))
    assert np.array_equal(hidden.obstacles, scn.obstacles)
    assert not hidden.declared_obstacles[:6, :6].any()
    assert hidden.declared_obstacles[6:, :].all() and hidden.declared_obstacles[:, 6:].all()
    half = scn.with_hidden(0.5, np.random.default_rng(2))
    inside = int(scn.obstacles[:6, :6].sum())
    assert half.hidden_count == round(0.5 * inside)
    with pytest.raises(ScenarioError):
        scn.with_hidden(1.5, np.random.default_rng(0))


def test_hidden_obstacles_round_trip_through_the_scenario_file():
    from uavfleet.core import scenario_from_dict

    data = {"grid": ["..?#", "...."], "starts": [[0, 0]], "base": [0, 0], "max_steps": 9}
    scn = scenario_from_dict(data)
    assert scn.hidden_count == 1 and scn.obstacles[0, 2] and not scn.declared_obstacles[0, 2]
    assert scn.to_dict()["grid"] == data["grid"]


def test_spec_strings_carry_the_terrain_and_loss_options():
    spec = parse_spec("random:20x20:0.1:3:hidden=1:sense=2:lose=1")
    assert dict(spec.env_options) == {"hidden_obstacles": 1.0, "sense_radius": 2, "lose_uavs": 1}
    with pytest.raises(ScenarioError, match="lose must be a int"):
        parse_spec("random:20x20:0.1:3:lose=x")
