"""A mock ArduCopter: an asyncio MAVLink 2 endpoint that flies a simulated quadrotor in GUIDED.

It is a product component, not a test double: a ground station (MAVProxy, QGroundControl) accepts it
as a vehicle, and ``uavfleet mock-vehicle`` runs it from the command line. What it does:

- streams HEARTBEAT (ArduCopter mode numbers), GLOBAL_POSITION_INT, ATTITUDE, VFR_HUD, SYS_STATUS
  (sensor and pre-arm bits), GPS_RAW_INT, BATTERY_STATUS, HOME_POSITION and EXTENDED_SYS_STATE, at
  rates that SET_MESSAGE_INTERVAL changes; AUTOPILOT_VERSION and any of those on REQUEST_MESSAGE;
- answers every COMMAND_LONG / COMMAND_INT with a COMMAND_ACK (UNSUPPORTED for what it does not do);
- flies: arm/disarm, takeoff (only armed and in GUIDED, as ArduCopter),
  SET_POSITION_TARGET_GLOBAL_INT and DO_REPOSITION targets, LAND (disarms on touchdown), RTL
  (climb to RTL_ALT, fly home, land), a battery that drains per second and per metre with a
  low-battery failsafe to RTL;
- answers PARAM_*, an empty mission list, TIMESYNC and PING;
- injects faults: packet loss each way, latency, link outages, GPS loss, an early battery failsafe
  and a crash (it goes silent for good).

``time_scale`` makes simulated time run faster than wall time: streams, kinematics, battery and the
fault schedule (all given in simulated seconds) scale together; added latency is wall time.
This half of ``sim`` does not import the grid-world half (and vice versa).
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import math
import time
from collections.abc import Callable
from typing import Any, ClassVar

import numpy as np

from sim.mock_vehicle.config import MockState, MockVehicleConfig
from sim.mock_vehicle.copter import (
    LAND,
    RESULT_ACCEPTED,
    RESULT_FAILED,
    RESULT_UNSUPPORTED,
    RTL,
    Copter,
)
from sim.mock_vehicle.errors import MockVehicleError
from sim.mock_vehicle.faults import FaultyLink
from sim.mock_vehicle.telemetry import ENCODERS, Streams
from uavfleet.mavlink.link import MavlinkLink, Message, dialect

log = logging.getLogger(__name__)

M: Any = dialect  # MAVLink constants (pymavlink is untyped)

AUTOPILOT_COMPONENT = 1
_FORCE_DISARM = 21196
_MIN_WAKE_S = 0.001
_MAX_WAKE_S = 0.05


class _SimClock:
    def __init__(self, time_scale: float) -> None:
        self.scale = time_scale
        self._start = time.monotonic()

    def now(self) -> float:
        return (time.monotonic() - self._start) * self.scale


class MockVehicle:
    """Run with ``await vehicle.run()`` (until cancelled or :meth:`stop`), or ``await start()`` /
    ``await stop()``, or ``async with MockVehicle(config) as v``."""

    def __init__(
        self, config: MockVehicleConfig, *, rng: np.random.Generator | None = None
    ) -> None:
        self.config = config
        self.rng = rng if rng is not None else np.random.default_rng(config.seed)
        self.counters: dict[str, int] = {"dropped_in": 0, "dropped_out": 0, "commands": 0}
        self.copter = Copter(
            config,
            say=self._statustext,
            changed=self._heartbeat_now,
        )
        self._clock = _SimClock(config.time_scale)
        self.streams = Streams(config.rates_hz)
        self._params = self._initial_params()
        self._link: MavlinkLink | None = None
        self._task: asyncio.Task[None] | None = None
        self._stop = asyncio.Event()
        self._io: FaultyLink | None = None

    # ------------------------------------------------------------------------ lifecycle
    async def start(self) -> None:
        """Open the endpoint and start flying (returns at once; the loop runs as a task)."""
        if self._task is not None:
            return
        cfg = self.config
        self._link = await MavlinkLink.open(
            cfg.endpoint,
            source_system=cfg.sysid,
            source_component=AUTOPILOT_COMPONENT,
            signing_key=cfg.signing_key,
        )
        self._io = FaultyLink(
            self._link,
            cfg.faults,
            self.rng,
            self.counters,
            blocked=self._blocked,
            stopped=self._stop.is_set,
        )
        self._link.add_handler(self._on_link_message)
        self._clock = _SimClock(cfg.time_scale)
        self._stop.clear()
        self._task = asyncio.get_running_loop().create_task(
            self._loop(), name=f"mock-vehicle-{cfg.sysid}"
        )
        log.info(
            "mock vehicle up", extra={"event": {"sysid": cfg.sysid, "endpoint": str(cfg.endpoint)}}
        )

    async def stop(self) -> None:
        """Stop the loop, drop delayed messages, close the endpoint. Safe to call twice."""
        self._stop.set()
        try:
            if self._task is not None:
                task, self._task = self._task, None
                if task is not asyncio.current_task():
                    try:
                        await task
                    except Exception:  # a bug in the loop: report it, still release the socket
                        log.exception("mock vehicle %s loop failed", self.config.sysid)
        finally:
            if self._io is not None:
                self._io.cancel_pending()
            if self._link is not None:
                await self._link.close()

    async def run(self) -> None:
        """Fly until :meth:`stop` is called or this coroutine is cancelled."""
        await self.start()
        try:
            assert self._task is not None
            await asyncio.shield(self._task)
        finally:
            await self.stop()

    async def __aenter__(self) -> MockVehicle:
        await self.start()
        return self

    async def __aexit__(self, *exc: object) -> None:
        await self.stop()

    @property
    def link(self) -> MavlinkLink:
        if self._link is None:
            raise MockVehicleError("the mock vehicle is not started")
        return self._link

    @property
    def local_address(self) -> tuple[str, int] | None:
        """The bound address (read a ``udpin:127.0.0.1:0`` listener's port here)."""
        return self._link.local_address if self._link is not None else None

    @property
    def sim_time_s(self) -> float:
        return self._clock.now()

    @property
    def state(self) -> MockState:
        self.copter.advance(self._clock.now())
        return self.copter.snapshot()

    # ------------------------------------------------------------------------ main loop
    async def _loop(self) -> None:
        while not self._stop.is_set():
            now = self._clock.now()
            self.copter.advance(now)
            for msg_id in self.streams.due(now):
                self._send_now(msg_id)
            next_due = self.streams.next_due(default=now + 1.0)
            wake_s = min(_MAX_WAKE_S, max(_MIN_WAKE_S, (next_due - now) / self._clock.scale))
            with contextlib.suppress(TimeoutError):
                async with asyncio.timeout(wake_s):
                    await self._stop.wait()

    # ------------------------------------------------------------------------ link I/O + faults
    def _blocked(self) -> bool:
        return self.copter.crashed or self.config.faults.in_outage(self._clock.now())

    def _on_link_message(self, msg: Message) -> None:
        if self._io is not None:
            self._io.receive(msg, self._handle)

    def _emit(self, msg: Message) -> None:
        if self._io is None:
            self.counters["dropped_out"] += 1
            return
        self._io.send(msg)

    # ------------------------------------------------------------------------ streams
    def _send_now(self, msg_id: int) -> bool:
        encode = ENCODERS.get(msg_id)
        if encode is None or self._link is None:
            return False
        self._emit(encode(self.copter, self._link.mav))
        return True

    def _heartbeat_now(self) -> None:
        self._send_now(M.MAVLINK_MSG_ID_HEARTBEAT)

    def _statustext(self, severity: int, text: str) -> None:
        log.info(text, extra={"event": {"sysid": self.config.sysid}})
        if self._link is not None:
            self._emit(self._link.mav.statustext_encode(severity, text.encode()[:50]))

    # ------------------------------------------------------------------------ incoming
    def _handle(self, msg: Message) -> None:
        if self._stop.is_set() or self._link is None:
            return
        target = getattr(msg, "target_system", 0)
        if target not in (0, self.config.sysid):
            return  # for another vehicle on a shared router
        if getattr(msg, "target_component", 0) not in (0, AUTOPILOT_COMPONENT):
            return
        self.copter.advance(self._clock.now())  # act on a fresh state
        handler = self._MESSAGE_HANDLERS.get(msg.get_type())
        if handler is not None:
            handler(self, msg)

    def _ack(self, msg: Message, command: int, result: int) -> None:
        self._emit(
            self.link.mav.command_ack_encode(
                command, result, 0, 0, msg.get_srcSystem(), msg.get_srcComponent()
            )
        )

    def _on_command_long(self, msg: Message) -> None:
        params = (
            msg.param1,
            msg.param2,
            msg.param3,
            msg.param4,
            msg.param5,
            msg.param6,
            msg.param7,
        )
        self.counters["commands"] += 1
        result = self._command(msg.command, params, frame=None, src=msg)
        self._ack(msg, msg.command, result)

    def _on_command_int(self, msg: Message) -> None:
        params = (msg.param1, msg.param2, msg.param3, msg.param4, msg.x, msg.y, msg.z)
        self.counters["commands"] += 1
        result = self._command(msg.command, params, frame=msg.frame, src=msg)
        self._ack(msg, msg.command, result)

    def _command(
        self, command: int, p: tuple[float, ...], *, frame: int | None, src: Message
    ) -> int:
        """Execute one command; returns the MAV_RESULT for its ACK."""
        if command == M.MAV_CMD_COMPONENT_ARM_DISARM:
            return self.copter.arm(p[0] > 0.5, int(p[1]) == _FORCE_DISARM)
        if command == M.MAV_CMD_NAV_TAKEOFF:
            return self.copter.takeoff(p[6])
        if command == M.MAV_CMD_NAV_LAND:
            return self.copter.change_mode(LAND)
        if command == M.MAV_CMD_NAV_RETURN_TO_LAUNCH:
            return self.copter.change_mode(RTL)
        if command == M.MAV_CMD_DO_SET_MODE:
            if not int(p[0]) & M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
                return RESULT_UNSUPPORTED
            return self.copter.change_mode(int(p[1]))
        if command == M.MAV_CMD_DO_REPOSITION:
            return self._cmd_reposition(p, frame)
        if command == M.MAV_CMD_DO_CHANGE_SPEED:
            if p[1] > 0:
                self.copter.set_speed(float(p[1]))
            return RESULT_ACCEPTED
        if command == M.MAV_CMD_REQUEST_MESSAGE:
            return RESULT_ACCEPTED if self._send_now(int(p[0])) else RESULT_FAILED
        if command == M.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES:
            self._send_now(M.MAVLINK_MSG_ID_AUTOPILOT_VERSION)
            return RESULT_ACCEPTED
        if command == M.MAV_CMD_GET_HOME_POSITION:
            self._send_now(M.MAVLINK_MSG_ID_HOME_POSITION)
            return RESULT_ACCEPTED
        if command == M.MAV_CMD_SET_MESSAGE_INTERVAL:
            return self.streams.set_interval(int(p[0]), p[1], self.copter.sim_t)
        return RESULT_UNSUPPORTED

    def _alt_rel(self, alt: float, frame: int | None) -> float:
        if frame in (M.MAV_FRAME_GLOBAL, M.MAV_FRAME_GLOBAL_INT):
            return alt - self.config.home[2]
        return alt

    def _cmd_reposition(self, p: tuple[float, ...], frame: int | None) -> int:
        # COMMAND_INT carries degE7 in x/y; COMMAND_LONG carries degrees in param5/6.
        lat, lon = (p[4] / 1e7, p[5] / 1e7) if frame is not None else (p[4], p[5])
        return self.copter.reposition(
            lat,
            lon,
            None if math.isnan(p[6]) else self._alt_rel(p[6], frame),
            speed_m_s=float(p[0]),
            may_change_mode=bool(int(p[1]) & M.MAV_DO_REPOSITION_FLAGS_CHANGE_MODE),
        )

    def _on_set_position_target(self, msg: Message) -> None:
        if msg.type_mask & 0b111:
            return  # velocity/acceleration-only targets are not simulated
        self.copter.follow(
            msg.lat_int / 1e7, msg.lon_int / 1e7, self._alt_rel(msg.alt, msg.coordinate_frame)
        )

    def _on_set_mode(self, msg: Message) -> None:
        result = RESULT_UNSUPPORTED
        if msg.base_mode & M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
            result = self.copter.change_mode(int(msg.custom_mode))
        # ArduPilot acknowledges SET_MODE with a COMMAND_ACK whose command is the message id.
        self._ack(msg, M.MAVLINK_MSG_ID_SET_MODE, result)

    # ------------------------------------------------------------------------ params
    def _initial_params(self) -> dict[str, float]:
        cfg = self.config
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
            "SIM_SPEEDUP": cfg.time_scale,
        }

    def _param_value(self, name: str) -> Message:
        names = list(self._params)
        return self.link.mav.param_value_encode(
            name.encode(),
            self._params[name],
            M.MAV_PARAM_TYPE_REAL32,
            len(names),
            names.index(name),
        )

    def _on_param_request_list(self, msg: Message) -> None:
        for name in self._params:
            self._emit(self._param_value(name))

    def _on_param_request_read(self, msg: Message) -> None:
        names = list(self._params)
        name = _param_name(msg.param_id)
        if msg.param_index >= 0:
            name = names[msg.param_index] if msg.param_index < len(names) else ""
        if name in self._params:
            self._emit(self._param_value(name))

    def _on_param_set(self, msg: Message) -> None:
        name = _param_name(msg.param_id)
        if name not in self._params or name in ("SYSID_THISMAV", "SIM_SPEEDUP"):
            if name in self._params:
                self._emit(self._param_value(name))  # read-only: echo the unchanged value
            return
        value = float(msg.param_value)
        self._params[name] = value
        if name == "RTL_ALT":
            self.copter.rtl_alt_m = max(1.0, value / 100.0)
        elif name == "WPNAV_SPEED":
            self.copter.speed_m_s = max(0.1, value / 100.0)
        self._emit(self._param_value(name))

    # ------------------------------------------------------------------------ missions, time, ping
    def _on_mission_request_list(self, msg: Message) -> None:
        self._emit(
            self.link.mav.mission_count_encode(
                msg.get_srcSystem(), msg.get_srcComponent(), 0, getattr(msg, "mission_type", 0)
            )
        )

    def _on_mission_clear_all(self, msg: Message) -> None:
        self._emit(
            self.link.mav.mission_ack_encode(
                msg.get_srcSystem(),
                msg.get_srcComponent(),
                M.MAV_MISSION_ACCEPTED,
                getattr(msg, "mission_type", 0),
            )
        )

    def _on_mission_count(self, msg: Message) -> None:
        # Uploading missions is not simulated: say so, as a vehicle without mission storage would.
        self._emit(
            self.link.mav.mission_ack_encode(
                msg.get_srcSystem(),
                msg.get_srcComponent(),
                M.MAV_MISSION_UNSUPPORTED,
                getattr(msg, "mission_type", 0),
            )
        )

    def _on_timesync(self, msg: Message) -> None:
        if msg.tc1 == 0:
            self._emit(self.link.mav.timesync_encode(int(self.copter.sim_t * 1e9), msg.ts1))

    def _on_ping(self, msg: Message) -> None:
        if msg.target_system == 0:
            self._emit(
                self.link.mav.ping_encode(
                    msg.time_usec, msg.seq, msg.get_srcSystem(), msg.get_srcComponent()
                )
            )

    _MESSAGE_HANDLERS: ClassVar[dict[str, Callable[[MockVehicle, Message], None]]] = {
        "COMMAND_LONG": _on_command_long,
        "COMMAND_INT": _on_command_int,
        "SET_POSITION_TARGET_GLOBAL_INT": _on_set_position_target,
        "SET_MODE": _on_set_mode,
        "PARAM_REQUEST_LIST": _on_param_request_list,
        "PARAM_REQUEST_READ": _on_param_request_read,
        "PARAM_SET": _on_param_set,
        "MISSION_REQUEST_LIST": _on_mission_request_list,
        "MISSION_CLEAR_ALL": _on_mission_clear_all,
        "MISSION_COUNT": _on_mission_count,
        "TIMESYNC": _on_timesync,
        "PING": _on_ping,
    }


def _param_name(raw: Any) -> str:
    text = raw.decode(errors="replace") if isinstance(raw, bytes) else str(raw)
    return text.split("\x00", 1)[0]


async def run_fleet(
    configs: list[MockVehicleConfig],
    stop: asyncio.Event,
    on_started: Callable[[MockVehicle], None] | None = None,
) -> None:
    """Run several mock vehicles in this event loop until ``stop`` is set; ``on_started`` is told
    of each vehicle once it is up (the CLI prints its address)."""
    vehicles = [MockVehicle(cfg) for cfg in configs]
    started: list[MockVehicle] = []
    try:
        for vehicle in vehicles:
            await vehicle.start()
            started.append(vehicle)
            if on_started is not None:
                on_started(vehicle)
        await stop.wait()
    finally:
        for vehicle in started:
            await vehicle.stop()
