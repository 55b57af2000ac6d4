"""The agent over obstacles it was not given: proximity scans from the mock's sensor become sensed
cells through the simulator's own sensing function, travel over the mesh, and are never entered."""

from __future__ import annotations

import math

import numpy as np
import pytest

from tests.onboard.conftest import write_area
from tests.onboard.test_agent import fly_fleet
from uavfleet.core.sensing import sense
from uavfleet.geo import Area, load_area
from uavfleet.mavlink.telemetry import ProximityScan
from uavfleet.onboard.sensor import hit_cells, sensed_obstacles

pytestmark = pytest.mark.zenoh

GRID = ["......", "......", "......", "......"]
HIDDEN = [(1, 2), (1, 3), (2, 2), (2, 3)]  # a 2x2 block in the middle of the field


def block_polygon(area: Area, r0: int, c0: int, r1: int, c1: int):
    """Cells r0..r1 x c0..c1 as one (lon, lat) ring: what the mock's obstacle file holds."""
    corners = np.array([(r0, c0), (r0, c1 + 1), (r1 + 1, c1 + 1), (r1 + 1, c0), (r0, c0)], float)
    latlon = area.frame.rc_to_latlon(corners)
    return (tuple((float(lon), float(lat)) for lat, lon in latlon),)


def scan_at(area: Area, cell, hidden) -> tuple[ProximityScan, tuple[float, float]]:
    """What the mock's sensor reports over ``cell`` (its own ranging code, no link)."""
    from sim.mock_vehicle.proximity import Surroundings
    from uavfleet.mavlink.local_frame import LocalFrame

    lat, lon = area.cell_to_latlon(cell)
    polygons = [block_polygon(area, r, c, r, c) for r, c in hidden]
    ranges = Surroundings(polygons, LocalFrame(lat, lon), 40.0).ranges_m(0.0, 0.0)
    return ProximityScan(tuple(ranges), 5.0, 0.0, 40.0, 0.0), (lat, lon)


def test_a_scan_senses_what_the_simulator_senses_from_the_truth(tmp_path):
    area = load_area(write_area(tmp_path / "field.json", GRID, (3, 0)))
    truth = np.zeros(area.shape, dtype=bool)
    truth[tuple(np.array(HIDDEN).T)] = True
    for cell in [(0, 2), (1, 1), (3, 4), (0, 0), (2, 4)]:
        scan, where = scan_at(area, cell, HIDDEN)
        in_sim = np.zeros_like(truth)
        sense(in_sim, truth, cell, 1)
        in_flight = np.zeros_like(truth)
        found = sensed_obstacles(in_flight, scan, where, cell, area, 1)
        in_flight[tuple(found.T)] = True
        assert np.array_equal(in_flight, in_sim), cell
    # A hit beyond the sense window is seen by the sensor but not sensed.
    scan, where = scan_at(area, (0, 0), HIDDEN)
    assert (1, 2) in hit_cells(scan, *where, area)
    assert len(sensed_obstacles(np.zeros_like(truth), scan, where, (0, 0), area, 1)) == 0


def test_a_fix_half_a_metre_off_cannot_put_an_obstacle_where_the_map_knows_better(tmp_path):
    # The block's east face is two cells west of (2, 5). Read from a fix 0.6 m east of where the
    # scan was taken, its returns land in the cells in front of the face: (1, 4) and (2, 4).
    area = load_area(write_area(tmp_path / "field.json", GRID, (3, 0)))
    scan, _ = scan_at(area, (2, 5), HIDDEN)
    off = tuple(area.frame.rc_to_latlon(np.array([(2.5, 5.56)]))[0])
    nothing_known = np.zeros(area.shape, dtype=bool)
    assert sensed_obstacles(nothing_known, scan, off, (2, 5), area, 1).tolist() == [[1, 4], [2, 4]]
    # The agent passes as known the cells a return cannot add (declared obstacles and cells
    # flown through): those two, here.
    flown = nothing_known.copy()
    flown[1:3, 4] = True
    assert len(sensed_obstacles(flown, scan, off, (2, 5), area, 1)) == 0


def test_returns_of_a_body_frame_sensor_are_placed_by_the_heading(tmp_path):
    from uavfleet.mavlink.feed import proximity_scan
    from uavfleet.mavlink.link import dialect

    mav = dialect.MAVLink(None)
    distances = [4001] * 72
    distances[18] = 600  # 90 degrees right of the nose: 6 m
    msg = mav.obstacle_distance_encode(0, 0, distances, 5, 10, 4000, 5.0, 0.0, 12)
    scan = proximity_scan(msg, heading_deg=270.0)  # nose west: the return is due north
    assert scan.offset_deg == 270.0 and math.isinf(scan.ranges_m[0])
    area = load_area(write_area(tmp_path / "field.json", GRID, (3, 0)))
    lat, lon = area.cell_to_latlon((2, 1))
    assert hit_cells(scan, lat, lon, area) == [(1, 1)]


async def test_vehicles_find_a_hidden_block_share_it_and_never_enter_it(tmp_path):
    path = write_area(tmp_path / "field.json", GRID, (3, 0))
    area = load_area(path)
    hidden = (block_polygon(area, 1, 2, 2, 3),)
    area, results = await fly_fleet(
        path, tmp_path, 2, mock_options={i: {"obstacles": hidden} for i in range(2)}
    )
    assert all(not isinstance(r, BaseException) for r in results), results
    reachable = {(r, c) for r in range(4) for c in range(6)} - set(HIDDEN)
    visited = {tuple(c) for r in results for c in r.cells}
    assert visited == reachable  # every reachable cell, none of the block
    for r in results:
        assert r.landed_at_base and r.return_reason == "covered"
        assert sorted(map(tuple, r.obstacles_known)) == HIDDEN  # found by one, known to both
    assert sum(r.obstacles_sensed for r in results) == len(HIDDEN)
