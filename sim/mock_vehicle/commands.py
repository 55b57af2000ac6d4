"""The command side of the mock vehicle: COMMAND_LONG / COMMAND_INT, SET_MODE and position targets.

Every command gets a COMMAND_ACK (UNSUPPORTED for what the mock does not do); what a command does
to the vehicle is :class:`~sim.mock_vehicle.copter.Copter`'s business, this module only decodes
the MAVLink parameters and routes them.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

from sim.mock_vehicle.copter import LAND, RESULT_ACCEPTED, RESULT_FAILED, RESULT_UNSUPPORTED, RTL
from uavfleet.mavlink.link import Message, dialect

if TYPE_CHECKING:
    from sim.mock_vehicle.vehicle import Handler, MockVehicle

M: Any = dialect  # MAVLink constants (pymavlink is untyped)

#: param2 of ARM_DISARM that forces it (ArduPilot's magic number).
_FORCE_DISARM = 21196


def _ack(v: MockVehicle, msg: Message, command: int, result: int) -> None:
    v.emit(
        v.link.mav.command_ack_encode(
            command, result, 0, 0, msg.get_srcSystem(), msg.get_srcComponent()
        )
    )


def on_command_long(v: MockVehicle, msg: Message) -> None:
    params = (
        msg.param1,
        msg.param2,
        msg.param3,
        msg.param4,
        msg.param5,
        msg.param6,
        msg.param7,
    )
    v.counters["commands"] += 1
    result = execute(v, msg.command, params, frame=None)
    _ack(v, msg, msg.command, result)


def on_command_int(v: MockVehicle, msg: Message) -> None:
    params = (msg.param1, msg.param2, msg.param3, msg.param4, msg.x, msg.y, msg.z)
    v.counters["commands"] += 1
    result = execute(v, msg.command, params, frame=msg.frame)
    _ack(v, msg, msg.command, result)


def execute(v: MockVehicle, command: int, p: tuple[float, ...], *, frame: int | None) -> int:
    """Execute one command; returns the MAV_RESULT for its ACK."""
    if command == M.MAV_CMD_COMPONENT_ARM_DISARM:
        return v.copter.arm(p[0] > 0.5, int(p[1]) == _FORCE_DISARM)
    if command == M.MAV_CMD_NAV_TAKEOFF:
        return v.copter.takeoff(p[6])
    if command == M.MAV_CMD_NAV_LAND:
        return v.copter.change_mode(LAND)
    if command == M.MAV_CMD_NAV_RETURN_TO_LAUNCH:
        return v.copter.change_mode(RTL)
    if command == M.MAV_CMD_DO_SET_MODE:
        if not int(p[0]) & M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
            return RESULT_UNSUPPORTED
        return v.copter.change_mode(int(p[1]))
    if command == M.MAV_CMD_DO_REPOSITION:
        return _reposition(v, p, frame)
    if command == M.MAV_CMD_DO_CHANGE_SPEED:
        if p[1] > 0:
            v.copter.set_speed(float(p[1]))
        return RESULT_ACCEPTED
    if command == M.MAV_CMD_REQUEST_MESSAGE:
        return RESULT_ACCEPTED if v.send_now(int(p[0])) else RESULT_FAILED
    if command == M.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES:
        v.send_now(M.MAVLINK_MSG_ID_AUTOPILOT_VERSION)
        return RESULT_ACCEPTED
    if command == M.MAV_CMD_GET_HOME_POSITION:
        v.send_now(M.MAVLINK_MSG_ID_HOME_POSITION)
        return RESULT_ACCEPTED
    if command == M.MAV_CMD_DO_FENCE_ENABLE:
        if int(p[0]) not in (0, 1):
            return RESULT_UNSUPPORTED  # 2 (disable the floor only) is not simulated
        v.copter.fence.enabled = bool(int(p[0]))
        v.params["FENCE_ENABLE"] = float(int(p[0]))
        return RESULT_ACCEPTED
    if command == M.MAV_CMD_SET_MESSAGE_INTERVAL:
        return v.streams.set_interval(int(p[0]), p[1], v.copter.sim_t)
    return RESULT_UNSUPPORTED


def _alt_rel(v: MockVehicle, alt: float, frame: int | None) -> float:
    if frame in (M.MAV_FRAME_GLOBAL, M.MAV_FRAME_GLOBAL_INT):
        return alt - v.config.home[2]
    return alt


def _reposition(v: MockVehicle, p: tuple[float, ...], frame: int | None) -> int:
    # COMMAND_INT carries degE7 in x/y; COMMAND_LONG carries degrees in param5/6.
    lat, lon = (p[4] / 1e7, p[5] / 1e7) if frame is not None else (p[4], p[5])
    return v.copter.reposition(
        lat,
        lon,
        None if math.isnan(p[6]) else _alt_rel(v, p[6], frame),
        speed_m_s=float(p[0]),
        may_change_mode=bool(int(p[1]) & M.MAV_DO_REPOSITION_FLAGS_CHANGE_MODE),
    )


def on_set_position_target(v: MockVehicle, msg: Message) -> None:
    if msg.type_mask & 0b111:
        return  # velocity/acceleration-only targets are not simulated
    v.copter.follow(
        msg.lat_int / 1e7, msg.lon_int / 1e7, _alt_rel(v, msg.alt, msg.coordinate_frame)
    )


def on_set_mode(v: MockVehicle, msg: Message) -> None:
    result = RESULT_UNSUPPORTED
    if msg.base_mode & M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
        result = v.copter.change_mode(int(msg.custom_mode))
    # ArduPilot acknowledges SET_MODE with a COMMAND_ACK whose command is the message id.
    _ack(v, msg, M.MAVLINK_MSG_ID_SET_MODE, result)


HANDLERS: dict[str, Handler] = {
    "COMMAND_LONG": on_command_long,
    "COMMAND_INT": on_command_int,
    "SET_POSITION_TARGET_GLOBAL_INT": on_set_position_target,
    "SET_MODE": on_set_mode,
}
