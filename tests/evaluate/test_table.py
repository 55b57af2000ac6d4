"""The summary's makespan figures count an episode that was not fully covered as a failure."""

from __future__ import annotations

from typing import Any

from uavfleet.evaluate.table import median_with_failures, summarize


def _row(makespan: int | None, lower_bound: int = 10) -> dict[str, Any]:
    return {
        "method": "m",
        "comm": "shared",
        "comm_loss": 0.0,
        "comm_delay": 0,
        "obs_noise": 0.0,
        "coverage": 1.0 if makespan is not None else 0.9,
        "overlap": 0.1,
        "makespan": makespan,
        "makespan_ratio": None if makespan is None else makespan / lower_bound,
        "all_returned": makespan is not None,
        "illegal_moves": 0,
    }


def test_a_failure_ranks_behind_every_finish() -> None:
    assert median_with_failures([1.0, 2.0, 3.0], 0) == 2.0
    # Dropping the failure would give 2.0; counting it moves the median up to 2.5.
    assert median_with_failures([1.0, 2.0, 3.0], 1) == 2.5
    assert median_with_failures([1.0, 2.0], 2) is None
    assert median_with_failures([], 0) is None


def test_summaries_do_not_improve_by_leaving_maps_uncovered() -> None:
    finished = [_row(12), _row(14), _row(16)]
    (whole,) = summarize(finished)
    (with_misses,) = summarize([*finished, _row(None), _row(None)])
    assert whole.ratio_median == 1.4 and whole.makespan_median == 14
    assert with_misses.ratio_median == 1.6 and with_misses.makespan_median == 16
    assert with_misses.survivor_ratio_median == 1.6
    # Means stay over the finished episodes, and the share says how many those are.
    assert with_misses.makespan_mean == whole.makespan_mean == 14
    assert with_misses.full == 0.6
    (mostly_failed,) = summarize([_row(12), _row(None), _row(None)])
    assert mostly_failed.ratio_median is None and mostly_failed.makespan_median is None
