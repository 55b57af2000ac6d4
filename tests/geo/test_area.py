"""The Area value: validated on construction, immutable, compared by value, and the coverage
problem it poses (a Scenario with starts at the base)."""

from __future__ import annotations

import copy
import dataclasses
import pickle

import numpy as np
import pytest

from tests.geo.helpers import paddock
from tests.geo.test_origin import GOOD
from uavfleet.core import Scenario, distance_from
from uavfleet.geo import Area, AreaError, area_from_dict, area_to_dict


def test_the_area_is_immutable():
    area = area_from_dict(GOOD)
    with pytest.raises(AttributeError):
        area.rows = 5  # type: ignore[misc]
    with pytest.raises(ValueError, match="read-only"):
        area.obstacles[0, 0] = True


def test_pickled_and_copied_areas_stay_valid_and_read_only():
    area = area_from_dict(GOOD)
    area.cell_to_latlon((0, 0))  # builds the Transformer
    for other in (pickle.loads(pickle.dumps(area)), copy.deepcopy(area)):
        assert area_to_dict(other) == area_to_dict(area)
        assert other == area and hash(other) == hash(area)
        assert not other.obstacles.flags.writeable
        assert other.cell_to_latlon((2, 3)) == area.cell_to_latlon((2, 3))


def test_the_constructor_validates_too():
    with pytest.raises(AreaError, match="obstacles are 3x3, the grid is 3x4"):
        Area(0.0, 0.0, 10.0, 3, 4, 0.0, np.zeros((3, 3), bool), (0, 0))
    with pytest.raises(AreaError, match="name must be a non-empty string"):
        Area(0.0, 0.0, 10.0, 3, 4, 0.0, np.zeros((3, 4), bool), (0, 0), name="")


def test_to_scenario_clusters_the_starts_at_the_base():
    area = paddock()
    scn = area.to_scenario(num_agents=4, max_steps=99, name="sweep")
    assert isinstance(scn, Scenario)
    assert (scn.name, scn.max_steps, scn.base) == ("sweep", 99, (4, 0))
    assert np.array_equal(scn.obstacles, area.obstacles)
    assert scn.starts[0] == area.base_cell and len(set(scn.starts)) == 4
    dist = distance_from(area.obstacles, area.base_cell)
    assert sorted(int(dist[s]) for s in scn.starts) == [0, 1, 1, 2]
    default = area.to_scenario()
    assert default.starts == (area.base_cell,) and default.name == "paddock"
    assert default.max_steps == 2 * area.free_cells + 5 + 7


def test_to_scenario_errors():
    area = paddock()
    with pytest.raises(AreaError, match="only 33 free cells"):
        area.to_scenario(num_agents=34)
    with pytest.raises(AreaError, match="on an obstacle"):
        area.to_scenario(starts=[(1, 3)])
    with pytest.raises(AreaError, match=r"max_steps must be in 1\.\.1000000"):
        area.to_scenario(max_steps=0)


def test_areas_are_values():
    a, b = area_from_dict(GOOD), area_from_dict(GOOD)
    assert a is not b and a == b and hash(a) == hash(b) and len({a, b}) == 1
    assert a != paddock() and a != area_to_dict(a)
    moved = dataclasses.replace(a, base_cell=(0, 0))
    assert moved != a and moved.base_cell == (0, 0) and np.array_equal(moved.obstacles, a.obstacles)
    blocked = np.array(a.obstacles)
    blocked[0, 3] = True
    other = dataclasses.replace(a, obstacles=blocked)
    assert other != a and other.free_cells == a.free_cells - 1
    assert dataclasses.replace(a, name="renamed") != a
    with pytest.raises(AreaError, match="on an obstacle"):
        dataclasses.replace(a, base_cell=(1, 1))  # a changed copy is validated like any other
