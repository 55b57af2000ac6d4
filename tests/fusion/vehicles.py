"""A mesh vehicle in the test's own process and event loop, for the tests of commands that
call vehicles home (``mesh return``, the ground station)."""

from __future__ import annotations

import asyncio
from collections.abc import Sequence

from tests.fusion.procs import endpoint
from uavfleet.core import Cell
from uavfleet.fusion.codec import VehicleState
from uavfleet.fusion.config import MeshConfig
from uavfleet.fusion.mesh import Mesh


async def reporting_vehicle(
    port: int,
    vid: int,
    key: bytes,
    *,
    obeys: bool = True,
    mission: str = "cli",
    num_agents: int = 3,
    shape: tuple[int, int] = (4, 5),
    cells: Sequence[tuple[int, int]] = (),
) -> tuple[Mesh, asyncio.Task[None]]:
    """A vehicle that, like the onboard agent, reports its state every 0.1 s with a returning
    phase once it is told to return (``obeys=False``: one that never does). It walks through
    ``cells`` (recording each visit), one per report, then stays on the last; without cells it
    sits on ``(0, vid)``."""
    config = MeshConfig(
        mission=mission, vehicle_id=vid, num_agents=num_agents, shape=shape, mode="client",
        connect=(endpoint(port),), key=key, lease_s=2.0,
    )  # fmt: skip
    mesh = await Mesh.open(config)
    path = list(cells) or [(0, vid)]

    async def report() -> None:
        step = 0
        while True:
            cell = path[min(step, len(path) - 1)]
            if step < len(cells):
                mesh.record_visit(cell)
            step += 1
            phase = 1 if obeys and mesh.return_requested else 0
            state = VehicleState(vid, Cell(*cell), phase=phase, battery_pct=90.0, mode="GUIDED")
            mesh.publish_state(state)
            await asyncio.sleep(0.1)

    return mesh, asyncio.get_running_loop().create_task(report())
