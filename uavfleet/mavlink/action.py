"""The facade's action plugin: modes, arming, take-off, go to, land, return to launch.

Every command goes through the one :class:`~uavfleet.mavlink.commands.Commander` policy and
returns its :class:`~uavfleet.mavlink.commands.CommandResult`. Long operations (take off, go to,
land) return when telemetry shows them done; each wait for the next telemetry message is bounded
by the link timeout (:class:`ConnectionTimeout`), the whole operation by the caller's
``asyncio.timeout``. If the vehicle leaves the mode an operation needs (a failsafe switched it to
RTL, a pilot took over), the operation raises :class:`FlightInterrupted` instead of waiting.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable

from uavfleet.mavlink.codec import dialect
from uavfleet.mavlink.commands import Commander, CommandResult
from uavfleet.mavlink.errors import FlightInterrupted
from uavfleet.mavlink.feed import TelemetryFeed
from uavfleet.mavlink.local_frame import ground_distance_m
from uavfleet.mavlink.modes import AUTOPILOT_PX4, canonical_mode, mode_request
from uavfleet.mavlink.telemetry import LandedState, Telemetry

#: SET_POSITION_TARGET type_mask: use x/y/z only (ignore velocity, acceleration, yaw, yaw rate).
POSITION_ONLY_MASK = 0x0FF8
#: param2 of COMPONENT_ARM_DISARM that forces a disarm in flight (ArduPilot and PX4 agree).
FORCE_DISARM_MAGIC = 21196.0
#: Landed states of a vehicle that has left the ground (a take-off already under way).
_CLIMBING = frozenset({LandedState.TAKEOFF, LandedState.IN_AIR})


def landed(feed: TelemetryFeed) -> Callable[[Telemetry], bool]:
    """Disarmed and on the ground (as far as the vehicle reports its landed state)."""

    def on_ground(t: Telemetry) -> bool:
        if t.armed:
            return False
        if feed.landed_known:
            return t.landed_state in (LandedState.ON_GROUND, LandedState.UNDEFINED)
        return True

    return on_ground


class Action:
    """``vehicle.action``: what the vehicle is told to do."""

    def __init__(
        self,
        commander: Commander,
        feed: TelemetryFeed,
        *,
        alt_tolerance_m: float,
        resend_target_s: float,
    ) -> None:
        self._cmd = commander
        self._feed = feed
        self.alt_tolerance_m = alt_tolerance_m
        self.resend_target_s = resend_target_s

    @property
    def _t(self) -> Telemetry:
        return self._feed.latest

    async def set_mode(self, mode: str) -> CommandResult:
        """Switch flight mode (ArduCopter names, PX4 names, or the generic GUIDED/RTL/LAND/LOITER)
        and wait until the heartbeat shows it."""
        self._cmd.require("set_mode")
        request = mode_request(self._t.autopilot, mode)
        return await self._cmd.run(
            f"set_mode {request.name}",
            dialect.MAV_CMD_DO_SET_MODE,
            request.base_mode,
            request.custom_mode,
            request.sub_mode,
            effect=lambda t: t.mode == request.name,
            confirm=True,
        )

    async def arm(self) -> CommandResult:
        """Arm the motors; returns once the heartbeat shows the vehicle armed."""
        return await self._cmd.run(
            "arm", dialect.MAV_CMD_COMPONENT_ARM_DISARM, 1.0, effect=lambda t: t.armed, confirm=True
        )

    async def disarm(self, *, force: bool = False) -> CommandResult:
        """Disarm (``force`` also in flight: the vehicle falls). Returns once shown disarmed."""
        return await self._cmd.run(
            "disarm",
            dialect.MAV_CMD_COMPONENT_ARM_DISARM,
            0.0,
            FORCE_DISARM_MAGIC if force else 0,
            effect=lambda t: not t.armed,
            confirm=True,
        )

    def _guided_check(self, operation: str) -> Callable[[Telemetry], None]:
        guided = canonical_mode(self._t.autopilot, "GUIDED")

        def check(t: Telemetry) -> None:
            if not t.armed:
                raise FlightInterrupted(operation, t.mode, "the vehicle disarmed")
            if self._t.autopilot != AUTOPILOT_PX4 and t.mode != guided:
                raise FlightInterrupted(operation, t.mode, f"the vehicle left {guided}")

        return check

    async def takeoff(self, alt_m: float) -> CommandResult:
        """Take off to ``alt_m`` above home; returns when within ``alt_tolerance_m`` of it.
        ArduCopter accepts this only armed and in GUIDED (else :class:`CommandError`)."""
        self._cmd.require("takeoff")
        param7 = alt_m
        if self._t.autopilot == AUTOPILOT_PX4 and self._t.home is not None:
            param7 = self._t.home.alt_amsl_m + alt_m  # PX4 takes an AMSL altitude
        result = await self._cmd.run(
            "takeoff", dialect.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, math.nan, math.nan, math.nan, param7,
            effect=lambda t: t.armed and t.landed_state in _CLIMBING,
        )  # fmt: skip
        await self._feed.wait_for(
            lambda t: t.alt_rel_m >= alt_m - self.alt_tolerance_m,
            what=f"takeoff to {alt_m:g} m",
            check=self._guided_check("takeoff"),
        )
        return result

    async def goto(
        self, lat_deg: float, lon_deg: float, alt_m: float, radius_m: float = 1.0
    ) -> Telemetry:
        """Fly to (lat, lon) at ``alt_m`` above home; returns the telemetry on arrival (within
        ``radius_m`` horizontally and ``alt_tolerance_m`` vertically). ArduPilot:
        SET_POSITION_TARGET_GLOBAL_INT in GUIDED, re-sent every ``resend_target_s`` in case one
        is lost. PX4: DO_REPOSITION."""
        target = self._cmd.require("goto")
        check = self._guided_check("goto")
        check(self._t)
        send = self._position_sender(target, lat_deg, lon_deg, alt_m)
        send()

        def arrived(t: Telemetry) -> bool:
            horizontal = ground_distance_m(t.lat_deg, t.lon_deg, lat_deg, lon_deg)
            return horizontal <= radius_m and abs(t.alt_rel_m - alt_m) <= self.alt_tolerance_m

        return await self._feed.wait_for(
            arrived,
            what=f"goto {lat_deg:.7f},{lon_deg:.7f} at {alt_m:g} m",
            check=check,
            every=(self.resend_target_s, send),
        )

    def _position_sender(
        self, target: int, lat_deg: float, lon_deg: float, alt_m: float
    ) -> Callable[[], None]:
        link, component = self._cmd.link, self._cmd.component
        lat_i, lon_i = round(lat_deg * 1e7), round(lon_deg * 1e7)
        if self._t.autopilot == AUTOPILOT_PX4:
            home_alt = self._t.home.alt_amsl_m if self._t.home is not None else 0.0

            def send_reposition() -> None:
                link.send(
                    link.mav.command_int_encode(
                        target, component, dialect.MAV_FRAME_GLOBAL, dialect.MAV_CMD_DO_REPOSITION,
                        0, 0, -1, 1, 0, math.nan, lat_i, lon_i, home_alt + alt_m,
                    )
                )  # fmt: skip

            return send_reposition

        def send_target() -> None:
            boot_ms = int(time.monotonic() * 1000) & 0xFFFFFFFF
            link.send(
                link.mav.set_position_target_global_int_encode(
                    boot_ms, target, component, dialect.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
                    POSITION_ONLY_MASK, lat_i, lon_i, alt_m, 0, 0, 0, 0, 0, 0, 0, 0,
                )
            )  # fmt: skip

        return send_target

    async def set_speed(self, speed_m_s: float) -> CommandResult:
        """Set the horizontal cruise speed (DO_CHANGE_SPEED, ground speed)."""
        return await self._cmd.run("set_speed", dialect.MAV_CMD_DO_CHANGE_SPEED, 1, speed_m_s, -1)

    async def return_to_launch(self, *, wait: bool = True) -> CommandResult:
        """Return to launch (RTL: climb to the RTL altitude, fly home, land). With ``wait`` (the
        default) returns once landed and disarmed; else once the command is accepted."""
        result = await self._cmd.run("return_to_launch", dialect.MAV_CMD_NAV_RETURN_TO_LAUNCH)
        if wait:
            await self.wait_landed()
        return result

    async def land(self) -> CommandResult:
        """Land where the vehicle is; returns once it is on the ground and disarmed."""
        result = await self._cmd.run("land", dialect.MAV_CMD_NAV_LAND, 0, 0, 0, math.nan, 0, 0, 0)
        await self.wait_landed()
        return result

    async def wait_landed(self) -> Telemetry:
        """Wait until the vehicle is disarmed and on the ground."""
        return await self._feed.wait_for(landed(self._feed), what="wait_landed")
