"""Several mock vehicles in one event loop (what ``uavfleet mock-vehicle --count K`` runs)."""

from __future__ import annotations

import asyncio
from collections.abc import Callable

from sim.mock_vehicle.config import MockVehicleConfig
from sim.mock_vehicle.vehicle import MockVehicle


async def run_fleet(
    configs: list[MockVehicleConfig],
    stop: asyncio.Event,
    on_started: Callable[[MockVehicle], None] | None = None,
) -> None:
    """Run several mock vehicles in this event loop until ``stop`` is set; ``on_started`` is told
    of each vehicle once it is up (the CLI prints its address)."""
    vehicles = [MockVehicle(cfg) for cfg in configs]
    started: list[MockVehicle] = []
    try:
        for vehicle in vehicles:
            await vehicle.start()
            started.append(vehicle)
            if on_started is not None:
                on_started(vehicle)
        # Until stopped, or until a vehicle's loop dies (a bug): then the whole fleet stops
        # and the error is raised, rather than a silent vehicle in a process that looks fine.
        stopping = asyncio.ensure_future(stop.wait())
        loops = [v.loop_task for v in started if v.loop_task is not None]
        try:
            await asyncio.wait([stopping, *loops], return_when=asyncio.FIRST_COMPLETED)
        finally:
            stopping.cancel()
    finally:
        for vehicle in started:
            await vehicle.stop()
    for vehicle in started:
        vehicle.raise_failure()
