"""The simulated ArduCopter itself: modes, arming, take-off, landing, RTL, failsafes, physics.

No I/O and no MAVLink framing: :class:`Copter` is told what to do (``arm``, ``takeoff``,
``change_mode``, ``reposition``, ``follow``) and answers with a MAV_RESULT code, as the autopilot
would in its COMMAND_ACK. It speaks through two callbacks: ``say(severity, text)`` (a STATUSTEXT)
and ``changed()`` (mode or arming changed, so a HEARTBEAT goes out at once).
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable
from typing import Any

from sim.mock_vehicle.config import MockState, MockVehicleConfig
from sim.mock_vehicle.fence import BREACH_NONE, Geofence
from sim.mock_vehicle.kinematics import MAX_STEP_S, BatteryModel, PointMass
from sim.mock_vehicle.proximity import Surroundings
from uavfleet.mavlink.link import dialect
from uavfleet.mavlink.local_frame import LocalFrame
from uavfleet.mavlink.modes import ARDUCOPTER_MODES, ARDUCOPTER_NAMES

log = logging.getLogger(__name__)

M: Any = dialect  # MAVLink constants (pymavlink is untyped)

#: MAV_RESULT codes as plain ints (pymavlink's constants are untyped).
RESULT_ACCEPTED: int = M.MAV_RESULT_ACCEPTED
RESULT_DENIED: int = M.MAV_RESULT_DENIED
RESULT_FAILED: int = M.MAV_RESULT_FAILED
RESULT_UNSUPPORTED: int = M.MAV_RESULT_UNSUPPORTED

GUIDED, LOITER, RTL, LAND = (ARDUCOPTER_MODES[n] for n in ("GUIDED", "LOITER", "RTL", "LAND"))
#: Modes the mock flies; the hold modes just hold position (there is no pilot stick).
SUPPORTED_MODES = {
    ARDUCOPTER_MODES[n]
    for n in ("STABILIZE", "ALT_HOLD", "GUIDED", "LOITER", "RTL", "LAND", "POSHOLD", "BRAKE")
}
GPS_MODES = {ARDUCOPTER_MODES[n] for n in ("GUIDED", "LOITER", "RTL", "POSHOLD", "BRAKE")}
_ARMABLE_MODES = SUPPORTED_MODES - {RTL, LAND}
#: The fastest horizontal speed a command may ask for (m/s).
MAX_SPEED_M_S = 30.0


class Copter:
    """Ground truth of one vehicle in its local east/north/up frame around home.

    Its attributes are read by the telemetry encoders; only its own methods change them (and the
    parameter handlers, which set ``speed_m_s`` and ``rtl_alt_m`` as ArduCopter's WPNAV_SPEED and
    RTL_ALT do).
    """

    def __init__(
        self,
        config: MockVehicleConfig,
        *,
        say: Callable[[int, str], None],
        changed: Callable[[], None],
    ) -> None:
        self.config = config
        self._say = say
        self._changed = changed
        self.frame = LocalFrame(config.home[0], config.home[1])
        self.body = PointMass()
        self.battery = BatteryModel(
            remaining_pct=config.battery_start_pct,
            drain_pct_per_s=config.battery_drain_pct_per_s,
            drain_pct_per_m=config.battery_drain_pct_per_m,
        )
        self.mode = ARDUCOPTER_MODES["STABILIZE"]
        self.armed = False
        self.speed_m_s = config.cruise_speed_m_s
        self.rtl_alt_m = config.rtl_alt_m
        self.taking_off = False
        self.failsafe = False
        self.gps_ok = True
        self.crashed = False
        self.yaw_rad = 0.0
        self.sim_t = 0.0
        """Simulated seconds up to which the state is integrated."""
        self._target: tuple[float, float, float] | None = None  # GUIDED / hold target, ENU m
        self._was_airborne = False
        self._rtl_phase = "climb"
        self.surroundings = (
            None
            if config.obstacles is None
            else Surroundings(config.obstacles, self.frame, config.proximity_range_m)
        )
        """The proximity sensor's world and the collision guard's (None: no sensor)."""
        self.guard_stops = 0
        self._refused: tuple[float, float] | None = None  # the last target the guard refused
        self._halted = False  # stopped by the guard since the last accepted target
        self.fence = Geofence()
        """The geofence the autopilot holds and enforces (uploaded, enabled by the agent)."""

    # ------------------------------------------------------------------------ derived state
    @property
    def landing(self) -> bool:
        return self.mode == LAND or (self.mode == RTL and self._rtl_phase == "land")

    @property
    def landed(self) -> bool:
        return self.body.up_m <= 0.01 and not self.taking_off

    def latlon(self) -> tuple[float, float]:
        return self.frame.to_latlon(self.body.east_m, self.body.north_m)

    def arming_problem(self) -> str | None:
        """Why arming would be refused now (ArduCopter's pre-arm message), or None."""
        if not self.gps_ok:
            return "PreArm: GPS 1: Bad fix"
        if self._battery_low():
            return "PreArm: Battery below minimum"
        if self.mode not in _ARMABLE_MODES:
            return "Arm: Mode not armable"
        return None

    def snapshot(self) -> MockState:
        lat, lon = self.latlon()
        return MockState(
            sim_time_s=self.sim_t,
            mode=ARDUCOPTER_NAMES.get(self.mode, str(self.mode)),
            armed=self.armed,
            lat_deg=lat,
            lon_deg=lon,
            alt_rel_m=self.body.up_m,
            speed_m_s=self.body.speed_m_s,
            battery_pct=self.battery.remaining_pct,
            landed=self.landed,
            gps_ok=self.gps_ok,
            failsafe=self.failsafe,
            crashed=self.crashed,
            guard_stops=self.guard_stops,
        )

    # ------------------------------------------------------------------------ time
    def advance(self, now: float) -> None:
        """Integrate physics and battery from the last step to ``now`` (simulated seconds)."""
        if now <= self.sim_t:
            return
        self._check_timed_faults(now)
        cfg = self.config
        remaining = now - self.sim_t
        steps = max(1, math.ceil(remaining / MAX_STEP_S))
        dt = remaining / steps
        for _ in range(steps):
            if not self.armed:
                if self.body.up_m > 0.0:  # force-disarmed in the air: it falls
                    self.body.stop_on_ground()
                continue
            target = self._current_target()
            before = (self.body.east_m, self.body.north_m)
            descent = cfg.land_speed_m_s if self.landing else cfg.descent_rate_m_s
            flown = self.body.step(
                dt,
                target,
                speed_m_s=self.speed_m_s,
                climb_m_s=cfg.climb_rate_m_s,
                descent_m_s=descent,
                accel_m_s2=cfg.accel_m_s2,
            )
            self._guard_step(before)
            self.battery.drain(dt, flown, self.armed)
            self._after_step(target)
        self.sim_t = now
        if self.body.speed_m_s > 0.5:
            self.yaw_rad = math.atan2(self.body.ve, self.body.vn)
        self._check_battery()
        self._check_fence()

    def _current_target(self) -> tuple[float, float, float]:
        b = self.body
        if self.mode == RTL:
            if self._rtl_phase == "climb":
                return (b.east_m, b.north_m, max(self.rtl_alt_m, b.up_m))
            if self._rtl_phase == "return":
                return (0.0, 0.0, max(self.rtl_alt_m, b.up_m))
            return (0.0, 0.0, 0.0)
        if self.mode == LAND:
            return (b.east_m, b.north_m, 0.0)
        if self._target is None:
            self._target = (b.east_m, b.north_m, b.up_m)
        return self._target

    def _after_step(self, target: tuple[float, float, float]) -> None:
        b = self.body
        if self.taking_off and b.up_m >= target[2] - 0.1:
            self.taking_off = False
        if self.mode == RTL:
            if self._rtl_phase == "climb" and b.up_m >= target[2] - 0.1:
                self._rtl_phase = "return"
            elif self._rtl_phase == "return" and math.hypot(b.east_m, b.north_m) < 0.5:
                self._rtl_phase = "land"
        if self.armed and b.up_m <= 0.0 and not self.taking_off:
            # Touchdown: in LAND, RTL or a GUIDED target on the ground, the land detector disarms.
            if self.landing or (
                self.mode == GUIDED and target[2] <= 0.0 and b.vu <= 0.0 and self._was_airborne
            ):
                self._disarm("landed")
        if b.up_m > 0.5:
            self._was_airborne = True

    def _check_timed_faults(self, now: float) -> None:
        faults = self.config.faults
        if faults.crash_at is not None and now >= faults.crash_at and not self.crashed:
            self.crashed = True
            log.info("mock vehicle crashed (silent)", extra={"event": {"sysid": self.config.sysid}})
        gps_ok = not faults.gps_lost(now)
        if gps_ok != self.gps_ok:
            self.gps_ok = gps_ok
            if not gps_ok:
                self._say(M.MAV_SEVERITY_CRITICAL, "GPS lost")
                if self.armed and not self.landed and self.mode in GPS_MODES:
                    self._say(M.MAV_SEVERITY_CRITICAL, "EKF Failsafe: changed to LAND Mode")
                    self._set_mode(LAND)
            else:
                self._say(M.MAV_SEVERITY_INFO, "GPS: 3D fix")

    def _battery_low(self) -> bool:
        at = self.config.faults.battery_failsafe_at
        return self.battery.remaining_pct <= self.config.battery_failsafe_pct or (
            at is not None and self.sim_t >= at
        )

    def _check_battery(self) -> None:
        if self.failsafe or not self.armed or not self._battery_low():
            return
        self.failsafe = True
        if self.landed:
            self._say(M.MAV_SEVERITY_CRITICAL, "Battery failsafe: disarming")
            self._disarm("battery failsafe")
        elif self.mode not in (RTL, LAND):
            self._say(M.MAV_SEVERITY_CRITICAL, "Battery failsafe: changed to RTL Mode")
            self._set_mode(RTL)

    def _check_fence(self) -> None:
        """A breach while flying: RTL (FENCE_ACTION 1), once per breach; back inside clears it."""
        fence, b = self.fence, self.body
        if not fence.enabled or not self.armed or self.landed:
            fence.breached = False
            return
        kind = fence.breach(b.east_m, b.north_m, b.up_m)
        if kind == BREACH_NONE:
            fence.breached = False
            return
        if fence.breached:
            return
        fence.breached, fence.breach_type = True, kind
        fence.breach_count += 1
        fence.breach_time_ms = int(self.sim_t * 1000)
        if self.mode not in (RTL, LAND):
            self._say(M.MAV_SEVERITY_CRITICAL, "Fence breached: changed to RTL Mode")
            self._set_mode(RTL)

    # ------------------------------------------------------------------------ commands
    def arm(self, arm: bool, force: bool) -> int:
        if arm:
            if self.armed:
                return RESULT_ACCEPTED
            problem = self.arming_problem()
            if problem is not None and not force:
                self._say(M.MAV_SEVERITY_CRITICAL, problem)
                return RESULT_FAILED
            self.armed = True
            self.failsafe = False
            self._target = (self.body.east_m, self.body.north_m, 0.0)
            self._say(M.MAV_SEVERITY_INFO, "Arming motors")
            self._changed()
            return RESULT_ACCEPTED
        if not self.armed:
            return RESULT_ACCEPTED
        if not self.landed and not force:
            self._say(M.MAV_SEVERITY_CRITICAL, "Disarm: vehicle is flying")
            return RESULT_FAILED
        self._disarm("forced" if force else "command")
        return RESULT_ACCEPTED

    def takeoff(self, alt_m: float) -> int:
        if not self.armed or self.mode != GUIDED or not self.landed or not alt_m > 0:
            why = (
                "not armed"
                if not self.armed
                else "not in GUIDED"
                if self.mode != GUIDED
                else ("already flying" if not self.landed else "bad altitude")
            )
            self._say(M.MAV_SEVERITY_WARNING, f"Takeoff refused: {why}")
            return RESULT_FAILED
        self._target = (self.body.east_m, self.body.north_m, float(alt_m))
        self.taking_off = True
        return RESULT_ACCEPTED

    def change_mode(self, mode: int) -> int:
        if mode not in SUPPORTED_MODES:
            return RESULT_FAILED
        if mode in GPS_MODES and not self.gps_ok:
            self._say(M.MAV_SEVERITY_WARNING, "Mode change failed: requires position")
            return RESULT_FAILED
        if mode != self.mode:
            self._set_mode(mode)
        return RESULT_ACCEPTED

    def set_speed(self, speed_m_s: float) -> None:
        self.speed_m_s = min(speed_m_s, MAX_SPEED_M_S)

    def reposition(
        self,
        lat_deg: float,
        lon_deg: float,
        alt_rel_m: float | None,
        *,
        speed_m_s: float,
        may_change_mode: bool,
    ) -> int:
        """DO_REPOSITION: fly there in GUIDED (switching to it if allowed); ``alt_rel_m`` None
        keeps the altitude, ``speed_m_s`` <= 0 the speed."""
        if not self.armed or self.landed or not self.gps_ok:
            return RESULT_FAILED
        if self.mode != GUIDED:
            if not may_change_mode:
                return RESULT_DENIED
            self._set_mode(GUIDED)
        if speed_m_s > 0:
            self.set_speed(speed_m_s)
        alt = self.body.up_m if alt_rel_m is None else alt_rel_m
        return RESULT_ACCEPTED if self._fly_to(lat_deg, lon_deg, alt) else RESULT_DENIED

    def follow(self, lat_deg: float, lon_deg: float, alt_rel_m: float) -> None:
        """A position target: ArduCopter follows it only in GUIDED, armed and airborne."""
        if self.mode != GUIDED or not self.armed or self.landed or not self.gps_ok:
            return
        self._fly_to(lat_deg, lon_deg, alt_rel_m)

    def _fly_to(self, lat_deg: float, lon_deg: float, alt_rel_m: float) -> bool:
        east, north = self.frame.to_en(lat_deg, lon_deg)
        here = (self.body.east_m, self.body.north_m)
        if self.surroundings is not None and self.surroundings.path_blocked(here, (east, north)):
            if self._refused != (east, north):  # a re-sent target is one refusal
                self._refused = (east, north)
                self.guard_stops += 1
                self._say(M.MAV_SEVERITY_WARNING, "Avoid: obstacle in path, move refused")
            return False
        self._refused, self._halted = None, False
        self._target = (east, north, max(0.0, alt_rel_m))
        self.taking_off = False
        return True

    def _guard_step(self, before: tuple[float, float]) -> None:
        """The collision guard in flight: a step that ends in an obstacle is undone and the
        vehicle holds where it was (in RTL too: ArduPilot's avoidance stops, it does not
        steer). Reported once per halt, not once per step."""
        b = self.body
        if self.surroundings is None or b.up_m <= 0.0:
            return
        if not self.surroundings.inside((b.east_m, b.north_m))[0]:
            return
        b.east_m, b.north_m = before
        b.ve = b.vn = b.ae = b.an = 0.0
        if self.mode != RTL:
            self._target = (b.east_m, b.north_m, self._current_target()[2])
        if not self._halted:
            self._halted = True
            self.guard_stops += 1
            self._say(M.MAV_SEVERITY_WARNING, "Avoid: obstacle ahead, stopped")

    # ------------------------------------------------------------------------ state changes
    def _set_mode(self, mode: int) -> None:
        b = self.body
        self.mode = mode
        self._target = (b.east_m, b.north_m, b.up_m)  # every mode starts by holding position
        if mode == RTL:
            self._rtl_phase = "climb"
        self.taking_off = False
        self._changed()

    def _disarm(self, why: str) -> None:
        self.armed = False
        self.taking_off = False
        self._was_airborne = False
        if self.body.up_m <= 0.0:
            self.body.stop_on_ground()
        self._say(M.MAV_SEVERITY_INFO, f"Disarming motors ({why})")
        self._changed()
