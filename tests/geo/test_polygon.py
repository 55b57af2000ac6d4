"""Point-in-polygon on planar coordinates, and property checks of the cell <-> WGS84 mapping."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from tests.geo.helpers import GEOD
from uavfleet.geo import Area, points_in_any, points_in_polygon


def closed(points):
    return np.array([*points, points[0]], dtype=np.float64)


# A concave "U": the notch between x = 2 and x = 4 above y = 2 is outside.
U_SHAPE = closed([(0, 0), (6, 0), (6, 6), (4, 6), (4, 2), (2, 2), (2, 6), (0, 6)])


def test_a_concave_polygon():
    inside = [(1, 1), (1, 5), (5, 5), (3, 1), (5.9, 0.1)]
    outside = [(3, 3), (3, 5.9), (-1, 1), (7, 1), (3, 7), (1, -0.5)]
    got = points_in_polygon(np.array(inside + outside), [U_SHAPE])
    assert got.tolist() == [True] * len(inside) + [False] * len(outside)


def test_holes_and_orientation_do_not_matter():
    outer = closed([(0, 0), (10, 0), (10, 10), (0, 10)])
    hole = closed([(3, 3), (3, 7), (7, 7), (7, 3)])
    points = np.array([(1, 1), (5, 5), (8, 8), (11, 5)])
    assert points_in_polygon(points, [outer, hole]).tolist() == [True, False, True, False]
    assert points_in_polygon(points, [outer[::-1], hole[::-1]]).tolist() == [
        True,
        False,
        True,
        False,
    ]
    assert points_in_any(
        points, [[hole], [closed([(10.5, 4), (12, 4), (12, 6), (10.5, 6)])]]
    ).tolist() == [
        False,
        True,
        False,
        True,
    ]


def test_agrees_with_half_planes_on_many_points_and_edges():
    # A convex 300-gon (more edges than one numpy pass takes) against the analytic answer.
    angles = np.linspace(0, 2 * np.pi, 300, endpoint=False)
    ring = closed(list(zip(3 * np.cos(angles), 2 * np.sin(angles), strict=True)))
    rng = np.random.default_rng(1)
    points = rng.uniform(-4, 4, size=(20_000, 2))
    a, b = ring[:-1], ring[1:]
    cross = (b[:, 0] - a[:, 0]) * (points[:, None, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (
        points[:, None, 0] - a[:, 0]
    )
    want = (cross > 0).all(axis=1)
    margin = np.abs(cross).min(axis=1) > 1e-9  # skip points on an edge
    got = points_in_polygon(points, [ring])
    assert np.array_equal(got[margin], want[margin]) and want.sum() > 1000


lat_st = st.floats(-80, 80)
lon_st = st.floats(-180, 180)
heading_st = st.floats(0, 360, exclude_max=True)
size_st = st.floats(0.5, 120)


@settings(max_examples=150, deadline=None)
@given(lat_st, lon_st, heading_st, size_st, st.integers(1, 40), st.integers(1, 40), st.data())
def test_any_cell_round_trips_and_keeps_its_distances(lat, lon, heading, size, rows, cols, data):
    area = Area(lat, lon, size, rows, cols, heading, np.zeros((rows, cols), bool), (0, 0))
    a = (data.draw(st.integers(0, rows - 1)), data.draw(st.integers(0, cols - 1)))
    b = (data.draw(st.integers(0, rows - 1)), data.draw(st.integers(0, cols - 1)))
    la, lb = area.cell_to_latlon(a), area.cell_to_latlon(b)
    assert -180 <= la[1] < 180 and -90 < la[0] < 90
    assert area.latlon_to_cell(*la) == a and area.latlon_to_cell(*lb) == b
    _, _, dist = GEOD.inv(la[1], la[0], lb[1], lb[0])
    assert dist == pytest.approx(area.distance_m(a, b), abs=0.01)
