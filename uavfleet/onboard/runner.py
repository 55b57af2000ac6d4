"""Put one agent together from command-line-level options and fly it.

Opens the vehicle link (the :class:`uavfleet.mavlink.Vehicle` facade), joins the map mesh
(its own peer session, or through the local map-sharing daemon), loads the area and the policy,
and runs :class:`uavfleet.onboard.agent.Agent` until the vehicle has landed.
"""

from __future__ import annotations

import contextlib
import dataclasses
import logging
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

from uavfleet.onboard.agent import Agent
from uavfleet.onboard.area_grid import AgentGrid, make_grid
from uavfleet.onboard.battery import BatteryConfig, BatteryMonitor
from uavfleet.onboard.decide import Decider, frontier_fallback
from uavfleet.onboard.flightlog import FlightLog
from uavfleet.onboard.policy_source import LoadedPolicy, load_policy
from uavfleet.onboard.settings import AgentConfig, FlightSettings, FlightSummary

if TYPE_CHECKING:  # importing uavfleet.fusion loads zenoh: only fly() needs it
    from uavfleet.fusion.config import MeshConfig
    from uavfleet.geo import Area
    from uavfleet.mavlink.fence import FencePolygon

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class FlyOptions:
    """Everything ``uavfleet fly`` takes."""

    vehicle: str
    """MAVLink endpoint of the vehicle, e.g. ``udpin:127.0.0.1:14550``."""
    vehicle_id: int
    num_agents: int
    area: str
    """Area file (origin JSON, GeoJSON, KML or KMZ)."""
    policy: str
    """Policy folder or ``baseline:NAME``."""
    mesh: MeshConfig
    """How this vehicle joins the map mesh (mission, endpoints, key, lease); :func:`fly` fills in
    its vehicle id, the fleet size and the area's grid shape."""
    cell_size_m: float | None = None
    """Cell size of a drawn area (GeoJSON, KML), over the file's own or the KML default."""
    log_path: str | None = None
    signing_key: bytes | None = None
    source_system: int = 254
    source_component: int = 191
    patience: int = 5
    flight: FlightSettings = field(default_factory=FlightSettings)
    """Altitudes, timeouts, pauses."""
    battery: BatteryConfig = field(default_factory=BatteryConfig)
    """The return-by-battery model (reserve, landing time, priors)."""
    target_resend_s: float = 1.0
    """How often a goto re-sends its position target (a lost one costs this long)."""


def prepare_grid(
    area_path: str, loaded: LoadedPolicy, uavs: int, cell_size_m: float | None = None
) -> tuple[Area, AgentGrid]:
    """Load the area and place it on the policy's grid (refusing an area, or a fleet of
    ``uavs``, that the policy cannot fly)."""
    from uavfleet.geo import load_area

    area = load_area(area_path, cell_size_m=cell_size_m)
    rows, cols = area.obstacles.shape
    loaded.check_fits(rows, cols, uavs)
    grid = make_grid(
        area.obstacles, area.base_cell, loaded.grid_shape, policy_name=f"policy {loaded.name}"
    )
    return area, grid


def area_fence_polygons(area: Area) -> list[FencePolygon]:
    """The area as the autopilot's geofence: the grid as the inclusion polygon, its obstacle
    blocks as exclusions (the geometry the QGroundControl plan export writes too)."""
    from uavfleet.geo.fence import area_fence
    from uavfleet.mavlink.fence import FencePolygon

    fence = area_fence(area)
    return [
        FencePolygon(True, fence.inclusion),
        *(FencePolygon(False, ring) for ring in fence.exclusions),
    ]


async def fly(options: FlyOptions) -> FlightSummary:
    """Fly one vehicle's whole mission; raises a :class:`UavfleetError` with a one-line reason
    for anything foreseeable."""
    from uavfleet.fusion.mesh import Mesh
    from uavfleet.mavlink import Vehicle

    loaded = load_policy(options.policy)
    area, grid = prepare_grid(options.area, loaded, options.num_agents, options.cell_size_m)
    cfg = AgentConfig(options.vehicle_id, options.num_agents, options.vehicle, options.flight)
    mesh_cfg = dataclasses.replace(
        options.mesh,
        vehicle_id=options.vehicle_id,
        num_agents=options.num_agents,
        shape=grid.area_shape,
    )
    decider = Decider(grid, loaded.policy, frontier_fallback(options.patience), options.num_agents)
    battery = BatteryMonitor(options.battery)
    with FlightLog(options.log_path, options.vehicle_id) as flog:
        flog.write(
            "start",
            mission=mesh_cfg.mission,
            area=str(Path(options.area)),
            area_shape=grid.area_shape,
            grid=grid.grid_shape,
            policy=loaded.name,
            policy_kind=loaded.kind,
            fleet=options.num_agents,
            alt_m=cfg.alt_m,
            endpoint=options.vehicle,
        )
        async with contextlib.AsyncExitStack() as stack:
            vehicle = await stack.enter_async_context(
                Vehicle.connect(
                    options.vehicle,
                    source_system=options.source_system,
                    source_component=options.source_component,
                    signing_key=options.signing_key,
                    link_timeout_s=options.flight.link_timeout_s,
                    # The agent asks once: the facade retries until the command deadline.
                    command_attempts=None,
                    command_deadline_s=options.flight.command_timeout_s,
                    resend_target_s=options.target_resend_s,
                )
            )
            mesh = await stack.enter_async_context(Mesh.open(mesh_cfg))
            agent = Agent(
                cfg,
                fence=area_fence_polygons(area),
                area=area,
                decider=decider,
                vehicle=vehicle,
                mesh=mesh,
                flight_log=flog,
                battery=battery,
            )
            return await agent.run()
