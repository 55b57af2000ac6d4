"""The watchdog: the vehicle's telemetry streams and the mesh's membership, turned into events.

It runs beside the mission loop in one ``asyncio.TaskGroup`` and never commands anything. From
the position stream it keeps the odometry, feeds the battery model and writes the sampled
``position`` log; from the mode stream and the link age it posts :data:`Event` values, which the
mission loop consumes (what an event means depends on the phase: see ``Agent``).
"""

from __future__ import annotations

import asyncio
import time
from collections.abc import Callable

from uavfleet.mavlink.local_frame import ground_distance_m
from uavfleet.onboard.battery import BatteryMonitor
from uavfleet.onboard.events import AutopilotTookOver, Event, LinkBack, LinkLost
from uavfleet.onboard.flightlog import FlightLog
from uavfleet.onboard.protocols import MeshLike, TelemetryLike

#: Autopilot modes in which the autopilot, not the agent, is flying the vehicle home or down.
AUTOPILOT_MODES = frozenset({"RTL", "LAND", "SMART_RTL", "AUTO_RTL", "AUTO_LAND"})


class Watchdog:
    """Telemetry in, :data:`Event` values out (to ``post``), odometry and logs on the side."""

    def __init__(
        self,
        telemetry: TelemetryLike,
        *,
        post: Callable[[Event], None],
        flight_log: FlightLog,
        battery: BatteryMonitor,
        link_timeout_s: float,
        position_log_period_s: float,
    ) -> None:
        self.telemetry = telemetry
        self._post = post
        self._flog = flight_log
        self.battery = battery
        self.link_timeout_s = link_timeout_s
        self.position_log_period_s = position_log_period_s
        self.distance_m = 0.0
        self.tracking = True
        """Whether odometry and the battery model count (the vehicle is airborne)."""
        self._lost_peers: set[int] = set()

    async def run(self) -> None:
        """Watch until cancelled."""
        async with asyncio.TaskGroup() as tg:
            tg.create_task(self._positions(), name="positions")
            tg.create_task(self._modes(), name="modes")
            tg.create_task(self._link(), name="link")

    def watch_mesh(self, mesh: MeshLike) -> None:
        """Log teammates whose liveliness token goes (and comes back)."""
        mesh.on_member_lost(self._member_lost)
        mesh.on_member_joined(self._member_joined)

    def _member_lost(self, vid: int) -> None:
        if vid not in self._lost_peers:
            self._lost_peers.add(vid)
            self._flog.write("mesh", what="member-lost", peer=vid)

    def _member_joined(self, vid: int) -> None:
        if vid in self._lost_peers:
            self._lost_peers.discard(vid)
            self._flog.write("mesh", what="member-back", peer=vid)

    async def _positions(self) -> None:
        last: tuple[float, float] | None = None
        next_log = 0.0
        async with self.telemetry.positions() as positions:
            async for pos in positions:
                now = time.monotonic()
                step = 0.0 if last is None else ground_distance_m(*last, pos.lat_deg, pos.lon_deg)
                last = (pos.lat_deg, pos.lon_deg)
                tel = self.telemetry.latest
                if self.tracking:
                    self.distance_m += step
                    if tel.battery_remaining_pct >= 0:
                        self.battery.update(now, float(tel.battery_remaining_pct), step)
                if now >= next_log:
                    next_log = now + self.position_log_period_s
                    self._flog.write(
                        "position",
                        lat_deg=round(pos.lat_deg, 7),
                        lon_deg=round(pos.lon_deg, 7),
                        alt_m=round(pos.alt_rel_m, 2),
                        battery_pct=tel.battery_remaining_pct,
                        mode=tel.mode,
                    )

    async def _modes(self) -> None:
        async with self.telemetry.modes() as modes:
            async for mode in modes:
                if mode in AUTOPILOT_MODES:
                    self._post(AutopilotTookOver(mode))

    async def _link(self) -> None:
        while True:
            await self.telemetry.silent_for(self.link_timeout_s)
            self._post(LinkLost(self.telemetry.link_age_s()))
            await self.telemetry.heard()
            self._post(LinkBack())
