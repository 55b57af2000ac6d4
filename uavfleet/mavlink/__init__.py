"""MAVLink for the onboard agent: endpoint strings, the asyncio link, the ``Vehicle`` facade
(its plugins: ``vehicle.telemetry``, ``vehicle.action``; one command policy).

Importing this package imports pymavlink (through :mod:`uavfleet.mavlink.codec`, which sets
``MAVLINK20=1`` first); the endpoint, errors, modes and telemetry modules do not.
"""

from uavfleet.mavlink.commands import CommandResult, Outcome, RetryPolicy
from uavfleet.mavlink.endpoint import Endpoint
from uavfleet.mavlink.errors import (
    CommandError,
    CommandTimeout,
    ConnectionTimeout,
    EndpointError,
    FlightInterrupted,
    MavlinkError,
)
from uavfleet.mavlink.link import MavlinkLink, signing_key_from_text
from uavfleet.mavlink.local_frame import LocalFrame, ground_distance_m
from uavfleet.mavlink.stream import Stream
from uavfleet.mavlink.telemetry import (
    Battery,
    GpsFix,
    Home,
    LandedState,
    Position,
    ProximityScan,
    Telemetry,
)
from uavfleet.mavlink.vehicle import Vehicle

__all__ = [
    "Battery",
    "CommandError",
    "CommandResult",
    "CommandTimeout",
    "ConnectionTimeout",
    "Endpoint",
    "EndpointError",
    "FlightInterrupted",
    "GpsFix",
    "Home",
    "LandedState",
    "LocalFrame",
    "MavlinkError",
    "MavlinkLink",
    "Outcome",
    "Position",
    "ProximityScan",
    "RetryPolicy",
    "Stream",
    "Telemetry",
    "Vehicle",
    "ground_distance_m",
    "signing_key_from_text",
]
