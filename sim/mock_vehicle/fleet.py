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
        await stop.wait()
    finally:
        for vehicle in started:
            await vehicle.stop()
