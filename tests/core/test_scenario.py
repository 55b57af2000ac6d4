import json

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from uavfleet.core import (
    Scenario,
    ScenarioError,
    distance_from,
    generate_scenario,
    load_scenario,
    load_suite,
    parse_spec,
    save_suite,
    scenario_from_dict,
)

GOOD = {
    "name": "t",
    "grid": ["..#..", "....."],
    "starts": [[0, 0], [1, 4]],
    "base": [1, 0],
    "max_steps": 50,
}


def test_round_trip_through_a_file(tmp_path):
    scn = scenario_from_dict(GOOD)
    assert scn.shape == (2, 5)  # non-square on purpose: catches row/col mix-ups
    assert scn.obstacles[0, 2] and not scn.obstacles[1, 2]
    path = tmp_path / "suite.json"
    save_suite(path, [scn, scn])
    again = load_suite(path)
    assert len(again) == 2 and again[0].to_dict() == scn.to_dict()
    single = tmp_path / "one.json"
    single.write_text(json.dumps(GOOD))
    assert load_scenario(single).to_dict() == GOOD


def test_lower_bound_counts_start_cells():
    scn = scenario_from_dict(GOOD)
    assert scn.free_cells == 9
    assert scn.lower_bound == 4  # ceil((9 - 2) / 2)


@pytest.mark.parametrize(
    ("patch", "message"),
    [
        ({"grid": ["..#..", "...."]}, "ragged grid, row 1"),
        ({"grid": ["..x..", "....."]}, "unknown character"),
        ({"starts": [[0, 2], [1, 4]]}, "start 0 [0, 2] is on an obstacle"),
        ({"starts": [[0, 0], [2, 0]]}, "start 1 [2, 0] is off the 2x5 grid"),
        ({"starts": [[0, 0], [0, 0]]}, "two agents start on cell [0, 0]"),
        ({"base": [0, 2]}, "base [0, 2] is on an obstacle"),
        ({"grid": ["..#..", "..#.."], "starts": [[0, 0], [1, 1]]}, "cannot be reached"),
        ({"max_steps": "many"}, "max_steps must be an integer"),
        ({"starts": [[0, 0.5]]}, "start 0 must be [row, col] integers"),
        ({"colour": "red"}, "unknown keys ['colour']"),
    ],
)
def test_bad_scenarios_name_the_problem(patch, message):
    with pytest.raises(ScenarioError, match=message.replace("[", r"\[").replace("]", r"\]")):
        scenario_from_dict({**GOOD, **patch})


def test_bad_files_give_clear_errors(tmp_path):
    with pytest.raises(ScenarioError, match="cannot read"):
        load_scenario(tmp_path / "missing.json")
    bad = tmp_path / "bad.json"
    bad.write_text("{not json")
    with pytest.raises(ScenarioError, match="not valid JSON"):
        load_suite(bad)
    bad.write_text('{"scenarios": []}')
    with pytest.raises(ScenarioError, match="non-empty list"):
        load_suite(bad)


@pytest.mark.parametrize("starts", ["random", "base"])
def test_generation_is_seeded_and_connected(starts):
    a = generate_scenario(np.random.default_rng(7), 9, 14, 0.3, 4, starts=starts)
    b = generate_scenario(np.random.default_rng(7), 9, 14, 0.3, 4, starts=starts)
    assert a.to_dict() == b.to_dict()
    dist = distance_from(a.obstacles, a.base)
    assert ((dist >= 0) == ~a.obstacles).all()
    assert len(set(a.starts)) == 4
    if starts == "base":
        assert a.starts[0] == a.base
        assert max(dist[s] for s in a.starts) <= 3


@settings(max_examples=150, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    rows=st.integers(1, 24),
    cols=st.integers(1, 24),
    density=st.floats(0.0, 0.6),
    agents=st.integers(1, 5),
    starts=st.sampled_from(["random", "base"]),
)
def test_generated_and_padded_scenarios_pass_the_full_validation(
    seed, rows, cols, density, agents, starts
):
    # The generator and padding skip validate() for speed; they must never need it.
    try:
        scn = generate_scenario(
            np.random.default_rng(seed), rows, cols, density, agents, starts=starts
        )
    except ScenarioError:
        return  # too small or too dense for the agents: refused, never invalid
    for candidate in (scn, scn.padded(rows + 3, cols + 1)):
        rebuilt = Scenario(
            candidate.name,
            candidate.obstacles,
            candidate.starts,
            candidate.base,
            candidate.max_steps,
        )
        assert rebuilt.to_dict() == candidate.to_dict()
        assert not candidate.obstacles.flags.writeable


def test_padding_keeps_the_origin_and_blocks_the_rest():
    scn = scenario_from_dict(GOOD).padded(4, 6)
    assert scn.shape == (4, 6)
    assert scn.obstacles[2:, :].all() and scn.obstacles[:, 5:].all()
    assert scn.free_cells == 9 and scn.starts[1] == (1, 4)
    with pytest.raises(ScenarioError, match="does not fit"):
        scenario_from_dict(GOOD).padded(1, 6)


def test_spec_strings():
    spec = parse_spec("random:12x16:0.1:3:starts=base:steps=300:pad=20x20")
    assert (spec.rows, spec.cols, spec.num_agents, spec.max_steps) == (12, 16, 3, 300)
    scn = spec.sample(np.random.default_rng(0))
    assert scn.shape == (20, 20) and scn.max_steps == 300
    for bad in [
        "random:20:0.1:3",
        "grid:20x20:0.1:3",
        "random:20x20:0.1:3:pad=10x10",
        "random:20x20:0.1:3:colour=red",
    ]:
        with pytest.raises(ScenarioError):
            parse_spec(bad)


def test_scenario_is_immutable():
    scn = Scenario("x", np.zeros((2, 3), bool), ((0, 0),), (0, 0), 10)
    with pytest.raises(ValueError):
        scn.obstacles[0, 0] = True
