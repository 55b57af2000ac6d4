"""The ``Vehicle`` facade: what the onboard agent calls to fly one autopilot, split the way MAVSDK
splits its plugins.

- ``vehicle.telemetry`` (:class:`~uavfleet.mavlink.feed.TelemetryFeed`): the latest state, its
  streams (positions, battery, modes), link age, and waits on it;
- ``vehicle.action`` (:class:`~uavfleet.mavlink.action.Action`): modes, arming, take-off, go to,
  land, return to launch, speed;
- ``vehicle.fence`` (:class:`~uavfleet.mavlink.fence.Fence`): the autopilot's geofence, uploaded
  over the mission protocol, read back and enabled;
- ``vehicle.params`` (:class:`~uavfleet.mavlink.params.Params`): autopilot parameters, read and
  set;
- the commands of all four go through ONE retry policy
  (:class:`~uavfleet.mavlink.commands.RetryPolicy`) and come back as typed
  :class:`~uavfleet.mavlink.commands.CommandResult` values.

This module itself connects, locks onto the vehicle's heartbeat, routes its messages to the
telemetry plugin, asks for the telemetry rates, and waits until the vehicle is ready.
"""

from __future__ import annotations

import logging
import math
from typing import Any

from uavfleet.core.opening import Opening
from uavfleet.mavlink.action import Action
from uavfleet.mavlink.codec import Message, dialect
from uavfleet.mavlink.commands import Commander, RetryPolicy
from uavfleet.mavlink.endpoint import Endpoint
from uavfleet.mavlink.errors import MavlinkError
from uavfleet.mavlink.feed import TelemetryFeed
from uavfleet.mavlink.fence import Fence
from uavfleet.mavlink.link import MavlinkLink
from uavfleet.mavlink.params import Params
from uavfleet.mavlink.telemetry import GpsFix, Telemetry

log = logging.getLogger(__name__)

_MAV_TYPE_GCS = 6
_MAV_AUTOPILOT_INVALID = 8
_MAV_COMP_ID_AUTOPILOT1 = 1
#: Telemetry rates (Hz) the facade asks for once it hears the vehicle.
_STREAM_RATES_HZ: dict[str, float] = {
    "GLOBAL_POSITION_INT": 10.0,
    "SYS_STATUS": 1.0,
    "GPS_RAW_INT": 2.0,
    "EXTENDED_SYS_STATE": 2.0,
    "BATTERY_STATUS": 1.0,
}


class Vehicle:
    """One autopilot over one :class:`MavlinkLink`.

    ``target_system`` None locks onto the first autopilot heartbeat heard (ground stations and
    routers, MAV_TYPE_GCS, are ignored). The ``command_*`` and ``confirm_timeout_s`` options make
    the one :class:`RetryPolicy`. Times are seconds on the monotonic clock."""

    def __init__(
        self,
        link: MavlinkLink,
        *,
        target_system: int | None = None,
        target_component: int = _MAV_COMP_ID_AUTOPILOT1,
        command_timeout_s: float = 1.0,
        command_attempts: int | None = 3,
        command_deadline_s: float = math.inf,
        confirm_timeout_s: float = 3.0,
        link_timeout_s: float = 5.0,
        alt_tolerance_m: float = 0.5,
        resend_target_s: float = 1.0,
        request_streams: bool = True,
        owns_link: bool = True,
    ) -> None:
        self.link = link
        self.target_system = target_system
        self.target_component = target_component
        self.link_timeout_s = link_timeout_s
        self._request_streams = request_streams
        self._owns_link = owns_link
        self._streams_requested = False
        self._closed = False
        self.telemetry = TelemetryFeed(link_timeout_s)
        policy = RetryPolicy(
            ack_timeout_s=command_timeout_s,
            attempts=None if command_attempts is None else max(1, command_attempts),
            confirm_timeout_s=confirm_timeout_s,
            deadline_s=command_deadline_s,
        )
        self.commands = Commander(
            link, self.telemetry, self._require_vehicle, target_component, policy
        )
        self.action = Action(
            self.commands,
            self.telemetry,
            alt_tolerance_m=alt_tolerance_m,
            resend_target_s=resend_target_s,
        )
        self.params = Params(self.commands)
        self.fence = Fence(self.commands, self.params)
        self._remove_handler = link.add_handler(self._on_message)

    @property
    def alt_tolerance_m(self) -> float:
        return self.action.alt_tolerance_m

    # ------------------------------------------------------------------------ connecting
    @classmethod
    def connect(
        cls,
        endpoint: Endpoint | str,
        *,
        source_system: int = 254,
        source_component: int = 191,
        signing_key: bytes | None = None,
        target_system: int | None = None,
        **options: Any,
    ) -> Opening[Vehicle]:
        """Open the link and wrap it: ``v = await Vehicle.connect(...)`` or
        ``async with Vehicle.connect(...) as v``. The default source ids are those of an onboard
        computer (component 191); ``options`` go to :class:`Vehicle` (timeouts, tolerances)."""

        async def opener() -> Vehicle:
            link = await MavlinkLink.open(
                endpoint,
                source_system=source_system,
                source_component=source_component,
                signing_key=signing_key,
            )
            return cls(link, target_system=target_system, **options)

        return Opening(opener)

    async def close(self) -> None:
        """End the telemetry streams and close the link (if this vehicle opened it)."""
        if self._closed:
            return
        self._closed = True
        self._remove_handler()
        self.telemetry.close()
        if self._owns_link:
            await self.link.close()

    async def __aenter__(self) -> Vehicle:
        return self

    async def __aexit__(self, *exc: object) -> None:
        await self.close()

    # ------------------------------------------------------------------------ routing
    def _on_message(self, msg: Message) -> None:
        src = msg.get_srcSystem()
        if msg.get_type() == "HEARTBEAT":
            if msg.type == _MAV_TYPE_GCS or msg.autopilot == _MAV_AUTOPILOT_INVALID:
                return  # a ground station or router, not the vehicle
            if self.target_system is None:
                self.target_system = src
                log.info("vehicle found", extra={"event": {"sysid": src}})
            if src != self.target_system or msg.get_srcComponent() != self.target_component:
                return
        elif src != self.target_system:
            return
        first = self.telemetry.handle(msg)
        if first and self._request_streams and not self._streams_requested:
            self._streams_requested = True
            for name, hz in _STREAM_RATES_HZ.items():
                msg_id = getattr(dialect, f"MAVLINK_MSG_ID_{name}")
                self.commands.fire(dialect.MAV_CMD_SET_MESSAGE_INTERVAL, msg_id, 1e6 / hz)

    def _require_vehicle(self, operation: str) -> int:
        if self.target_system is None or self.telemetry.latest.last_heartbeat_s == 0.0:
            raise MavlinkError(f"{operation}: no vehicle heard yet; call wait_ready() first")
        return self.target_system

    # ------------------------------------------------------------------------ ready
    async def wait_ready(self) -> Telemetry:
        """Wait for a heartbeat, a 3D GPS fix, a home position (asking for home until it comes)
        and a first position report, so the telemetry it returns is a real position.
        A vehicle may still be booting, so silence is not an error here: this waits until the
        caller's ``asyncio.timeout`` expires."""
        feed = self.telemetry
        await feed.wait_for(lambda t: t.last_heartbeat_s > 0.0, what="wait_ready", silence_ok=True)

        def ask_home() -> None:
            if feed.latest.home is None:
                self.commands.fire(
                    dialect.MAV_CMD_REQUEST_MESSAGE, dialect.MAVLINK_MSG_ID_HOME_POSITION
                )

        ask_home()
        return await feed.wait_for(
            lambda t: t.gps_fix >= GpsFix.FIX_3D and t.home is not None and t.position_s > 0.0,
            what="wait_ready (GPS fix, home and position)",
            every=(1.0, ask_home),
            silence_ok=True,
        )
