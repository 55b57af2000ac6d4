"""The facade's fence plugin (``vehicle.fence``): the autopilot's own geofence.

Uploaded over the mission protocol as ``MAV_MISSION_TYPE_FENCE`` (MISSION_COUNT, then the
vehicle asks for each MISSION_ITEM_INT, then MISSION_ACK), read back the same way to verify it,
and switched on with ``FENCE_ALT_MAX`` / ``FENCE_ENABLE`` (set through ``vehicle.params``) and
``MAV_CMD_DO_FENCE_ENABLE``. An inclusion polygon is a run of
``MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION`` items whose param1 is its vertex count; an
exclusion polygon likewise with ``..._EXCLUSION``: the form ArduPilot (4.0+) and PX4 both take.
The ArduPilot path is tested against the mock; the PX4 one (its parameter names) is not.
Each step is resent under the facade's one retry policy (:meth:`Commander.exchange`).
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass

from uavfleet.mavlink.codec import Message, dialect
from uavfleet.mavlink.commands import Commander, CommandResult
from uavfleet.mavlink.errors import MavlinkError
from uavfleet.mavlink.params import Params

FENCE: int = dialect.MAV_MISSION_TYPE_FENCE
INCLUSION: int = dialect.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION
EXCLUSION: int = dialect.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION


class FenceError(MavlinkError):
    """The vehicle refused the fence, or holds another one than was sent."""


@dataclass(frozen=True, slots=True)
class FencePolygon:
    inclusion: bool
    """True: the vehicle must stay inside; False: it must stay out."""
    vertices: tuple[tuple[float, float], ...]
    """(lat_deg, lon_deg), at least 3, not closed."""


def fence_items(polygons: Sequence[FencePolygon]) -> list[tuple[int, int, int, int]]:
    """The mission items ``(command, vertex count, lat_e7, lon_e7)`` of ``polygons``."""
    items = []
    for polygon in polygons:
        if len(polygon.vertices) < 3:
            raise FenceError("a fence polygon needs at least 3 vertices")
        command = INCLUSION if polygon.inclusion else EXCLUSION
        for lat, lon in polygon.vertices:
            items.append((command, len(polygon.vertices), round(lat * 1e7), round(lon * 1e7)))
    return items


class Fence:
    """``vehicle.fence``: upload, read back, enable."""

    def __init__(self, commander: Commander, params: Params) -> None:
        self._cmd = commander
        self._params = params
        self.link = commander.link

    def _ours(self, m: Message) -> bool:
        return m.get_srcSystem() == self._target and getattr(m, "mission_type", FENCE) == FENCE

    def _after(self, seq: int) -> Callable[[Message], bool]:
        """The vehicle's answer to item ``seq``: the next request, or the final ACK."""
        return lambda m: self._ours(m) and (m.get_type() == "MISSION_ACK" or m.seq != seq)

    def _item(self, seq: int) -> Callable[[Message], bool]:
        return lambda m: self._ours(m) and m.seq == seq

    async def upload(self, polygons: Sequence[FencePolygon]) -> int:
        """Send the fence; returns the items stored. :class:`FenceError` if refused."""
        self._target = self._cmd.require("fence upload")
        items = fence_items(polygons)
        mav, comp = self.link.mav, self._cmd.component
        reply = await self._cmd.exchange(
            mav.mission_count_encode(self._target, comp, len(items), FENCE),
            "MISSION_REQUEST_INT|MISSION_REQUEST|MISSION_ACK",
            self._ours,
            "fence upload",
        )
        while reply.get_type() != "MISSION_ACK":
            seq = int(reply.seq)
            if not 0 <= seq < len(items):
                raise FenceError(f"fence upload: the vehicle asked for item {seq} of {len(items)}")
            command, count, lat, lon = items[seq]
            reply = await self._cmd.exchange(
                mav.mission_item_int_encode(
                    self._target,
                    comp,
                    seq,
                    dialect.MAV_FRAME_GLOBAL,
                    command,
                    0,
                    1,
                    count,
                    0,
                    0,
                    0,
                    lat,
                    lon,
                    0,
                    FENCE,
                ),
                "MISSION_REQUEST_INT|MISSION_REQUEST|MISSION_ACK",
                self._after(seq),
                f"fence item {seq}",
            )
        if reply.type != dialect.MAV_MISSION_ACCEPTED:
            raise FenceError(
                f"fence upload refused by the vehicle (MAV_MISSION_RESULT {reply.type})"
            )
        return len(items)

    async def download(self) -> list[FencePolygon]:
        """The fence the vehicle holds, read back item by item."""
        self._target = self._cmd.require("fence download")
        mav, comp = self.link.mav, self._cmd.component
        count = await self._cmd.exchange(
            mav.mission_request_list_encode(self._target, comp, FENCE),
            "MISSION_COUNT",
            self._ours,
            "fence download",
        )
        items = []
        for seq in range(int(count.count)):
            item = await self._cmd.exchange(
                mav.mission_request_int_encode(self._target, comp, seq, FENCE),
                "MISSION_ITEM_INT",
                self._item(seq),
                f"fence item {seq}",
            )
            items.append((int(item.command), int(item.param1), int(item.x), int(item.y)))
        self.link.send(
            mav.mission_ack_encode(self._target, comp, dialect.MAV_MISSION_ACCEPTED, FENCE)
        )
        return _polygons(items)

    async def enable(self, alt_max_m: float) -> CommandResult:
        """Altitude ceiling, FENCE_ENABLE, then MAV_CMD_DO_FENCE_ENABLE (as a GCS does)."""
        await self._params.set("FENCE_ALT_MAX", alt_max_m)
        await self._params.set("FENCE_ENABLE", 1.0)
        return await self._cmd.run("enable the fence", dialect.MAV_CMD_DO_FENCE_ENABLE, 1)

    async def install(self, polygons: Sequence[FencePolygon], alt_max_m: float) -> float:
        """Upload, read back and compare (to the 1e-7 degree of the wire), enable; returns the
        seconds it took. :class:`FenceError` when the vehicle holds something else."""
        t0 = time.monotonic()
        await self.upload(polygons)
        held = await self.download()
        if _polygons(fence_items(held)) != _polygons(fence_items(polygons)):
            raise FenceError(
                f"the vehicle holds {len(held)} fence polygon(s) that differ from the "
                f"{len(polygons)} uploaded"
            )
        await self.enable(alt_max_m)
        return time.monotonic() - t0


def _polygons(items: Sequence[tuple[int, int, int, int]]) -> list[FencePolygon]:
    polygons, i = [], 0
    while i < len(items):
        command, count = items[i][0], items[i][1]
        block = items[i : i + max(count, 1)]
        if command not in (INCLUSION, EXCLUSION) or count < 3 or len(block) < count:
            raise FenceError(f"fence item {i}: not a polygon vertex of a {count}-gon")
        polygons.append(
            FencePolygon(command == INCLUSION, tuple((b[2] / 1e7, b[3] / 1e7) for b in block))
        )
        i += count
    return polygons
