"""The ``Vehicle`` facade: what the onboard agent calls to fly one autopilot (MAVSDK-like).

Every command is sent with explicit target ids and its COMMAND_ACK checked (retransmitted with a
rising ``confirmation`` when no ACK comes); a refusal raises :class:`CommandError` naming the
command and the MAV_RESULT. Long operations (take off, go to, land) return when the telemetry shows
they are done; each wait for the next telemetry message is bounded by ``link_timeout_s``
(:class:`ConnectionTimeout`), the whole operation by the caller's ``asyncio.timeout``. If the
vehicle leaves the mode an operation needs (a failsafe switched it to RTL, a pilot took over), the
operation raises :class:`FlightInterrupted` instead of waiting forever.
"""

from __future__ import annotations

import asyncio
import collections
import dataclasses
import logging
import math
import time
import weakref
from collections.abc import Awaitable, Callable, Generator
from typing import Any, ClassVar, Generic, TypeVar

from uavfleet.mavlink.endpoint import Endpoint
from uavfleet.mavlink.errors import (
    CommandError,
    CommandTimeout,
    ConnectionTimeout,
    FlightInterrupted,
    MavlinkError,
)
from uavfleet.mavlink.link import MavlinkLink, Message, dialect
from uavfleet.mavlink.local_frame import ground_distance_m
from uavfleet.mavlink.modes import AUTOPILOT_PX4, canonical_mode, mode_name, mode_request
from uavfleet.mavlink.telemetry import Battery, GpsFix, Home, LandedState, Position, Telemetry

log = logging.getLogger(__name__)

T = TypeVar("T")

_MAV_TYPE_GCS = 6
_MAV_AUTOPILOT_INVALID = 8
_MAV_COMP_ID_AUTOPILOT1 = 1
#: SET_POSITION_TARGET type_mask: use x/y/z only (ignore velocity, acceleration, yaw, yaw rate).
POSITION_ONLY_MASK = 0x0FF8
#: param2 of COMPONENT_ARM_DISARM that forces a disarm in flight (ArduPilot and PX4 agree).
FORCE_DISARM_MAGIC = 21196.0
#: Landed states of a vehicle that has left the ground (a take-off already under way).
_CLIMBING = frozenset({LandedState.TAKEOFF, LandedState.IN_AIR})
#: Telemetry rates (Hz) the facade asks for once it hears the vehicle.
_STREAM_RATES_HZ: dict[str, float] = {
    "GLOBAL_POSITION_INT": 10.0,
    "SYS_STATUS": 1.0,
    "GPS_RAW_INT": 2.0,
    "EXTENDED_SYS_STATE": 2.0,
    "BATTERY_STATUS": 1.0,
}


class TelemetryStream(Generic[T]):
    """One telemetry stream as an async iterator. Bounded: a slow reader sees the newest items and
    ``dropped`` counts the rest. Ends when the vehicle closes or :meth:`close` is called."""

    def __init__(self, maxsize: int = 32) -> None:
        self._items: collections.deque[T] = collections.deque(maxlen=max(1, maxsize))
        self._event = asyncio.Event()
        self._closed = False
        self.dropped = 0

    def _push(self, item: T) -> None:
        if len(self._items) == self._items.maxlen:
            self.dropped += 1
        self._items.append(item)
        self._event.set()

    def __aiter__(self) -> TelemetryStream[T]:
        return self

    async def __anext__(self) -> T:
        while not self._items:
            if self._closed:
                raise StopAsyncIteration
            self._event.clear()
            await self._event.wait()
        return self._items.popleft()

    def close(self) -> None:
        self._closed = True
        self._event.set()

    async def __aenter__(self) -> TelemetryStream[T]:
        return self

    async def __aexit__(self, *exc: object) -> None:
        self.close()


class _Connecting:
    """What :meth:`Vehicle.connect` returns: ``await`` it, or use it as ``async with``."""

    def __init__(self, opener: Callable[[], Awaitable[Vehicle]]) -> None:
        self._opener = opener
        self._vehicle: Vehicle | None = None

    def __await__(self) -> Generator[Any, None, Vehicle]:
        return self._open().__await__()

    async def _open(self) -> Vehicle:
        self._vehicle = await self._opener()
        return self._vehicle

    async def __aenter__(self) -> Vehicle:
        return await self._open()

    async def __aexit__(self, *exc: object) -> None:
        if self._vehicle is not None:
            await self._vehicle.close()


class Vehicle:
    """One autopilot over one :class:`MavlinkLink`.

    ``target_system`` None locks onto the first autopilot heartbeat heard (ground stations and
    routers, MAV_TYPE_GCS, are ignored). Times are seconds on the monotonic clock."""

    def __init__(
        self,
        link: MavlinkLink,
        *,
        target_system: int | None = None,
        target_component: int = _MAV_COMP_ID_AUTOPILOT1,
        command_timeout_s: float = 1.0,
        command_attempts: int = 3,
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
        self.command_timeout_s = command_timeout_s
        self.command_attempts = max(1, command_attempts)
        self.confirm_timeout_s = confirm_timeout_s
        self.link_timeout_s = link_timeout_s
        self.alt_tolerance_m = alt_tolerance_m
        self.resend_target_s = resend_target_s
        self._request_streams = request_streams
        self._owns_link = owns_link
        self._t = Telemetry()
        self._landed_known = False
        self._last_message_s = 0.0
        self._changed = asyncio.Event()
        self._streams_requested = False
        self._position_streams: weakref.WeakSet[TelemetryStream[Position]] = weakref.WeakSet()
        self._battery_streams: weakref.WeakSet[TelemetryStream[Battery]] = weakref.WeakSet()
        self._mode_streams: weakref.WeakSet[TelemetryStream[str]] = weakref.WeakSet()
        self._remove_handler = link.add_handler(self._on_message)
        self._closed = False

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
    ) -> _Connecting:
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

        return _Connecting(opener)

    async def close(self) -> None:
        """End the telemetry streams and close the link (if this vehicle opened it)."""
        if self._closed:
            return
        self._closed = True
        self._remove_handler()
        streams: list[TelemetryStream[Any]] = [
            *self._position_streams,
            *self._battery_streams,
            *self._mode_streams,
        ]
        for stream in streams:
            stream.close()
        if self._owns_link:
            await self.link.close()

    async def __aenter__(self) -> Vehicle:
        return self

    async def __aexit__(self, *exc: object) -> None:
        await self.close()

    # ------------------------------------------------------------------------ telemetry
    @property
    def telemetry(self) -> Telemetry:
        """The latest known state (a frozen snapshot)."""
        return self._t

    def link_age_s(self) -> float:
        """Seconds since the last message from the vehicle (``inf`` before the first one)."""
        if self._last_message_s == 0.0:
            return math.inf
        return time.monotonic() - self._last_message_s

    def positions(self, maxsize: int = 32) -> TelemetryStream[Position]:
        """Every GLOBAL_POSITION_INT from now on."""
        stream: TelemetryStream[Position] = TelemetryStream(maxsize)
        self._position_streams.add(stream)
        return stream

    def battery(self, maxsize: int = 8) -> TelemetryStream[Battery]:
        """Every battery report (SYS_STATUS, BATTERY_STATUS) from now on."""
        stream: TelemetryStream[Battery] = TelemetryStream(maxsize)
        self._battery_streams.add(stream)
        return stream

    def modes(self, maxsize: int = 8) -> TelemetryStream[str]:
        """The flight mode: the current one first (if known), then each change."""
        stream: TelemetryStream[str] = TelemetryStream(maxsize)
        if self._t.last_heartbeat_s:
            stream._push(self._t.mode)
        self._mode_streams.add(stream)
        return stream

    def _update(self, **changes: Any) -> None:
        self._t = dataclasses.replace(self._t, **changes)

    def _on_message(self, msg: Message) -> None:
        kind = msg.get_type()
        src = msg.get_srcSystem()
        if kind == "HEARTBEAT":
            if msg.type == _MAV_TYPE_GCS or msg.autopilot == _MAV_AUTOPILOT_INVALID:
                return  # a ground station or router, not the vehicle
            if self.target_system is None:
                self.target_system = src
                log.info("vehicle found", extra={"event": {"sysid": src}})
            if src != self.target_system or msg.get_srcComponent() != self.target_component:
                return
            self._on_heartbeat(msg)
        elif src != self.target_system:
            return
        else:
            handler = self._HANDLERS.get(kind)
            if handler is not None:
                handler(self, msg)
        self._last_message_s = time.monotonic()
        self._changed.set()

    def _on_heartbeat(self, msg: Message) -> None:
        now = time.monotonic()
        mode = mode_name(msg.autopilot, msg.base_mode, msg.custom_mode)
        armed = bool(msg.base_mode & dialect.MAV_MODE_FLAG_SAFETY_ARMED)
        first = self._t.last_heartbeat_s == 0.0
        changed = mode != self._t.mode
        self._update(
            mode=mode,
            armed=armed,
            last_heartbeat_s=now,
            system_status=msg.system_status,
            autopilot=msg.autopilot,
            sysid=msg.get_srcSystem(),
        )
        if first or changed:
            for stream in list(self._mode_streams):
                stream._push(mode)
        if first and self._request_streams and not self._streams_requested:
            self._streams_requested = True
            for name, hz in _STREAM_RATES_HZ.items():
                msg_id = getattr(dialect, f"MAVLINK_MSG_ID_{name}")
                self._fire_command(dialect.MAV_CMD_SET_MESSAGE_INTERVAL, msg_id, 1e6 / hz)

    def _on_position(self, msg: Message) -> None:
        heading = self._t.heading_deg if msg.hdg == 65535 else msg.hdg / 100.0
        lat, lon = msg.lat / 1e7, msg.lon / 1e7
        alt_rel, alt_amsl = msg.relative_alt / 1000.0, msg.alt / 1000.0
        speed = math.hypot(msg.vx, msg.vy) / 100.0
        self._update(
            position_s=time.monotonic(),
            lat_deg=lat,
            lon_deg=lon,
            alt_rel_m=alt_rel,
            alt_amsl_m=alt_amsl,
            heading_deg=heading,
            groundspeed_m_s=speed,
        )
        if self._position_streams:
            pos = Position(lat, lon, alt_rel, alt_amsl, heading, time.monotonic())
            for stream in list(self._position_streams):
                stream._push(pos)

    def _on_battery(self, remaining: float, voltage: float) -> None:
        self._update(battery_remaining_pct=remaining, voltage_v=voltage)
        if self._battery_streams:
            item = Battery(remaining, voltage, time.monotonic())
            for stream in list(self._battery_streams):
                stream._push(item)

    def _on_sys_status(self, msg: Message) -> None:
        voltage = self._t.voltage_v if msg.voltage_battery == 65535 else msg.voltage_battery / 1000
        self._on_battery(float(msg.battery_remaining), voltage)

    def _on_battery_status(self, msg: Message) -> None:
        cells = [v for v in msg.voltages if v != 65535]
        voltage = sum(cells) / 1000.0 if cells else self._t.voltage_v
        self._on_battery(float(msg.battery_remaining), voltage)

    def _on_gps(self, msg: Message) -> None:
        self._update(gps_fix=_enum(GpsFix, msg.fix_type), satellites=msg.satellites_visible)

    def _on_home(self, msg: Message) -> None:
        self._update(home=Home(msg.latitude / 1e7, msg.longitude / 1e7, msg.altitude / 1000.0))

    def _on_extended(self, msg: Message) -> None:
        self._landed_known = True
        self._update(landed_state=_enum(LandedState, msg.landed_state))

    def _on_vfr_hud(self, msg: Message) -> None:
        self._update(groundspeed_m_s=float(msg.groundspeed), heading_deg=float(msg.heading))

    _HANDLERS: ClassVar[dict[str, Callable[[Vehicle, Message], None]]] = {
        "GLOBAL_POSITION_INT": _on_position,
        "SYS_STATUS": _on_sys_status,
        "BATTERY_STATUS": _on_battery_status,
        "GPS_RAW_INT": _on_gps,
        "HOME_POSITION": _on_home,
        "EXTENDED_SYS_STATE": _on_extended,
        "VFR_HUD": _on_vfr_hud,
    }

    # ------------------------------------------------------------------------ waiting
    async def _wait_until(
        self,
        done: Callable[[Telemetry], bool],
        *,
        what: str,
        timeout_s: float | None = None,
        check: Callable[[Telemetry], None] | None = None,
        every: tuple[float, Callable[[], None]] | None = None,
        silence_ok: bool = False,
    ) -> Telemetry:
        """Wait until ``done(telemetry)``. ``check`` may raise to abort; ``every`` = (period, fn)
        runs fn periodically (re-sending a target). Each gap in telemetry is bounded by
        ``link_timeout_s`` (unless ``silence_ok``), the whole wait by ``timeout_s`` when given."""
        deadline = math.inf if timeout_s is None else time.monotonic() + timeout_s
        next_tick = math.inf if every is None else time.monotonic() + every[0]
        last_heard = time.monotonic()
        while True:
            t = self._t
            if done(t):
                return t
            if check is not None:
                check(t)
            now = time.monotonic()
            if now >= deadline:
                raise ConnectionTimeout(f"{what}: not confirmed within {timeout_s:g} s")
            if every is not None and now >= next_tick:
                every[1]()
                next_tick = now + every[0]
            if not silence_ok and now - last_heard >= self.link_timeout_s:
                raise ConnectionTimeout(
                    f"{what}: no telemetry from vehicle {self.target_system} for "
                    f"{self.link_timeout_s:g} s (link lost?)"
                )
            silence_at = math.inf if silence_ok else last_heard + self.link_timeout_s
            wake = min(deadline, next_tick, silence_at, now + 1.0)
            self._changed.clear()
            try:
                async with asyncio.timeout(max(0.0, wake - now)):
                    await self._changed.wait()
                last_heard = time.monotonic()
            except TimeoutError:
                pass

    async def wait_ready(self) -> Telemetry:
        """Wait for a heartbeat, a 3D GPS fix, a home position (asking for home until it comes)
        and a first position report, so the telemetry it returns is a real position.
        A vehicle may still be booting, so silence is not an error here: this waits until the
        caller's ``asyncio.timeout`` expires."""
        await self._wait_until(
            lambda t: t.last_heartbeat_s > 0.0, what="wait_ready", silence_ok=True
        )

        def ask_home() -> None:
            if self._t.home is None:
                self._fire_command(
                    dialect.MAV_CMD_REQUEST_MESSAGE, dialect.MAVLINK_MSG_ID_HOME_POSITION
                )

        ask_home()
        return await self._wait_until(
            lambda t: t.gps_fix >= GpsFix.FIX_3D and t.home is not None and t.position_s > 0.0,
            what="wait_ready (GPS fix, home and position)",
            every=(1.0, ask_home),
            silence_ok=True,
        )

    def _require_vehicle(self, operation: str) -> int:
        if self.target_system is None or self._t.last_heartbeat_s == 0.0:
            raise MavlinkError(f"{operation}: no vehicle heard yet; call wait_ready() first")
        return self.target_system

    # ------------------------------------------------------------------------ commands
    def _fire_command(self, command: int, *params: float) -> None:
        """Send a COMMAND_LONG without waiting for its ACK (best-effort requests)."""
        if self.target_system is None:
            return
        p = [float(x) for x in params] + [0.0] * (7 - len(params))
        self.link.send(
            self.link.mav.command_long_encode(
                self.target_system, self.target_component, command, 0, *p
            )
        )

    async def command_long(
        self,
        name: str,
        command: int,
        *params: float,
        took_effect: Callable[[Telemetry], bool] | None = None,
    ) -> None:
        """Send COMMAND_LONG and wait for its ACCEPTED ACK; retransmit on silence (confirmation
        counts up); IN_PROGRESS extends the wait. Raises CommandError / CommandTimeout.

        ``took_effect(telemetry)``: when a *retransmission* is refused, the first copy may have
        been carried out with its ACK lost (a take-off resent while climbing is refused as
        "already flying"); if telemetry shows the effect within ``link_timeout_s``, that counts
        as accepted."""
        target = self._require_vehicle(name)
        p = [float(x) for x in params] + [0.0] * (7 - len(params))
        me = self.link.source_system

        def is_ack(m: Message) -> bool:
            return (
                m.get_type() == "COMMAND_ACK"
                and m.command == command
                and m.get_srcSystem() == target
                and getattr(m, "target_system", 0) in (0, me)
            )

        for attempt in range(self.command_attempts):
            self.link.send(
                self.link.mav.command_long_encode(
                    target, self.target_component, command, min(attempt, 255), *p
                )
            )
            try:
                ack = await self.link.wait_for(is_ack, timeout_s=self.command_timeout_s)
                while ack.result == dialect.MAV_RESULT_IN_PROGRESS:
                    ack = await self.link.wait_for(is_ack, timeout_s=self.link_timeout_s)
            except ConnectionTimeout:
                log.debug("no ack", extra={"event": {"command": name, "attempt": attempt + 1}})
                continue
            if ack.result != dialect.MAV_RESULT_ACCEPTED:
                if attempt > 0 and took_effect is not None and await self._shows(took_effect):
                    log.info("%s: resend refused, but the first copy took effect", name)
                    return
                raise CommandError(name, int(ack.result))
            return
        raise CommandTimeout(name, self.command_attempts)

    async def _shows(self, effect: Callable[[Telemetry], bool]) -> bool:
        """Whether telemetry shows ``effect`` within ``link_timeout_s``."""
        try:
            await self._wait_until(
                effect, what="effect", timeout_s=self.link_timeout_s, silence_ok=True
            )
        except ConnectionTimeout:
            return False
        return True

    async def set_mode(self, mode: str) -> None:
        """Switch flight mode (ArduCopter names, PX4 names, or the generic GUIDED/RTL/LAND/LOITER)
        and wait until the heartbeat shows it."""
        self._require_vehicle("set_mode")
        request = mode_request(self._t.autopilot, mode)
        if self._t.mode == request.name:
            return
        await self.command_long(
            f"set_mode {request.name}",
            dialect.MAV_CMD_DO_SET_MODE,
            request.base_mode,
            request.custom_mode,
            request.sub_mode,
        )
        await self._wait_until(
            lambda t: t.mode == request.name,
            what=f"set_mode {request.name}",
            timeout_s=self.confirm_timeout_s,
        )

    async def arm(self) -> None:
        """Arm the motors; returns once the heartbeat shows the vehicle armed."""
        await self.command_long("arm", dialect.MAV_CMD_COMPONENT_ARM_DISARM, 1.0)
        await self._wait_until(lambda t: t.armed, what="arm", timeout_s=self.confirm_timeout_s)

    async def disarm(self, *, force: bool = False) -> None:
        """Disarm (``force`` also in flight: the vehicle falls). Returns once shown disarmed."""
        await self.command_long(
            "disarm", dialect.MAV_CMD_COMPONENT_ARM_DISARM, 0.0, FORCE_DISARM_MAGIC if force else 0
        )
        await self._wait_until(
            lambda t: not t.armed, what="disarm", timeout_s=self.confirm_timeout_s
        )

    def _guided_check(self, operation: str) -> Callable[[Telemetry], None]:
        guided = canonical_mode(self._t.autopilot, "GUIDED")

        def check(t: Telemetry) -> None:
            if not t.armed:
                raise FlightInterrupted(operation, t.mode, "the vehicle disarmed")
            if self._t.autopilot != AUTOPILOT_PX4 and t.mode != guided:
                raise FlightInterrupted(operation, t.mode, f"the vehicle left {guided}")

        return check

    async def takeoff(self, alt_m: float) -> None:
        """Take off to ``alt_m`` above home; returns when within ``alt_tolerance_m`` of it.
        ArduCopter accepts this only armed and in GUIDED (else :class:`CommandError`)."""
        self._require_vehicle("takeoff")
        param7 = alt_m
        if self._t.autopilot == AUTOPILOT_PX4 and self._t.home is not None:
            param7 = self._t.home.alt_amsl_m + alt_m  # PX4 takes an AMSL altitude
        await self.command_long(
            "takeoff", dialect.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, math.nan, math.nan, math.nan, param7,
            took_effect=lambda t: t.armed and t.landed_state in _CLIMBING,
        )  # fmt: skip
        check = self._guided_check("takeoff")
        await self._wait_until(
            lambda t: t.alt_rel_m >= alt_m - self.alt_tolerance_m,
            what=f"takeoff to {alt_m:g} m",
            check=check,
        )

    async def goto(
        self, lat_deg: float, lon_deg: float, alt_m: float, radius_m: float = 1.0
    ) -> None:
        """Fly to (lat, lon) at ``alt_m`` above home; returns on arrival (within ``radius_m``
        horizontally and ``alt_tolerance_m`` vertically). ArduPilot: SET_POSITION_TARGET_GLOBAL_INT
        in GUIDED, re-sent every ``resend_target_s`` in case one is lost. PX4: DO_REPOSITION."""
        self._require_vehicle("goto")
        check = self._guided_check("goto")
        check(self._t)
        send = self._position_sender(lat_deg, lon_deg, alt_m)
        send()

        def arrived(t: Telemetry) -> bool:
            horizontal = ground_distance_m(t.lat_deg, t.lon_deg, lat_deg, lon_deg)
            return horizontal <= radius_m and abs(t.alt_rel_m - alt_m) <= self.alt_tolerance_m

        await self._wait_until(
            arrived,
            what=f"goto {lat_deg:.7f},{lon_deg:.7f} at {alt_m:g} m",
            check=check,
            every=(self.resend_target_s, send),
        )

    def _position_sender(self, lat_deg: float, lon_deg: float, alt_m: float) -> Callable[[], None]:
        target = self._require_vehicle("goto")
        lat_i, lon_i = round(lat_deg * 1e7), round(lon_deg * 1e7)
        if self._t.autopilot == AUTOPILOT_PX4:
            home_alt = self._t.home.alt_amsl_m if self._t.home is not None else 0.0

            def send_reposition() -> None:
                self.link.send(
                    self.link.mav.command_int_encode(
                        target,
                        self.target_component,
                        dialect.MAV_FRAME_GLOBAL,
                        dialect.MAV_CMD_DO_REPOSITION,
                        0,
                        0,
                        -1,
                        1,
                        0,
                        math.nan,
                        lat_i,
                        lon_i,
                        home_alt + alt_m,
                    )
                )

            return send_reposition

        def send_target() -> None:
            boot_ms = int(time.monotonic() * 1000) & 0xFFFFFFFF
            self.link.send(
                self.link.mav.set_position_target_global_int_encode(
                    boot_ms,
                    target,
                    self.target_component,
                    dialect.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
                    POSITION_ONLY_MASK,
                    lat_i,
                    lon_i,
                    alt_m,
                    0,
                    0,
                    0,
                    0,
                    0,
                    0,
                    0,
                    0,
                )
            )

        return send_target

    async def set_speed(self, speed_m_s: float) -> None:
        """Set the horizontal cruise speed (DO_CHANGE_SPEED, ground speed)."""
        await self.command_long("set_speed", dialect.MAV_CMD_DO_CHANGE_SPEED, 1, speed_m_s, -1)

    async def return_to_launch(self, *, wait: bool = True) -> None:
        """Return to launch (RTL: climb to the RTL altitude, fly home, land). With ``wait`` (the
        default) returns once landed and disarmed; else once the command is accepted."""
        await self.command_long("return_to_launch", dialect.MAV_CMD_NAV_RETURN_TO_LAUNCH)
        if wait:
            await self.wait_landed()

    async def land(self) -> None:
        """Land where the vehicle is; returns once it is on the ground and disarmed."""
        await self.command_long("land", dialect.MAV_CMD_NAV_LAND, 0, 0, 0, math.nan, 0, 0, 0)
        await self.wait_landed()

    async def wait_landed(self) -> Telemetry:
        """Wait until the vehicle is disarmed and on the ground."""

        def landed(t: Telemetry) -> bool:
            if t.armed:
                return False
            if self._landed_known:
                return t.landed_state in (LandedState.ON_GROUND, LandedState.UNDEFINED)
            return True

        return await self._wait_until(landed, what="wait_landed")


def _enum(kind: type[Any], value: int) -> Any:
    try:
        return kind(value)
    except ValueError:
        return kind(0)
