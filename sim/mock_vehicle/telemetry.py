"""What the mock vehicle says unasked: one encoder per streamed message, and the stream schedule.

An encoder turns the :class:`~sim.mock_vehicle.copter.Copter`'s ground truth into one MAVLink
message, in the units and flags ArduCopter uses. :class:`Streams` keeps each message's interval
(simulated seconds; SET_MESSAGE_INTERVAL changes it) and when it is next due.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

from sim.mock_vehicle.config import DEFAULT_RATES_HZ
from sim.mock_vehicle.copter import GUIDED, RESULT_ACCEPTED, RESULT_FAILED, Copter
from sim.mock_vehicle.kinematics import GRAVITY_M_S2
from uavfleet.mavlink.link import Message, dialect

M: Any = dialect  # MAVLink constants (pymavlink is untyped)

#: Builds one message from the copter's state with a pymavlink ``MAVLink`` codec (``link.mav``).
Encoder = Callable[[Copter, Any], Message]

_SENSORS = (
    M.MAV_SYS_STATUS_SENSOR_3D_GYRO
    | M.MAV_SYS_STATUS_SENSOR_3D_ACCEL
    | M.MAV_SYS_STATUS_SENSOR_3D_MAG
    | M.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE
    | M.MAV_SYS_STATUS_SENSOR_GPS
    | M.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS
    | M.MAV_SYS_STATUS_AHRS
    | M.MAV_SYS_STATUS_SENSOR_BATTERY
    | M.MAV_SYS_STATUS_GEOFENCE
    | M.MAV_SYS_STATUS_PREARM_CHECK
)
_CAPABILITIES = (
    M.MAV_PROTOCOL_CAPABILITY_MAVLINK2
    | M.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
    | M.MAV_PROTOCOL_CAPABILITY_MISSION_INT
    | M.MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT
    | M.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_GLOBAL_INT
)
#: ArduCopter 4.5.0 official (major << 24 | minor << 16 | patch << 8 | FIRMWARE_VERSION_TYPE).
_FLIGHT_SW_VERSION = (4 << 24) | (5 << 16) | (0 << 8) | 255


def _boot_ms(c: Copter) -> int:
    return int(c.sim_t * 1000) & 0xFFFFFFFF


def _latlon_int(c: Copter) -> tuple[int, int]:
    lat, lon = c.latlon()
    return round(lat * 1e7), round(lon * 1e7)


def _heading_cdeg(c: Copter) -> int:
    return round(math.degrees(c.yaw_rad) % 360.0 * 100) % 36000


def encode_heartbeat(c: Copter, mav: Any) -> Message:
    base = M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | M.MAV_MODE_FLAG_STABILIZE_ENABLED
    if c.mode == GUIDED:
        base |= M.MAV_MODE_FLAG_GUIDED_ENABLED
    if c.armed:
        base |= M.MAV_MODE_FLAG_SAFETY_ARMED
    status = M.MAV_STATE_ACTIVE if c.armed else M.MAV_STATE_STANDBY
    if c.failsafe and c.armed:
        status = M.MAV_STATE_CRITICAL
    return mav.heartbeat_encode(
        M.MAV_TYPE_QUADROTOR, M.MAV_AUTOPILOT_ARDUPILOTMEGA, base, c.mode, status
    )


def encode_global_position(c: Copter, mav: Any) -> Message:
    lat, lon = _latlon_int(c)
    b = c.body
    return mav.global_position_int_encode(
        _boot_ms(c),
        lat,
        lon,
        round((c.config.home[2] + b.up_m) * 1000),
        round(b.up_m * 1000),
        round(b.vn * 100),
        round(b.ve * 100),
        round(-b.vu * 100),
        _heading_cdeg(c),
    )


def encode_attitude(c: Copter, mav: Any) -> Message:
    b = c.body
    cos, sin = math.cos(c.yaw_rad), math.sin(c.yaw_rad)
    a_fwd = b.an * cos + b.ae * sin
    a_right = b.ae * cos - b.an * sin
    pitch = -math.atan2(a_fwd, GRAVITY_M_S2)
    roll = math.atan2(a_right, GRAVITY_M_S2)
    yaw = (c.yaw_rad + math.pi) % (2 * math.pi) - math.pi
    return mav.attitude_encode(_boot_ms(c), roll, pitch, yaw, 0.0, 0.0, 0.0)


def encode_vfr_hud(c: Copter, mav: Any) -> Message:
    b = c.body
    throttle = 0 if not c.armed else int(min(100, max(0, 45 + 10 * b.vu)))
    return mav.vfr_hud_encode(
        b.speed_m_s,
        b.speed_m_s,
        _heading_cdeg(c) // 100,
        throttle,
        c.config.home[2] + b.up_m,
        b.vu,
    )


def encode_sys_status(c: Copter, mav: Any) -> Message:
    health = _SENSORS
    if not c.gps_ok:
        health &= ~M.MAV_SYS_STATUS_SENSOR_GPS
    if c.arming_problem() is not None:
        health &= ~M.MAV_SYS_STATUS_PREARM_CHECK
    enabled = _SENSORS if c.fence.enabled else _SENSORS & ~M.MAV_SYS_STATUS_GEOFENCE
    if c.fence.breached:
        health &= ~M.MAV_SYS_STATUS_GEOFENCE
    return mav.sys_status_encode(
        _SENSORS,
        enabled,
        health,
        200,
        round(c.battery.voltage_v * 1000),
        round(_current_a(c) * 100),
        round(c.battery.remaining_pct),
        0,
        0,
        0,
        0,
        0,
        0,
    )


def _current_a(c: Copter) -> float:
    return 1.0 if not c.armed else 12.0 + 2.0 * c.body.speed_m_s


def encode_gps_raw(c: Copter, mav: Any) -> Message:
    lat, lon = _latlon_int(c)
    b = c.body
    fix = M.GPS_FIX_TYPE_3D_FIX if c.gps_ok else M.GPS_FIX_TYPE_NO_FIX
    sats = 12 if c.gps_ok else 0
    cog = round(math.degrees(math.atan2(b.ve, b.vn)) % 360.0 * 100) % 36000
    return mav.gps_raw_int_encode(
        int(c.sim_t * 1e6),
        fix,
        lat,
        lon,
        round((c.config.home[2] + b.up_m) * 1000),
        80 if c.gps_ok else 9999,
        120 if c.gps_ok else 9999,
        round(b.speed_m_s * 100),
        cog,
        sats,
    )


def encode_battery_status(c: Copter, mav: Any) -> Message:
    cell_mv = round(c.battery.voltage_v / 4 * 1000)
    voltages = [cell_mv] * 4 + [65535] * 6
    return mav.battery_status_encode(
        0,
        M.MAV_BATTERY_FUNCTION_ALL,
        M.MAV_BATTERY_TYPE_LIPO,
        32767,
        voltages,
        round(_current_a(c) * 100),
        round(c.battery.consumed_mah),
        -1,
        round(c.battery.remaining_pct),
    )


def encode_home(c: Copter, mav: Any) -> Message:
    lat, lon, alt = c.config.home
    return mav.home_position_encode(
        round(lat * 1e7),
        round(lon * 1e7),
        round(alt * 1000),
        0.0,
        0.0,
        0.0,
        [1.0, 0.0, 0.0, 0.0],
        0.0,
        0.0,
        0.0,
        int(c.sim_t * 1e6),
    )


def encode_extended(c: Copter, mav: Any) -> Message:
    if c.landed:
        state = M.MAV_LANDED_STATE_ON_GROUND
    elif c.taking_off:
        state = M.MAV_LANDED_STATE_TAKEOFF
    elif c.landing:
        state = M.MAV_LANDED_STATE_LANDING
    else:
        state = M.MAV_LANDED_STATE_IN_AIR
    return mav.extended_sys_state_encode(M.MAV_VTOL_STATE_UNDEFINED, state)


def encode_autopilot_version(c: Copter, mav: Any) -> Message:
    return mav.autopilot_version_encode(
        _CAPABILITIES,
        _FLIGHT_SW_VERSION,
        0,
        0,
        0,
        [0] * 8,
        [0] * 8,
        [0] * 8,
        0x1209,
        0x5740,
        0x4D4F434B00000000 | c.config.sysid,
    )


def encode_obstacle_distance(c: Copter, mav: Any) -> Message:
    """The proximity sensor's reading where the vehicle is (only with a sensor)."""
    assert c.surroundings is not None
    return c.surroundings.encode(mav, int(c.sim_t * 1e6), c.body.east_m, c.body.north_m)


def encode_fence_status(c: Copter, mav: Any) -> Message:
    f = c.fence
    return mav.fence_status_encode(
        int(f.breached), f.breach_count, f.breach_type, f.breach_time_ms & 0xFFFFFFFF
    )


ENCODERS: dict[int, Encoder] = {
    M.MAVLINK_MSG_ID_HEARTBEAT: encode_heartbeat,
    M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: encode_global_position,
    M.MAVLINK_MSG_ID_ATTITUDE: encode_attitude,
    M.MAVLINK_MSG_ID_VFR_HUD: encode_vfr_hud,
    M.MAVLINK_MSG_ID_SYS_STATUS: encode_sys_status,
    M.MAVLINK_MSG_ID_GPS_RAW_INT: encode_gps_raw,
    M.MAVLINK_MSG_ID_BATTERY_STATUS: encode_battery_status,
    M.MAVLINK_MSG_ID_HOME_POSITION: encode_home,
    M.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: encode_extended,
    M.MAVLINK_MSG_ID_FENCE_STATUS: encode_fence_status,
    M.MAVLINK_MSG_ID_AUTOPILOT_VERSION: encode_autopilot_version,
    M.MAVLINK_MSG_ID_OBSTACLE_DISTANCE: encode_obstacle_distance,
}


class Streams:
    """Each streamed message's interval (simulated s, None: off) and when it is next due."""

    def __init__(self, rates_hz: dict[str, float]) -> None:
        self._intervals: dict[int, float | None] = {}
        for name, hz in rates_hz.items():
            msg_id = getattr(M, f"MAVLINK_MSG_ID_{name}")
            self._intervals[msg_id] = 1.0 / hz if hz > 0 else None
        self._next_due = {mid: 0.0 for mid, iv in self._intervals.items() if iv is not None}

    def next_due(self, default: float) -> float:
        """When the next message is due (``default`` when nothing streams)."""
        return min(self._next_due.values(), default=default)

    def due(self, now: float) -> list[int]:
        """The messages due at ``now``, each rescheduled one interval on."""
        out = []
        for msg_id, due in list(self._next_due.items()):
            if now >= due:
                interval = self._intervals.get(msg_id)
                if interval is None:
                    del self._next_due[msg_id]
                    continue
                out.append(msg_id)
                # Catch up without bursts: the next one is one interval from now if we fell behind.
                nxt = due + interval
                self._next_due[msg_id] = nxt if nxt > now else now + interval
        return out

    def set_interval(self, msg_id: int, interval_us: float, now: float) -> int:
        """MAV_CMD_SET_MESSAGE_INTERVAL: -1 stops a stream, 0 restores its default rate."""
        if msg_id not in ENCODERS or msg_id == M.MAVLINK_MSG_ID_AUTOPILOT_VERSION:
            return RESULT_FAILED
        if interval_us < 0:
            self._intervals[msg_id] = None
            self._next_due.pop(msg_id, None)
            return RESULT_ACCEPTED
        if interval_us == 0:
            name = M.mavlink_map[msg_id].msgname
            hz = DEFAULT_RATES_HZ.get(name, 0.0)
            interval = 1.0 / hz if hz > 0 else None
        else:
            interval = max(interval_us / 1e6, 0.001)
        self._intervals[msg_id] = interval
        if interval is None:
            self._next_due.pop(msg_id, None)
        else:
            self._next_due[msg_id] = now
        return RESULT_ACCEPTED
