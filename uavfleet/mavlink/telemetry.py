"""What the facade reports about a vehicle: plain frozen dataclasses, no pymavlink types."""

from __future__ import annotations

from dataclasses import dataclass
from enum import IntEnum
from typing import NamedTuple


class LandedState(IntEnum):
    """MAV_LANDED_STATE, from EXTENDED_SYS_STATE."""

    UNDEFINED = 0
    ON_GROUND = 1
    IN_AIR = 2
    TAKEOFF = 3
    LANDING = 4


class GpsFix(IntEnum):
    """GPS_FIX_TYPE, from GPS_RAW_INT (3 and above is a usable 3D fix)."""

    NO_GPS = 0
    NO_FIX = 1
    FIX_2D = 2
    FIX_3D = 3
    DGPS = 4
    RTK_FLOAT = 5
    RTK_FIXED = 6
    STATIC = 7
    PPP = 8


class Home(NamedTuple):
    """The home (launch) point, WGS84, altitude above mean sea level; unpacks as a tuple."""

    lat_deg: float
    lon_deg: float
    alt_amsl_m: float


@dataclass(frozen=True, slots=True)
class Position:
    """One GLOBAL_POSITION_INT, in degrees and metres. ``time_s`` is our monotonic receive time."""

    lat_deg: float
    lon_deg: float
    alt_rel_m: float
    alt_amsl_m: float
    heading_deg: float
    time_s: float


@dataclass(frozen=True, slots=True)
class Battery:
    """The battery as SYS_STATUS/BATTERY_STATUS report it (remaining -1 when unknown)."""

    remaining_pct: float
    voltage_v: float
    time_s: float


@dataclass(frozen=True, slots=True)
class ProximityScan:
    """One OBSTACLE_DISTANCE, turned north-aligned: ``ranges_m[i]`` is the distance to the
    nearest obstacle along the bearing ``offset_deg + i * increment_deg`` (clockwise from
    north); ``inf`` where nothing lies within ``max_m``, ``nan`` where the sector is unused.
    ``time_s`` is our monotonic receive time."""

    ranges_m: tuple[float, ...]
    increment_deg: float
    offset_deg: float
    max_m: float
    time_s: float


@dataclass(frozen=True, slots=True)
class Telemetry:
    """The latest known state of one vehicle (a snapshot: read ``vehicle.telemetry`` again).

    ``last_heartbeat_s`` is on the ``time.monotonic()`` clock; 0.0 until a heartbeat arrives."""

    lat_deg: float = 0.0
    lon_deg: float = 0.0
    alt_rel_m: float = 0.0
    alt_amsl_m: float = 0.0
    heading_deg: float = 0.0
    groundspeed_m_s: float = 0.0
    battery_remaining_pct: float = -1.0
    voltage_v: float = 0.0
    mode: str = "UNKNOWN"
    armed: bool = False
    landed_state: LandedState = LandedState.UNDEFINED
    gps_fix: GpsFix = GpsFix.NO_GPS
    satellites: int = 0
    home: Home | None = None
    last_heartbeat_s: float = 0.0
    position_s: float = 0.0
    """``time.monotonic()`` of the last GLOBAL_POSITION_INT; 0.0 until one arrives (until then
    ``lat_deg``/``lon_deg`` are placeholders, not a position)"""
    system_status: int = 0
    autopilot: int = 0
    sysid: int = 0
    proximity: ProximityScan | None = None
    """The latest proximity reading (None: the vehicle reports no proximity sensor)."""
    status_text: str = ""
    """The latest STATUSTEXT (a refused or halted move, a failsafe, a pre-arm failure)."""
