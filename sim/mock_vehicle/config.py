"""What a mock vehicle is told (:class:`MockVehicleConfig`) and what it reports as ground truth
(:class:`MockState`)."""

from __future__ import annotations

from dataclasses import dataclass, field

from sim.mock_vehicle.errors import MockVehicleError
from sim.mock_vehicle.faults import Faults
from sim.mock_vehicle.proximity import LonLatPolygon
from uavfleet.mavlink.endpoint import Endpoint
from uavfleet.mavlink.errors import MavlinkError

#: ArduPilot's SITL home at Canberra Model Aircraft Club, the default everyone recognizes.
DEFAULT_HOME = (-35.363261, 149.165230, 584.0)
#: Fastest simulated clock. Each wall second integrates ``time_scale / MAX_STEP_S`` physics
#: steps (20,000 at 1000x), done inside one turn of the event loop: far beyond, one turn never
#: ends, and the vehicle goes silent and deaf even to SIGTERM (1e300 did).
MAX_TIME_SCALE = 1000.0

#: Default stream rates in simulated Hz (ArduPilot-like SRn defaults for a companion link).
DEFAULT_RATES_HZ: dict[str, float] = {
    "HEARTBEAT": 1.0,
    "GLOBAL_POSITION_INT": 10.0,
    "ATTITUDE": 10.0,
    "VFR_HUD": 10.0,
    "SYS_STATUS": 1.0,
    "GPS_RAW_INT": 2.0,
    "BATTERY_STATUS": 1.0,
    "EXTENDED_SYS_STATE": 1.0,
    "FENCE_STATUS": 1.0,
    "HOME_POSITION": 0.2,
    "OBSTACLE_DISTANCE": 10.0,  # only with a proximity sensor (``obstacles``)
}


@dataclass(frozen=True, slots=True)
class MockVehicleConfig:
    """One mock vehicle. Exactly one of ``out`` (send to a ground station) or ``listen``."""

    sysid: int = 1
    home: tuple[float, float, float] = DEFAULT_HOME
    """Home latitude, longitude (degrees) and altitude above mean sea level (m)."""
    out: str | None = None
    """Where to send, e.g. ``udpout:127.0.0.1:14550`` (or ``tcp:HOST:PORT``)."""
    listen: str | None = None
    """Where to listen instead, e.g. ``udpin:127.0.0.1:14551`` or ``tcpin:127.0.0.1:5760``."""
    time_scale: float = 1.0
    """Simulated seconds per wall second."""
    cruise_speed_m_s: float = 5.0
    accel_m_s2: float = 3.0
    climb_rate_m_s: float = 2.5
    descent_rate_m_s: float = 1.5
    land_speed_m_s: float = 1.0
    rtl_alt_m: float = 15.0
    battery_start_pct: float = 100.0
    battery_drain_pct_per_s: float = 0.05
    """Drain while armed, percent per simulated second."""
    battery_drain_pct_per_m: float = 0.005
    """Drain per metre flown, percent."""
    battery_failsafe_pct: float = 20.0
    """Below this charge the vehicle switches to RTL (ArduCopter BATT_FS_LOW_ACT=2)."""
    rates_hz: dict[str, float] = field(default_factory=lambda: dict(DEFAULT_RATES_HZ))
    """Stream rates (simulated Hz) by message name; SET_MESSAGE_INTERVAL changes them live."""
    signing_key: bytes | None = None
    """MAVLink 2 signing: sign everything, ignore unsigned input."""
    faults: Faults = field(default_factory=Faults)
    seed: int | None = None
    """Seeds the packet-loss draws."""
    obstacles: tuple[LonLatPolygon, ...] | None = None
    """Obstacles the vehicle's proximity sensor sees and its collision guard keeps it out of
    (:mod:`sim.mock_vehicle.proximity`); None: no proximity sensor (no OBSTACLE_DISTANCE)."""
    proximity_range_m: float = 40.0
    """The sensor's range; it must reach the corners of the agents' sense window."""

    def __post_init__(self) -> None:
        if (self.out is None) == (self.listen is None):
            raise MockVehicleError(
                "give exactly one of out (udpout:/tcp:) or listen (udpin:/tcpin:)"
            )
        try:
            Endpoint.parse(self.out if self.out is not None else str(self.listen))
        except MavlinkError as exc:
            raise MockVehicleError(str(exc)) from None
        if not 1 <= self.sysid <= 254:
            raise MockVehicleError(f"sysid must be in 1..254, got {self.sysid}")
        lat, lon, _alt = self.home
        if not (-90.0 < lat < 90.0 and -180.0 <= lon <= 180.0):
            raise MockVehicleError(f"home {lat},{lon} is not a valid latitude,longitude")
        if not 0 < self.time_scale <= MAX_TIME_SCALE:
            raise MockVehicleError(
                f"time_scale must be in (0, {MAX_TIME_SCALE:g}], got {self.time_scale}"
            )
        for name in (
            "cruise_speed_m_s",
            "accel_m_s2",
            "climb_rate_m_s",
            "descent_rate_m_s",
            "land_speed_m_s",
            "rtl_alt_m",
        ):
            if not getattr(self, name) > 0:
                raise MockVehicleError(f"{name} must be > 0, got {getattr(self, name)}")
        if not 0 < self.battery_start_pct <= 100:
            raise MockVehicleError(
                f"battery_start_pct must be in (0, 100], got {self.battery_start_pct}"
            )
        if not 0 < self.proximity_range_m <= 655.0:
            raise MockVehicleError(
                f"proximity_range_m must be in (0, 655] m, got {self.proximity_range_m}"
            )
        unknown = set(self.rates_hz) - set(DEFAULT_RATES_HZ)
        if unknown:
            raise MockVehicleError(f"unknown stream(s) in rates_hz: {', '.join(sorted(unknown))}")

    @property
    def endpoint(self) -> Endpoint:
        return Endpoint.parse(self.out if self.out is not None else str(self.listen))


@dataclass(frozen=True, slots=True)
class MockState:
    """The mock's ground truth (for tests and logs), not what the link reports."""

    sim_time_s: float
    mode: str
    armed: bool
    lat_deg: float
    lon_deg: float
    alt_rel_m: float
    speed_m_s: float
    battery_pct: float
    landed: bool
    gps_ok: bool
    failsafe: bool
    crashed: bool
    guard_stops: int = 0
    """Moves the collision guard refused or halted."""
