"""Sim-to-flight: the same scenario and policy in the simulator and in the flying demo."""

from __future__ import annotations

import asyncio

import pytest

from tests.e2e.conftest import flight_policy
from tests.e2e.sim_side import simulate
from uavfleet.demo.fleet import DemoConfig, run_demo
from uavfleet.geo import load_area

pytestmark = [pytest.mark.e2e, pytest.mark.zenoh]


async def test_same_scenario_same_policy_covers_fully_in_sim_and_in_flight(field_5x6, tmp_path):
    policy = flight_policy()
    area = load_area(field_5x6)
    scenario = area.to_scenario(num_agents=3)
    in_sim = simulate(scenario, policy)
    cfg = DemoConfig(
        uavs=3,
        area=field_5x6,
        policy=policy,
        time_scale=10.0,
        out=tmp_path / "out",
        timeout_s=90.0,
        progress=False,
    )
    async with asyncio.timeout(150):
        flown = await asyncio.to_thread(run_demo, cfg)
    # Same start cells on both sides (the area's own clustering at the base).
    assert flown["starts"] == [list(s) for s in scenario.starts]
    assert in_sim["coverage"] == 1.0 and flown["coverage"] == 1.0
    sim_cells, flight_cells = in_sim["cells_per_agent"], flown["cells_per_vehicle"]
    assert sum(sim_cells) == sum(flight_cells) == area.free_cells
    print(f"\nsim-to-flight on {area.name} with {policy}:")
    print(f"{'vehicle':>8} {'sim cells':>10} {'flight cells':>13}")
    for i, (a, b) in enumerate(zip(sim_cells, flight_cells, strict=True)):
        print(f"{i:>8} {a:>10} {b:>13}")
    print(
        f"makespan {in_sim['makespan']} steps in the simulator; "
        f"coverage after {flown['coverage_time_s']} vehicle-s in flight"
    )
