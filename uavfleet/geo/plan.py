"""QGroundControl ``.plan`` files (JSON; QGC's documented Plan file format): the area as a
geofence, the base as a rally point, and a mission of take-off, the survey area, and return.

Versions as QGC writes them: the file 1, ``mission`` 2, ``geoFence`` 2 with polygons of version
1, ``rallyPoints`` 2. The survey is flown cell by cell by the onboard agents, not by the
autopilot's mission engine, so the mission's middle item is a waypoint at the centre of the area
standing for it (a vehicle flying the plan in AUTO goes there and comes home).
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from uavfleet.core.errors import UavfleetError
from uavfleet.geo.area import Area
from uavfleet.geo.fence import Fence, LatLon, area_fence

# MAVLink numbers the plan is written in (MAV_CMD, MAV_FRAME, MAV_AUTOPILOT, MAV_TYPE).
CMD_WAYPOINT, CMD_RTL, CMD_TAKEOFF = 16, 20, 22
FRAME_MISSION, FRAME_GLOBAL_RELATIVE_ALT = 2, 3
AUTOPILOT_ARDUPILOT, TYPE_QUADROTOR = 3, 2
ALTITUDE_RELATIVE = 1  # QGC's AltitudeMode / globalPlanAltitudeMode: relative to launch


class PlanError(UavfleetError):
    """A .plan file that is not QGroundControl's format, or not one this module wrote."""


def _item(seq: int, command: int, frame: int, params: list[Any], alt: float) -> dict[str, Any]:
    return {
        "AMSLAltAboveTerrain": None,
        "Altitude": alt,
        "AltitudeMode": ALTITUDE_RELATIVE,
        "autoContinue": True,
        "command": command,
        "doJumpId": seq,
        "frame": frame,
        "params": params,
        "type": "SimpleItem",
    }


def _points(ring: tuple[LatLon, ...]) -> list[list[float]]:
    return [[round(lat, 9), round(lon, 9)] for lat, lon in ring]


def plan_document(area: Area, *, alt_m: float = 20.0, home_amsl_m: float = 0.0) -> dict[str, Any]:
    """The ``.plan`` JSON of ``area``: fence, rally point at the base, take-off/survey/RTL."""
    fence = area_fence(area)
    base_lat, base_lon = area.cell_to_latlon(area.base_cell)
    centre = area.frame.rc_to_latlon([[area.rows / 2, area.cols / 2]])[0]
    items = [
        _item(1, CMD_TAKEOFF, FRAME_GLOBAL_RELATIVE_ALT,
              [0, 0, 0, None, round(base_lat, 9), round(base_lon, 9), alt_m], alt_m),
        _item(2, CMD_WAYPOINT, FRAME_GLOBAL_RELATIVE_ALT,
              [0, 0, 0, None, round(float(centre[0]), 9), round(float(centre[1]), 9), alt_m],
              alt_m),
        _item(3, CMD_RTL, FRAME_MISSION, [0, 0, 0, 0, 0, 0, 0], 0),
    ]  # fmt: skip
    return {
        "fileType": "Plan",
        "version": 1,
        "groundStation": "uavfleet",
        "mission": {
            "version": 2,
            "firmwareType": AUTOPILOT_ARDUPILOT,
            "vehicleType": TYPE_QUADROTOR,
            "cruiseSpeed": 5,
            "hoverSpeed": 5,
            "globalPlanAltitudeMode": ALTITUDE_RELATIVE,
            "plannedHomePosition": [round(base_lat, 9), round(base_lon, 9), home_amsl_m],
            "items": items,
        },
        "geoFence": {
            "version": 2,
            "circles": [],
            "polygons": [
                {"version": 1, "inclusion": True, "polygon": _points(fence.inclusion)},
                *(
                    {"version": 1, "inclusion": False, "polygon": _points(ring)}
                    for ring in fence.exclusions
                ),
            ],
        },
        "rallyPoints": {
            "version": 2,
            "points": [[round(base_lat, 9), round(base_lon, 9), alt_m]],
        },
    }


@dataclass(frozen=True, slots=True)
class Plan:
    """What a ``.plan`` file says, read back."""

    fence: Fence
    rally: tuple[tuple[float, float, float], ...]
    commands: tuple[int, ...]
    home: tuple[float, float, float]


def _need(data: Any, key: str, kind: type | tuple[type, ...], where: str) -> Any:
    if not isinstance(data, Mapping) or not isinstance(data.get(key), kind):
        raise PlanError(f"{where}: {key!r} is missing or not a {getattr(kind, '__name__', kind)}")
    return data[key]


def _ring(value: Any, where: str) -> tuple[LatLon, ...]:
    if not isinstance(value, list) or len(value) < 3:
        raise PlanError(f"{where}: a polygon needs at least 3 [lat, lon] vertices")
    try:
        return tuple((float(lat), float(lon)) for lat, lon in value)
    except (TypeError, ValueError):
        raise PlanError(f"{where}: vertices must be [lat, lon] numbers") from None


def read_plan(text: str, where: str = "plan") -> Plan:
    """Parse a ``.plan`` document (QGC's, versions as above); raises :class:`PlanError`."""
    try:
        data = json.loads(text)
    except json.JSONDecodeError as exc:
        raise PlanError(f"{where} is not JSON: {exc.msg} (line {exc.lineno})") from None
    if _need(data, "fileType", str, where) != "Plan" or _need(data, "version", int, where) != 1:
        raise PlanError(f"{where}: not a version 1 QGroundControl Plan file")
    mission = _need(data, "mission", dict, where)
    fence = _need(data, "geoFence", dict, where)
    rally = _need(data, "rallyPoints", dict, where)
    for name, part in (("mission", mission), ("geoFence", fence), ("rallyPoints", rally)):
        if part.get("version") != 2:
            raise PlanError(f"{where}: {name} version {part.get('version')!r}, expected 2")
    inclusion: tuple[LatLon, ...] | None = None
    exclusions = []
    for i, polygon in enumerate(_need(fence, "polygons", list, where)):
        ring = _ring(_need(polygon, "polygon", list, f"{where} polygon {i}"), f"{where}")
        if _need(polygon, "inclusion", bool, f"{where} polygon {i}"):
            if inclusion is not None:
                raise PlanError(f"{where}: more than one inclusion polygon")
            inclusion = ring
        else:
            exclusions.append(ring)
    if inclusion is None:
        raise PlanError(f"{where}: no inclusion polygon (the area)")
    items = _need(mission, "items", list, where)
    commands = tuple(int(_need(item, "command", int, f"{where} item")) for item in items)
    home = tuple(float(v) for v in _need(mission, "plannedHomePosition", list, where))
    points = tuple(tuple(float(v) for v in p) for p in _need(rally, "points", list, where))
    return Plan(Fence(inclusion, tuple(exclusions)), points, commands, home)  # type: ignore[arg-type]
