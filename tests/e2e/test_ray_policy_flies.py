"""A policy trained with ``uavfleet train --engine ray`` flies the demo: what Ray makes is a
policy folder like any other, and ``uavfleet demo`` takes it as it is."""

from __future__ import annotations

import json

import pytest

from tests.e2e.test_fleet import fly_demo
from tests.train.test_train import _cli_args
from uavfleet.cli import main
from uavfleet.onboard.flightlog import read_flight_log

pytestmark = [pytest.mark.e2e, pytest.mark.zenoh, pytest.mark.slow, pytest.mark.ray]


async def test_a_ray_trained_policy_flies_the_demo_to_full_coverage(ray_local, field_5x6, tmp_path):
    run = tmp_path / "run"
    # a few updates on 6x6 maps with 2 UAVs: the policy's grid holds the 5x6 field
    assert main(_cli_args(run, "--total-steps", str(8 * 16 * 2), "--engine", "ray")) == 0
    card = json.loads((run / "policy" / "card.json").read_text())
    assert "--engine ray" in card["command"]

    out = tmp_path / "out"
    summary = await fly_demo(field_5x6, out, uavs=2, policy=str(run / "policy"))
    assert summary["agent_failures"] == {}
    assert summary["coverage"] == 1.0 and summary["returned"] == [0, 1]
    for i in range(2):
        log = read_flight_log(out / "logs" / f"uav_{i}.jsonl")
        (start,) = [r for r in log if r["event"] == "start"]
        assert start["grid"] == [6, 6]  # the Ray policy's grid, not the shipped 20x20 one
