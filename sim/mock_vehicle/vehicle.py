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
- with ``obstacles``, streams OBSTACLE_DISTANCE (a 360-degree proximity sensor) and guards
  against collisions: a move into an obstacle is refused or halted, with a STATUSTEXT;
- answers PARAM_*, TIMESYNC and PING; keeps a geofence (uploaded and downloaded over the mission
  protocol) and enforces it (a breach switches to RTL; FENCE_STATUS), no flight plan;
- injects faults: packet loss each way, latency, link outages, GPS loss, an early battery failsafe
  and a crash (it goes silent for good).

This module is the vehicle's lifecycle, its loop and its message dispatch; the rest of the package
does the work: ``copter`` (flight rules and physics), ``telemetry`` (encoders, stream schedule),
``commands``, ``params``, ``missions`` (what each incoming message does), ``fence`` (the
geofence), ``faults`` (the link faults), ``config``.

``time_scale`` makes simulated time run faster than wall time: streams, kinematics, battery and the
fault schedule (all given in simulated seconds) scale together; added latency is wall time.
This half of ``sim`` does not import the grid-world half (and vice versa).
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from sim.mock_vehicle import commands, missions, params
from sim.mock_vehicle.config import MockState, MockVehicleConfig
from sim.mock_vehicle.copter import Copter
from sim.mock_vehicle.errors import MockVehicleError
from sim.mock_vehicle.faults import FaultyLink
from sim.mock_vehicle.params import initial_params
from sim.mock_vehicle.telemetry import ENCODERS, Streams
from uavfleet.mavlink.link import MavlinkLink, Message, dialect

log = logging.getLogger(__name__)

M: Any = dialect  # MAVLink constants (pymavlink is untyped)

AUTOPILOT_COMPONENT = 1
_MIN_WAKE_S = 0.001
_MAX_WAKE_S = 0.05


#: What the vehicle does with one incoming message type.
Handler = Callable[["MockVehicle", Message], None]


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
        self.copter = Copter(config, say=self._statustext, changed=self._heartbeat_now)
        """The simulated vehicle itself: its ground truth and flight rules."""
        self._clock = _SimClock(config.time_scale)
        rates = dict(config.rates_hz)
        if self.copter.surroundings is None:
            rates.pop("OBSTACLE_DISTANCE", None)  # no sensor, no readings
        self.streams = Streams(rates)
        self.params = initial_params(config)
        self._link: MavlinkLink | None = None
        self._task: asyncio.Task[None] | None = None
        self._stop = asyncio.Event()
        self._io: FaultyLink | None = None
        self.failure: Exception | None = None
        """What ended the loop early (a bug), kept by :meth:`stop`; None while all is well."""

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

    @property
    def loop_task(self) -> asyncio.Task[None] | None:
        """The running loop (ends only at :meth:`stop`, or early by a bug); None when stopped."""
        return self._task

    async def stop(self) -> None:
        """Stop the loop, drop delayed messages, close the endpoint. Safe to call twice. A loop
        that failed is kept in :attr:`failure`; :meth:`run` and ``async with`` raise it."""
        self._stop.set()
        try:
            if self._task is not None:
                task, self._task = self._task, None
                if task is not asyncio.current_task():
                    try:
                        await task
                    except Exception as exc:  # a bug in the loop: keep it, release the socket
                        log.debug("mock vehicle %s loop failed", self.config.sysid, exc_info=exc)
                        self.failure = exc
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
        self.raise_failure()

    def raise_failure(self) -> None:
        """Raise what ended the loop early, if anything did: a vehicle that stopped flying
        must not look like one that is still up."""
        if self.failure is not None:
            raise self.failure

    async def __aenter__(self) -> MockVehicle:
        await self.start()
        return self

    async def __aexit__(self, *exc: object) -> None:
        await self.stop()
        if exc[0] is None:
            self.raise_failure()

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
                self.send_now(msg_id)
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

    def emit(self, msg: Message) -> None:
        """Send one message through the link faults (dropped, and counted, before start)."""
        if self._io is None:
            self.counters["dropped_out"] += 1
            return
        self._io.send(msg)

    # ------------------------------------------------------------------------ streams
    def send_now(self, msg_id: int) -> bool:
        """Send one streamable message now, out of its schedule; False if there is no such one."""
        encode = ENCODERS.get(msg_id)
        if encode is None or self._link is None:
            return False
        if msg_id == M.MAVLINK_MSG_ID_OBSTACLE_DISTANCE and self.copter.surroundings is None:
            return False
        self.emit(encode(self.copter, self._link.mav))
        return True

    def _heartbeat_now(self) -> None:
        self.send_now(M.MAVLINK_MSG_ID_HEARTBEAT)

    def _statustext(self, severity: int, text: str) -> None:
        log.info(text, extra={"event": {"sysid": self.config.sysid}})
        if self._link is not None:
            self.emit(self._link.mav.statustext_encode(severity, text.encode()[:50]))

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
        handler = _HANDLERS.get(msg.get_type())
        if handler is not None:
            handler(self, msg)


#: Message type -> what the vehicle does with it.
_HANDLERS: dict[str, Handler] = {**commands.HANDLERS, **params.HANDLERS, **missions.HANDLERS}
