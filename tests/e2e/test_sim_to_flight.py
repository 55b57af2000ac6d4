"""Sim-to-flight: the same scenario and policy in the simulator and in the flying demo."""

from __future__ import annotations

import numpy as np
import pytest

from tests.e2e.conftest import flight_policy
from tests.e2e.sim_side import simulate
from tests.e2e.test_fleet import fly_demo, hidden_block
from uavfleet.geo import load_area

pytestmark = [pytest.mark.e2e, pytest.mark.zenoh]

#: A 2x2 block of hidden obstacles beside the field's declared no-fly cell (2, 3).
BLOCK = {(1, 1), (1, 2), (2, 1), (2, 2)}


def test_same_scenario_same_policy_covers_fully_in_sim_and_in_flight(clean_flight):
    field, _, flown = clean_flight  # flown with flight_policy()
    policy = flight_policy()
    area = load_area(field)
    scenario = area.to_scenario(num_agents=3)
    in_sim = simulate(scenario, policy)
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


def _hidden_scenario(area, hidden_cells):
    """The area's scenario with ``hidden_cells`` as obstacles no UAV is told of."""
    from uavfleet.core import Scenario

    scn = area.to_scenario(num_agents=3)
    truth = scn.obstacles.copy()
    truth[tuple(np.array(sorted(hidden_cells)).T)] = True
    return Scenario(scn.name, truth, scn.starts, scn.base, scn.max_steps, declared=scn.obstacles)


def test_under_hidden_obstacles_the_agents_sensing_gives_the_simulators_observation(
    field_5x6, tmp_path
):
    """Step by step: what the mock's proximity sensor shows over each UAV's cell, sensed by the
    agent's code, is the obstacle channel of the simulator's observation, and the agent's
    decider then masks the very moves the simulator masks."""
    import sim
    from sim.mock_vehicle.proximity import Surroundings, load_obstacles
    from uavfleet.core import OBS_CHANNELS, Cell, FusionMap, Phase
    from uavfleet.mavlink.local_frame import LocalFrame
    from uavfleet.mavlink.telemetry import ProximityScan
    from uavfleet.onboard.area_grid import make_grid
    from uavfleet.onboard.decide import Decider
    from uavfleet.onboard.policy_source import load_policy
    from uavfleet.onboard.sensor import sensed_obstacles

    area = load_area(field_5x6)
    polygons = load_obstacles(hidden_block(field_5x6, tmp_path / "hidden.geojson", 1, 1, 2, 2))
    scenario = _hidden_scenario(area, BLOCK)
    env = sim.make_env(scenario)
    obs, infos = env.reset(seed=0)
    agents = list(env.possible_agents)
    grid = make_grid(area.obstacles, area.base_cell, None)
    decider = Decider(grid, load_policy("baseline:greedy").policy, None, 3)  # its mask only
    fusion = FusionMap.empty(area.shape, 3)  # the fleet's one shared map, as comm="shared"
    obstacle = OBS_CHANNELS.index("obstacle")
    policy = load_policy("baseline:greedy").policy
    policy.reset(scenario, 0)
    for _ in range(scenario.max_steps):
        if not env.agents:
            break
        cells = [
            tuple(int(x) for x in np.argwhere(obs[a][OBS_CHANNELS.index("self")])[0])
            for a in agents
        ]
        for cell in cells:
            lat, lon = area.cell_to_latlon(cell)
            ranges = Surroundings(polygons, LocalFrame(lat, lon), 40.0).ranges_m(0.0, 0.0)
            scan = ProximityScan(tuple(ranges), 5.0, 0.0, 40.0, 0.0)
            found = sensed_obstacles(fusion.obstacles, scan, (lat, lon), cell, area, 1)
            fusion.obstacles[tuple(found.T)] = True
        for i, a in enumerate(agents):
            assert np.array_equal(obs[a][obstacle] > 0, decider.known_obstacles | fusion.obstacles)
            if infos[a]["phase"] != Phase.EXPLORING:
                continue  # home or landed: the simulator masks all but its way home
            decider.decide(fusion, cells[i])  # reads the map: the mask below uses it
            mates = frozenset(Cell(*c) for j, c in enumerate(cells) if j != i)
            mask = decider.mask(cells[i], mates)
            assert (mask > 0).tolist() == (infos[a]["action_mask"] > 0).tolist(), (a, cells[i])
        stacked = np.stack([obs[a] for a in agents])
        actions = policy.act(stacked, np.stack([infos[a]["action_mask"] for a in agents]))
        obs, _, _, _, infos = env.step({a: int(actions[i]) for i, a in enumerate(agents)})
    assert env.last_metrics is not None and env.last_metrics["coverage"] == 1.0
    assert fusion.obstacles.sum() == len(BLOCK)


async def test_under_hidden_obstacles_sim_and_flight_both_cover_every_reachable_cell(
    field_5x6, tmp_path
):
    policy = flight_policy()
    area = load_area(field_5x6)
    in_sim = simulate(_hidden_scenario(area, BLOCK), policy)
    hidden = hidden_block(field_5x6, tmp_path / "hidden.geojson", 1, 1, 2, 2)
    flown = await fly_demo(field_5x6, tmp_path / "out", hidden=hidden, policy=policy)
    reachable = area.free_cells - len(BLOCK)
    assert in_sim["coverage"] == 1.0 and flown["coverage"] == 1.0
    assert sum(in_sim["cells_per_agent"]) == sum(flown["cells_per_vehicle"]) == reachable
    assert {tuple(c) for c in flown["obstacles_discovered"]} == BLOCK
