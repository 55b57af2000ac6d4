"""The agent's hands on the vehicle: each flight operation asked once, its failure one error.

The Vehicle facade owns retries and "took effect"; here each operation gets its bound (ready,
take-off, hop, landing timeouts) and a failure becomes an :class:`AgentError` that names the
vehicle and keeps the facade's own error as ``cause``. Phases are the agent's business, not this
module's.
"""

from __future__ import annotations

import asyncio
from collections.abc import Awaitable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, TypeVar

from uavfleet.core import UavfleetError
from uavfleet.mavlink.errors import CommandError, FlightInterrupted, MavlinkError
from uavfleet.mavlink.telemetry import LandedState, Telemetry
from uavfleet.onboard.errors import AgentError
from uavfleet.onboard.flightlog import FlightLog
from uavfleet.onboard.protocols import VehicleLike
from uavfleet.onboard.settings import AgentConfig

if TYPE_CHECKING:
    from uavfleet.mavlink.fence import FencePolygon

T = TypeVar("T")


@dataclass(frozen=True, slots=True)
class Hop:
    """How one hop ended: arrived, cut short by the vehicle (``interrupted`` names its mode), or
    neither (the link went silent: the watchdog reports that)."""

    arrived: bool
    interrupted: str | None = None


class Pilot:
    """Flight operations for one vehicle, bounded, with one-line errors."""

    def __init__(self, vehicle: VehicleLike, config: AgentConfig, flight_log: FlightLog) -> None:
        self.vehicle = vehicle
        self.cfg = config
        self.fs = config.flight
        self.flog = flight_log

    def error(self, message: str, cause: UavfleetError | None = None) -> AgentError:
        return AgentError(message, vehicle_id=self.cfg.vehicle_id, cause=cause)

    async def ask(self, what: str, command: Awaitable[T]) -> T:
        """One vehicle command (the facade retries); its failure as an :class:`AgentError`."""
        vid = self.cfg.vehicle_id
        try:
            return await command
        except CommandError as exc:
            raise self.error(f"{what} refused by vehicle {vid}: {exc}", exc) from exc
        except FlightInterrupted as exc:
            raise self.error(f"{what} interrupted on vehicle {vid}: {exc}", exc) from exc
        except MavlinkError as exc:
            raise self.error(f"{what}: no answer from vehicle {vid}: {exc}", exc) from exc

    async def wait_ready(self) -> Telemetry:
        """Heartbeat, 3D fix, home and a first position, within ``ready_timeout_s``."""
        endpoint, timeout_s = self.cfg.endpoint, self.fs.ready_timeout_s
        try:
            async with asyncio.timeout(timeout_s):
                return await self.vehicle.wait_ready()
        except TimeoutError:
            if self.vehicle.telemetry.link_age_s() > timeout_s:
                raise self.error(f"no heartbeat from {endpoint} within {timeout_s:g} s") from None
            raise self.error(
                f"{endpoint} answers but is not ready within {timeout_s:g} s "
                "(no GPS 3D fix or no home position)"
            ) from None

    async def install_fence(self, polygons: Sequence[FencePolygon], alt_max_m: float) -> None:
        """The area as the autopilot's own geofence: uploaded, read back and compared, enabled,
        within ``fence_timeout_s``; logged. A vehicle that cannot hold it does not take off."""
        vid = self.cfg.vehicle_id
        try:
            async with asyncio.timeout(self.fs.fence_timeout_s):
                took_s = await self.ask("geofence", self.vehicle.fence.install(polygons, alt_max_m))
        except TimeoutError:
            raise self.error(
                f"geofence: vehicle {vid} did not take the fence within "
                f"{self.fs.fence_timeout_s:g} s"
            ) from None
        self.flog.write(
            "fence",
            what="installed",
            polygons=len(polygons),
            alt_max_m=alt_max_m,
            took_s=round(took_s, 3),
        )

    async def take_off(self) -> None:
        """GUIDED, arm, climb to this vehicle's layer within ``takeoff_timeout_s``."""
        action, alt_m = self.vehicle.action, self.cfg.alt_m
        await self.ask("set GUIDED mode", action.set_mode("GUIDED"))
        await self.ask("arm", action.arm())
        try:
            async with asyncio.timeout(self.fs.takeoff_timeout_s):
                await self.ask("take-off", action.takeoff(alt_m))
        except TimeoutError:
            raise self.error(
                f"vehicle {self.cfg.vehicle_id} did not reach {alt_m:g} m within "
                f"{self.fs.takeoff_timeout_s:g} s of take-off"
            ) from None

    async def fly_to(self, lat_deg: float, lon_deg: float, cell: list[int]) -> Hop:
        """One hop to a cell centre, within ``goto_timeout_s`` unless the link went silent."""
        fs, tel = self.fs, self.vehicle.telemetry
        try:
            async with asyncio.timeout(fs.goto_timeout_s):
                await self.vehicle.action.goto(
                    lat_deg, lon_deg, self.cfg.alt_m, radius_m=fs.arrival_radius_m
                )
            return Hop(arrived=True)
        except FlightInterrupted as exc:
            return Hop(arrived=False, interrupted=exc.mode)
        except TimeoutError:
            if tel.link_age_s() <= fs.link_timeout_s:
                said = tel.latest.status_text  # e.g. a collision guard refusing the move
                raise self.error(
                    f"vehicle {self.cfg.vehicle_id} did not reach cell {cell} within "
                    f"{fs.goto_timeout_s:g} s" + (f" (its last STATUSTEXT: {said})" if said else "")
                ) from None
        except UavfleetError as exc:
            if tel.link_age_s() <= fs.link_timeout_s:
                raise self.error(f"goto cell {cell} failed: {exc}", exc) from exc
        return Hop(arrived=False)

    async def land(self) -> None:
        """LAND mode (what NAV_LAND does on ArduCopter), then wait until the vehicle is down and
        disarmed (it disarms itself after touch-down; else it is disarmed here)."""
        action, tel = self.vehicle.action, self.vehicle.telemetry

        def down(t: Telemetry) -> bool:
            return not t.armed or (t.landed_state == LandedState.ON_GROUND and t.alt_rel_m < 0.5)

        try:
            async with asyncio.timeout(self.fs.land_timeout_s):
                await self.ask("land", action.set_mode("LAND"))
                await tel.wait_for(down, what="landing", silence_ok=True)
        except TimeoutError:
            raise self.error(
                f"vehicle {self.cfg.vehicle_id} did not land within {self.fs.land_timeout_s:g} s"
            ) from None
        if tel.latest.armed:
            await self.ask("disarm", action.disarm())

    async def wait_autopilot_landing(self) -> Telemetry:
        """The autopilot is bringing the vehicle down: wait (bounded) until it is seen disarmed."""
        tel, fs = self.vehicle.telemetry, self.fs
        try:
            return await tel.wait_for(
                lambda t: not t.armed and tel.link_age_s() < fs.link_timeout_s,
                what="autopilot landing",
                timeout_s=fs.land_timeout_s,
                silence_ok=True,
            )
        except MavlinkError:
            raise self.error(
                f"vehicle {self.cfg.vehicle_id} was not seen landed within "
                f"{fs.land_timeout_s:g} s of the autopilot taking over"
            ) from None

    async def abandon(self) -> None:
        """Hand an airborne vehicle to the autopilot's own return to launch (best effort,
        bounded) rather than leave it hovering in GUIDED."""
        try:
            async with asyncio.timeout(self.fs.command_timeout_s):
                await self.vehicle.action.return_to_launch(wait=False)
            self.flog.write("autopilot", what="rtl-commanded", note="mission abandoned")
        except (TimeoutError, UavfleetError) as exc:
            self.flog.write("autopilot", what="rtl-failed", message=str(exc))
