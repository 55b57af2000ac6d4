"""Missions, and the echoes a ground station asks for on connect (TIMESYNC, PING).

The mock keeps a geofence (``MAV_MISSION_TYPE_FENCE``): it is uploaded item by item
(MISSION_COUNT, then MISSION_REQUEST_INT / MISSION_ITEM_INT until MISSION_ACK) and downloaded the
same way, as by ArduCopter. It keeps no flight plan and no rally points: those lists are empty, a
clear is accepted and an upload is refused as UNSUPPORTED, as by a vehicle without mission storage.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from sim.mock_vehicle.fence import FenceItem
from uavfleet.mavlink.link import Message, dialect

if TYPE_CHECKING:
    from sim.mock_vehicle.vehicle import Handler, MockVehicle

M: Any = dialect  # MAVLink constants (pymavlink is untyped)


FENCE: int = M.MAV_MISSION_TYPE_FENCE


def _type(msg: Message) -> int:
    return int(getattr(msg, "mission_type", 0))


def on_mission_request_list(v: MockVehicle, msg: Message) -> None:
    count = len(v.copter.fence.items) if _type(msg) == FENCE else 0
    v.emit(
        v.link.mav.mission_count_encode(
            msg.get_srcSystem(), msg.get_srcComponent(), count, _type(msg)
        )
    )


def on_mission_clear_all(v: MockVehicle, msg: Message) -> None:
    if _type(msg) in (FENCE, M.MAV_MISSION_TYPE_ALL):
        v.copter.fence.load([], v.copter.frame)
    _mission_ack(v, msg, M.MAV_MISSION_ACCEPTED)


def on_mission_count(v: MockVehicle, msg: Message) -> None:
    if _type(msg) != FENCE:
        # Flight plans and rally points are not simulated: say so, as a vehicle without
        # mission storage would.
        _mission_ack(v, msg, M.MAV_MISSION_UNSUPPORTED)
        return
    fence = v.copter.fence
    if msg.count == 0:
        fence.load([], v.copter.frame)
        fence.upload = None
        _mission_ack(v, msg, M.MAV_MISSION_ACCEPTED)
        return
    fence.upload, fence.upload_count = [], int(msg.count)
    _request(v, msg, 0)


def _request(v: MockVehicle, msg: Message, seq: int) -> None:
    v.emit(
        v.link.mav.mission_request_int_encode(
            msg.get_srcSystem(), msg.get_srcComponent(), seq, FENCE
        )
    )


def on_mission_item_int(v: MockVehicle, msg: Message) -> None:
    fence = v.copter.fence
    if _type(msg) != FENCE:
        return
    if fence.upload is None:
        # The last item again: our ACK was lost, so acknowledge it again (as ArduPilot does).
        if fence.items and msg.seq == len(fence.items) - 1:
            _mission_ack(v, msg, M.MAV_MISSION_ACCEPTED)
        return
    expected = len(fence.upload)
    if msg.seq != expected:  # a lost or repeated item: ask again for the one we need
        _request(v, msg, expected)
        return
    fence.upload.append(FenceItem(msg.command, float(msg.param1), msg.x, msg.y, msg.frame))
    if len(fence.upload) < fence.upload_count:
        _request(v, msg, len(fence.upload))
        return
    items, fence.upload = fence.upload, None
    try:
        fence.load(items, v.copter.frame)
    except ValueError:
        _mission_ack(v, msg, M.MAV_MISSION_INVALID)
        return
    _mission_ack(v, msg, M.MAV_MISSION_ACCEPTED)


def on_mission_request_int(v: MockVehicle, msg: Message) -> None:
    items = v.copter.fence.items
    if _type(msg) != FENCE or not 0 <= msg.seq < len(items):
        _mission_ack(v, msg, M.MAV_MISSION_INVALID_SEQUENCE)
        return
    item = items[msg.seq]
    v.emit(
        v.link.mav.mission_item_int_encode(
            msg.get_srcSystem(), msg.get_srcComponent(), msg.seq, item.frame, item.command,
            0, 1, item.param1, 0, 0, 0, item.lat_e7, item.lon_e7, 0, FENCE,
        )
    )  # fmt: skip


def _mission_ack(v: MockVehicle, msg: Message, result: int) -> None:
    v.emit(
        v.link.mav.mission_ack_encode(
            msg.get_srcSystem(), msg.get_srcComponent(), result, _type(msg)
        )
    )


def on_timesync(v: MockVehicle, msg: Message) -> None:
    if msg.tc1 == 0:
        v.emit(v.link.mav.timesync_encode(int(v.copter.sim_t * 1e9), msg.ts1))


def on_ping(v: MockVehicle, msg: Message) -> None:
    if msg.target_system == 0:
        v.emit(
            v.link.mav.ping_encode(
                msg.time_usec, msg.seq, msg.get_srcSystem(), msg.get_srcComponent()
            )
        )


HANDLERS: dict[str, Handler] = {
    "MISSION_REQUEST_LIST": on_mission_request_list,
    "MISSION_CLEAR_ALL": on_mission_clear_all,
    "MISSION_COUNT": on_mission_count,
    "MISSION_ITEM_INT": on_mission_item_int,
    "MISSION_REQUEST_INT": on_mission_request_int,
    "MISSION_REQUEST": on_mission_request_int,
    "TIMESYNC": on_timesync,
    "PING": on_ping,
}
