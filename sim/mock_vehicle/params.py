"""Parameters: PARAM_REQUEST_LIST / _READ and PARAM_SET over ArduCopter-named values.

Live: RTL_ALT sets the return altitude, WPNAV_SPEED the cruise speed, FENCE_ENABLE and
FENCE_ALT_MAX the geofence (its action is RTL, FENCE_ACTION 1); SYSID_THISMAV and SIM_SPEEDUP are
read-only; the rest are stored and echoed, as a ground station expects.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from sim.mock_vehicle.config import MockVehicleConfig
from uavfleet.mavlink.link import Message, dialect

if TYPE_CHECKING:
    from sim.mock_vehicle.vehicle import Handler, MockVehicle

M: Any = dialect  # MAVLink constants (pymavlink is untyped)


def initial_params(cfg: MockVehicleConfig) -> dict[str, float]:
    """The parameters a ground station can read, ArduCopter's names and units (cm, cm/s)."""
    return {
        "SYSID_THISMAV": float(cfg.sysid),
        "SYSID_MYGCS": 255.0,
        "FRAME_CLASS": 1.0,
        "FRAME_TYPE": 1.0,
        "ARMING_CHECK": 1.0,
        "RTL_ALT": cfg.rtl_alt_m * 100.0,
        "WPNAV_SPEED": cfg.cruise_speed_m_s * 100.0,
        "WPNAV_ACCEL": cfg.accel_m_s2 * 100.0,
        "PILOT_SPEED_UP": cfg.climb_rate_m_s * 100.0,
        "WPNAV_SPEED_DN": cfg.descent_rate_m_s * 100.0,
        "LAND_SPEED": cfg.land_speed_m_s * 100.0,
        "BATT_CAPACITY": 5200.0,
        "BATT_FS_LOW_ACT": 2.0,
        "BATT_LOW_PCT": cfg.battery_failsafe_pct,
        "FS_EKF_ACTION": 1.0,
        "FENCE_ENABLE": 0.0,
        "FENCE_TYPE": 7.0,  # max altitude | circle | polygon
        "FENCE_ACTION": 1.0,  # RTL
        "FENCE_ALT_MAX": 100.0,
        "FENCE_MARGIN": 2.0,
        "SIM_SPEEDUP": cfg.time_scale,
    }


def _param_value(v: MockVehicle, name: str) -> Message:
    names = list(v.params)
    return v.link.mav.param_value_encode(
        name.encode(),
        v.params[name],
        M.MAV_PARAM_TYPE_REAL32,
        len(names),
        names.index(name),
    )


def on_param_request_list(v: MockVehicle, msg: Message) -> None:
    for name in v.params:
        v.emit(_param_value(v, name))


def on_param_request_read(v: MockVehicle, msg: Message) -> None:
    names = list(v.params)
    name = _param_name(msg.param_id)
    if msg.param_index >= 0:
        name = names[msg.param_index] if msg.param_index < len(names) else ""
    if name in v.params:
        v.emit(_param_value(v, name))


def on_param_set(v: MockVehicle, msg: Message) -> None:
    name = _param_name(msg.param_id)
    if name not in v.params or name in ("SYSID_THISMAV", "SIM_SPEEDUP"):
        if name in v.params:
            v.emit(_param_value(v, name))  # read-only: echo the unchanged value
        return
    value = float(msg.param_value)
    v.params[name] = value
    if name == "RTL_ALT":
        v.copter.rtl_alt_m = max(1.0, value / 100.0)
    elif name == "WPNAV_SPEED":
        v.copter.speed_m_s = max(0.1, value / 100.0)
    elif name == "FENCE_ENABLE":
        v.copter.fence.enabled = value >= 0.5
    elif name == "FENCE_ALT_MAX":
        v.copter.fence.alt_max_m = value
    v.emit(_param_value(v, name))


def _param_name(raw: Any) -> str:
    text = raw.decode(errors="replace") if isinstance(raw, bytes) else str(raw)
    return text.split("\x00", 1)[0]


HANDLERS: dict[str, Handler] = {
    "PARAM_REQUEST_LIST": on_param_request_list,
    "PARAM_REQUEST_READ": on_param_request_read,
    "PARAM_SET": on_param_set,
}
