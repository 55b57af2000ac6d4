"""The facade's telemetry plugin: the latest state, its streams, and waits on it.

It decodes what the vehicle sends (heartbeat, position, battery, GPS, home, landed state) into
one frozen :class:`~uavfleet.mavlink.telemetry.Telemetry` snapshot, feeds the streams, and wakes
every wait on each message: nothing here polls with sleeps.
"""

from __future__ import annotations

import asyncio
import dataclasses
import math
import time
import weakref
from collections.abc import Callable
from enum import IntEnum
from typing import Any, ClassVar, TypeVar

from uavfleet.mavlink.codec import Message, dialect
from uavfleet.mavlink.errors import ConnectionTimeout
from uavfleet.mavlink.modes import mode_name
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

E = TypeVar("E", bound=IntEnum)


class TelemetryFeed:
    """``vehicle.telemetry``: what the vehicle reports, as a snapshot, as streams, as waits."""

    def __init__(self, link_timeout_s: float) -> None:
        self.link_timeout_s = link_timeout_s
        self._t = Telemetry()
        self._landed_known = False
        self._last_message_s = 0.0
        self._changed = asyncio.Event()
        self._positions: weakref.WeakSet[Stream[Position]] = weakref.WeakSet()
        self._batteries: weakref.WeakSet[Stream[Battery]] = weakref.WeakSet()
        self._modes: weakref.WeakSet[Stream[str]] = weakref.WeakSet()

    # ------------------------------------------------------------------ reading
    @property
    def latest(self) -> Telemetry:
        """The latest known state (a frozen snapshot: read it again for newer data)."""
        return self._t

    @property
    def landed_known(self) -> bool:
        """Whether the vehicle reports its landed state (EXTENDED_SYS_STATE)."""
        return self._landed_known

    def link_age_s(self) -> float:
        """Seconds since the last message from the vehicle (``inf`` before the first one)."""
        if self._last_message_s == 0.0:
            return math.inf
        return time.monotonic() - self._last_message_s

    def positions(self, maxsize: int = 32) -> Stream[Position]:
        """Every GLOBAL_POSITION_INT from now on."""
        stream: Stream[Position] = Stream(maxsize)
        self._positions.add(stream)
        return stream

    def battery(self, maxsize: int = 8) -> Stream[Battery]:
        """Every battery report (SYS_STATUS, BATTERY_STATUS) from now on."""
        stream: Stream[Battery] = Stream(maxsize)
        self._batteries.add(stream)
        return stream

    def modes(self, maxsize: int = 8) -> Stream[str]:
        """The flight mode: the current one first (if known), then each change."""
        stream: Stream[str] = Stream(maxsize)
        if self._t.last_heartbeat_s:
            stream.push(self._t.mode)
        self._modes.add(stream)
        return stream

    def close(self) -> None:
        """End every stream (the vehicle is closing)."""
        streams: list[Stream[Any]] = [*self._positions, *self._batteries, *self._modes]
        for stream in streams:
            stream.close()

    # ------------------------------------------------------------------ waiting
    async def wait_for(
        self,
        done: Callable[[Telemetry], bool],
        *,
        what: str,
        timeout_s: float | None = None,
        check: Callable[[Telemetry], None] | None = None,
        every: tuple[float, Callable[[], None]] | None = None,
        silence_ok: bool = False,
    ) -> Telemetry:
        """Wait until ``done(telemetry)``, woken by each message. ``check`` may raise to abort;
        ``every`` = (period, fn) runs fn periodically (re-sending a target). Each gap in
        telemetry is bounded by ``link_timeout_s`` (unless ``silence_ok``), the whole wait by
        ``timeout_s`` when given; either raises :class:`ConnectionTimeout`."""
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
                    f"{what}: no telemetry from vehicle {t.sysid or '?'} for "
                    f"{self.link_timeout_s:g} s (link lost?)"
                )
            silence_at = math.inf if silence_ok else last_heard + self.link_timeout_s
            if await self._next_message(min(deadline, next_tick, silence_at, now + 1.0) - now):
                last_heard = time.monotonic()

    async def silent_for(self, seconds: float) -> None:
        """Return once the vehicle has said nothing for ``seconds`` (its link looks lost)."""
        while (left := seconds - self.link_age_s()) > 0:
            await self._next_message(left)

    async def heard(self) -> None:
        """Return at the next message from the vehicle."""
        while not await self._next_message(math.inf):
            pass

    async def _next_message(self, within_s: float) -> bool:
        """Wait up to ``within_s`` for a message; whether one came."""
        self._changed.clear()
        try:
            async with asyncio.timeout(None if math.isinf(within_s) else max(0.0, within_s)):
                await self._changed.wait()
        except TimeoutError:
            return False
        return True

    # ------------------------------------------------------------------ decoding
    def handle(self, msg: Message) -> bool:
        """Fold one message from the vehicle into the state; True for its first heartbeat."""
        first = False
        if msg.get_type() == "HEARTBEAT":
            first = self._on_heartbeat(msg)
        else:
            handler = self._HANDLERS.get(msg.get_type())
            if handler is not None:
                handler(self, msg)
        self._last_message_s = time.monotonic()
        self._changed.set()
        return first

    def _update(self, **changes: Any) -> None:
        self._t = dataclasses.replace(self._t, **changes)

    def _on_heartbeat(self, msg: Message) -> bool:
        mode = mode_name(msg.autopilot, msg.base_mode, msg.custom_mode)
        first = self._t.last_heartbeat_s == 0.0
        changed = mode != self._t.mode
        self._update(
            mode=mode,
            armed=bool(msg.base_mode & dialect.MAV_MODE_FLAG_SAFETY_ARMED),
            last_heartbeat_s=time.monotonic(),
            system_status=msg.system_status,
            autopilot=msg.autopilot,
            sysid=msg.get_srcSystem(),
        )
        if first or changed:
            for stream in list(self._modes):
                stream.push(mode)
        return first

    def _on_position(self, msg: Message) -> None:
        heading = self._t.heading_deg if msg.hdg == 65535 else msg.hdg / 100.0
        lat, lon = msg.lat / 1e7, msg.lon / 1e7
        alt_rel, alt_amsl = msg.relative_alt / 1000.0, msg.alt / 1000.0
        self._update(
            position_s=time.monotonic(),
            lat_deg=lat,
            lon_deg=lon,
            alt_rel_m=alt_rel,
            alt_amsl_m=alt_amsl,
            heading_deg=heading,
            groundspeed_m_s=math.hypot(msg.vx, msg.vy) / 100.0,
        )
        if self._positions:
            pos = Position(lat, lon, alt_rel, alt_amsl, heading, time.monotonic())
            for stream in list(self._positions):
                stream.push(pos)

    def _on_battery(self, remaining: float, voltage: float) -> None:
        self._update(battery_remaining_pct=remaining, voltage_v=voltage)
        if self._batteries:
            item = Battery(remaining, voltage, time.monotonic())
            for stream in list(self._batteries):
                stream.push(item)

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

    def _on_obstacle_distance(self, msg: Message) -> None:
        self._update(proximity=proximity_scan(msg, self._t.heading_deg))

    def _on_statustext(self, msg: Message) -> None:
        text = msg.text.decode(errors="replace") if isinstance(msg.text, bytes) else msg.text
        self._update(status_text=str(text).rstrip("\x00"))

    _HANDLERS: ClassVar[dict[str, Callable[[TelemetryFeed, Message], None]]] = {
        "GLOBAL_POSITION_INT": _on_position,
        "SYS_STATUS": _on_sys_status,
        "BATTERY_STATUS": _on_battery_status,
        "GPS_RAW_INT": _on_gps,
        "HOME_POSITION": _on_home,
        "EXTENDED_SYS_STATE": _on_extended,
        "VFR_HUD": _on_vfr_hud,
        "OBSTACLE_DISTANCE": _on_obstacle_distance,
        "STATUSTEXT": _on_statustext,
    }


def proximity_scan(msg: Message, heading_deg: float) -> ProximityScan:
    """An OBSTACLE_DISTANCE as a north-aligned scan in metres. A body-frame sensor
    (MAV_FRAME_BODY_FRD, the message's default for body-mounted ones) turns by the heading;
    the others (MAV_FRAME_GLOBAL, MAV_FRAME_LOCAL_NED) are north-aligned already."""
    max_cm = int(msg.max_distance)
    ranges = tuple(
        math.nan if d == 65535 else math.inf if d > max_cm else d / 100.0 for d in msg.distances
    )
    increment = float(msg.increment_f) or float(msg.increment)
    offset = float(msg.angle_offset)
    if msg.frame == dialect.MAV_FRAME_BODY_FRD:
        offset += heading_deg
    return ProximityScan(ranges, increment, offset % 360.0, max_cm / 100.0, time.monotonic())


def _enum(kind: type[E], value: int) -> E:
    try:
        return kind(value)
    except ValueError:
        return kind(0)
