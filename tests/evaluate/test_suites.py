import numpy as np
import pytest

from uavfleet.core import ScenarioError, distance_from
from uavfleet.evaluate.suites import (
    BUILTIN_SUITES,
    SuiteError,
    builtin_suite,
    matlab_layout,
    resolve_suite,
    rooms_scenario,
)


@pytest.mark.parametrize("name", list(BUILTIN_SUITES))
def test_builtin_suites_are_seeded_and_shaped(name):
    a = builtin_suite(name, 3)
    b = builtin_suite(name, 3)
    assert [s.name for s in a] == [s.name for s in b]
    for x, y in zip(a, b, strict=True):
        np.testing.assert_array_equal(x.obstacles, y.obstacles)
        assert x.starts == y.starts and x.base == y.base
    shape, agents, steps = {
        "paper-20x20": ((20, 20), 3, 500),
        "matlab-12x12": ((12, 12), 3, 500),
        "rooms-32x32": ((32, 32), 5, 1000),
        "large-64x64": ((64, 64), 8, 2000),
        "robust-20x20": ((20, 20), 3, 500),
        "small-8x10": ((8, 10), 3, 300),
    }[name]
    if name == "robust-20x20":  # every obstacle hidden
        assert all(s.hidden_count == int(s.obstacles.sum()) > 0 for s in a)
    assert all(s.shape == shape and s.num_agents == agents and s.max_steps == steps for s in a)
    assert len({s.name for s in a}) == 3


def test_suite_sizes_and_the_matlab_layout():
    assert BUILTIN_SUITES["paper-20x20"][0] == 100
    assert BUILTIN_SUITES["matlab-12x12"][0] == 101
    first = builtin_suite("matlab-12x12", 1)[0]
    assert first.name == matlab_layout().name and first.obstacles.sum() == 14


def test_room_maps_are_connected_rooms_and_corridors():
    for seed in range(5):
        scn = rooms_scenario(np.random.default_rng(seed), 32, 24, 4, max_steps=800)
        assert scn.shape == (32, 24)
        reach = distance_from(scn.obstacles, scn.base) >= 0
        assert reach[~scn.obstacles].all()
        assert 0.1 < scn.obstacles.mean() < 0.4  # walls, not a blank map
        # the corridor row of the base is open from west to east
        assert not scn.obstacles[scn.base.row].any()
    with pytest.raises(SuiteError):
        rooms_scenario(np.random.default_rng(0), 10, 10, 2)


def test_resolve_suite(suite_file):
    label, scns = resolve_suite("paper-20x20", 4)
    assert label == "paper-20x20" and len(scns) == 4
    label, scns = resolve_suite(str(suite_file), 2)
    assert label == "tiny" and [s.name for s in scns] == ["tiny-0", "tiny-1"]
    with pytest.raises(SuiteError, match="neither a built-in suite"):
        resolve_suite("paper-30x30")
    with pytest.raises(SuiteError, match="at least 1"):
        resolve_suite("paper-20x20", 0)
    suite_file.write_text('{"scenarios": [{"name": "x", "grid": ["..", "."]}]}')
    with pytest.raises(ScenarioError):
        resolve_suite(str(suite_file))
