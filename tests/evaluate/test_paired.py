"""The paired per-map makespan ratio: matched on map, seed and conditions, failures at their
step budget."""

from __future__ import annotations

import math

import pytest

from uavfleet.evaluate.paired import paired


def _row(method, index, makespan, *, steps=200, comm="shared", repeat=0):
    return {
        "method": method,
        "scenario_index": index,
        "repeat": repeat,
        "makespan": makespan,
        "steps": steps,
        "comm": comm,
        "comm_loss": 0.0,
        "comm_delay": 0,
        "obs_noise": 0.0,
    }


def test_the_ratio_is_the_geometric_mean_of_the_maps_own_ratios():
    rows = [_row("ref", i, 100) for i in range(4)]
    rows += [_row("a", 0, 50), _row("a", 1, 200), _row("a", 2, 100), _row("a", 3, None)]
    (a,) = paired(rows, "ref")
    # 0.5, 2, 1 and a failure counted as its 200-step budget: 2.
    assert a.ratio == pytest.approx(math.exp((math.log(0.5) + 2 * math.log(2)) / 4))
    assert a.pairs == 4 and a.better == 0.25 and a.worse == 0.5
    assert a.low <= a.ratio <= a.high


def test_pairs_match_on_conditions_and_seed_only():
    rows = [_row("ref", 0, 100), _row("ref", 0, 80, repeat=1)]
    rows += [_row("a", 0, 90, repeat=1), _row("a", 0, 10, comm="per-agent")]
    (a,) = paired(rows, "ref")
    assert a.pairs == 1 and a.ratio == pytest.approx(90 / 80)


def test_a_method_that_always_wins_has_an_interval_below_one():
    rows = [_row("ref", i, 100 + i) for i in range(30)]
    rows += [_row("a", i, 90 + i) for i in range(30)]
    (a,) = paired(rows, "ref")
    assert a.high < 1.0 and a.better == 1.0
    assert paired(rows, "nobody") == []
