"""The autopilot's own geofence, as ArduCopter keeps it: polygons uploaded over the mission
protocol (``MAV_MISSION_TYPE_FENCE``), an altitude ceiling (``FENCE_ALT_MAX``), enabled by
``FENCE_ENABLE`` or ``MAV_CMD_DO_FENCE_ENABLE``; a breach while flying switches to RTL
(``FENCE_ACTION`` 1, ArduCopter's default) and shows in FENCE_STATUS and SYS_STATUS.

Vertices are kept in the copter's local east/north metres; the containment test is the
crossing-number rule.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

from uavfleet.mavlink.link import dialect
from uavfleet.mavlink.local_frame import LocalFrame

M: Any = dialect  # MAVLink constants (pymavlink is untyped)

INCLUSION: int = M.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION
EXCLUSION: int = M.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION
RETURN_POINT: int = M.MAV_CMD_NAV_FENCE_RETURN_POINT
BREACH_NONE: int = M.FENCE_BREACH_NONE
BREACH_MAXALT: int = M.FENCE_BREACH_MAXALT
BREACH_BOUNDARY: int = M.FENCE_BREACH_BOUNDARY


@dataclass(frozen=True, slots=True)
class FenceItem:
    """One stored fence item, as MISSION_ITEM_INT carries it."""

    command: int
    param1: float
    lat_e7: int
    lon_e7: int
    frame: int = M.MAV_FRAME_GLOBAL


Ring = list[tuple[float, float]]


def _inside(ring: Ring, east: float, north: float) -> bool:
    odd = False
    for (x1, y1), (x2, y2) in zip(ring, ring[1:] + ring[:1], strict=True):
        if (y1 > north) != (y2 > north) and east < x1 + (north - y1) * (x2 - x1) / (y2 - y1):
            odd = not odd
    return odd


def polygons(items: Sequence[FenceItem], frame: LocalFrame) -> tuple[list[Ring], list[Ring]]:
    """(inclusions, exclusions) in local metres; raises ValueError for a malformed list (a
    polygon's vertex count, param1, must be the same on each of its vertices and at least 3)."""
    inclusions: list[Ring] = []
    exclusions: list[Ring] = []
    i = 0
    while i < len(items):
        item = items[i]
        if item.command == RETURN_POINT:
            i += 1
            continue
        if item.command not in (INCLUSION, EXCLUSION):
            raise ValueError(f"fence item {i}: command {item.command} is not supported")
        count = int(item.param1)
        block = items[i : i + count]
        if (
            count < 3
            or len(block) < count
            or any((b.command, int(b.param1)) != (item.command, count) for b in block)
        ):
            raise ValueError(f"fence item {i}: a polygon of {count} vertices is broken")
        ring = [frame.to_en(b.lat_e7 / 1e7, b.lon_e7 / 1e7) for b in block]
        (inclusions if item.command == INCLUSION else exclusions).append(ring)
        i += count
    return inclusions, exclusions


@dataclass
class Geofence:
    """The fence the vehicle holds: items, rings, switches and breach state."""

    items: list[FenceItem] = field(default_factory=list)
    inclusions: list[Ring] = field(default_factory=list)
    exclusions: list[Ring] = field(default_factory=list)
    enabled: bool = False
    alt_max_m: float = 100.0
    breached: bool = False
    breach_type: int = BREACH_NONE
    breach_count: int = 0
    breach_time_ms: int = 0
    upload: list[FenceItem] | None = None
    """Items received so far of an upload in progress."""
    upload_count: int = 0

    def load(self, items: Sequence[FenceItem], frame: LocalFrame) -> None:
        self.inclusions, self.exclusions = polygons(items, frame)
        self.items = list(items)

    def breach(self, east: float, north: float, up: float) -> int:
        """What this position breaches (FENCE_BREACH_*), the ceiling first."""
        if up > self.alt_max_m:
            return BREACH_MAXALT
        if any(not _inside(r, east, north) for r in self.inclusions) or any(
            _inside(r, east, north) for r in self.exclusions
        ):
            return BREACH_BOUNDARY
        return BREACH_NONE
