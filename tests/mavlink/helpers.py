"""Shared test helpers: a mock vehicle paired with a Vehicle facade over real loopback UDP."""

from __future__ import annotations

import contextlib
from collections.abc import AsyncIterator
from typing import Any

from sim.mock_vehicle import MockVehicle, MockVehicleConfig
from uavfleet.mavlink import LocalFrame, Vehicle
from uavfleet.mavlink.link import MavlinkLink

#: Fast enough for the suite, slow enough that 2 busy cores keep up with the streams.
FAST = 10.0


@contextlib.asynccontextmanager
async def vehicle_and_mock(
    *,
    vehicle_options: dict[str, Any] | None = None,
    signing_key: bytes | None = None,
    **config: Any,
) -> AsyncIterator[tuple[Vehicle, MockVehicle]]:
    """A Vehicle listening on udpin:127.0.0.1:0 and a mock sending to it (time-scaled)."""
    config.setdefault("time_scale", FAST)
    opts = {"command_timeout_s": 0.5, "link_timeout_s": 3.0, **(vehicle_options or {})}
    async with Vehicle.connect("udpin:127.0.0.1:0", signing_key=signing_key, **opts) as vehicle:
        port = vehicle.link.local_address[1]
        mock = MockVehicle(MockVehicleConfig(out=f"udpout:127.0.0.1:{port}", **config))
        async with mock:
            yield vehicle, mock


@contextlib.asynccontextmanager
async def gcs_and_mock(**config: Any) -> AsyncIterator[tuple[MavlinkLink, MockVehicle]]:
    """A raw MAVLink link (sysid 255, component 190, like a ground station) and a mock."""
    config.setdefault("time_scale", FAST)
    async with await MavlinkLink.open(
        "udpin:127.0.0.1:0", source_system=255, source_component=190
    ) as link:
        port = link.local_address[1]
        async with MockVehicle(MockVehicleConfig(out=f"udpout:127.0.0.1:{port}", **config)) as mock:
            yield link, mock


async def fly_up(vehicle: Vehicle, alt_m: float = 5.0) -> None:
    await vehicle.wait_ready()
    await vehicle.action.set_mode("GUIDED")
    await vehicle.action.arm()
    await vehicle.action.takeoff(alt_m)


def offset(vehicle: Vehicle, east_m: float, north_m: float) -> tuple[float, float]:
    """(lat, lon) of a point east/north of the vehicle's home."""
    home = vehicle.telemetry.latest.home
    assert home is not None
    return LocalFrame(home.lat_deg, home.lon_deg).to_latlon(east_m, north_m)


def heartbeat(link: MavlinkLink, kind: int = 2) -> Any:
    return link.mav.heartbeat_encode(kind, 3, 0, 0, 0)


def is_type(name: str) -> Any:
    return lambda m: m.get_type() == name


async def udp_pair() -> tuple[MavlinkLink, MavlinkLink]:
    """A udpin link and a udpout link sending to it."""
    a = await MavlinkLink.open("udpin:127.0.0.1:0", source_system=1, source_component=1)
    b = await MavlinkLink.open(
        f"udpout:127.0.0.1:{a.local_address[1]}", source_system=255, source_component=190
    )
    return a, b
