"""Missions, and the echoes a ground station asks for on connect (TIMESYNC, PING).

The mock keeps no mission: every list (mission, fence, rally) is empty, a clear is accepted and an
upload is refused as UNSUPPORTED, as by a vehicle without mission storage.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from uavfleet.mavlink.link import Message, dialect

if TYPE_CHECKING:
    from sim.mock_vehicle.vehicle import Handler, MockVehicle

M: Any = dialect  # MAVLink constants (pymavlink is untyped)


def on_mission_request_list(v: MockVehicle, msg: Message) -> None:
    v.emit(
        v.link.mav.mission_count_encode(
            msg.get_srcSystem(), msg.get_srcComponent(), 0, getattr(msg, "mission_type", 0)
        )
    )


def on_mission_clear_all(v: MockVehicle, msg: Message) -> None:
    _mission_ack(v, msg, M.MAV_MISSION_ACCEPTED)


def on_mission_count(v: MockVehicle, msg: Message) -> None:
    # Uploading missions is not simulated: say so, as a vehicle without mission storage would.
    _mission_ack(v, msg, M.MAV_MISSION_UNSUPPORTED)


def _mission_ack(v: MockVehicle, msg: Message, result: int) -> None:
    v.emit(
        v.link.mav.mission_ack_encode(
            msg.get_srcSystem(), msg.get_srcComponent(), result, getattr(msg, "mission_type", 0)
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
    "TIMESYNC": on_timesync,
    "PING": on_ping,
}
