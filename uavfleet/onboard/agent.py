"""The per-vehicle onboard agent: fly a coverage policy over MAVLink, share maps over the mesh.

One agent runs beside each vehicle. It is a state machine (:mod:`uavfleet.onboard.phases`: one
:class:`FlightPhase` enum, one table of transitions). In ``preflight`` it waits until the vehicle
is ready; in ``takeoff`` it switches to GUIDED, arms and climbs to its own altitude layer. Then
the mission loop and the :class:`~uavfleet.onboard.watchdog.Watchdog` run in one
``asyncio.TaskGroup``: the watchdog turns telemetry into events, the loop consumes them and, in
``exploring`` and ``returning``, flies one grid cell at a time:

1. read the fused map (the mesh merges peer maps into ``mesh.fusion`` as they arrive);
2. decide (:mod:`uavfleet.onboard.decide`: observation, mask, policy, planner fallback);
3. claim the next cell on the mesh before flying there (a refused claim re-decides);
4. fly to the cell centre; on arrival mark it explored (``mesh.record_visit``), sense the
   obstacles around it from a fresh proximity scan when the vehicle has a sensor
   (:mod:`uavfleet.onboard.sensor`; ``mesh.record_obstacles`` shares them), and publish state.

It returns (``returning``) when the fused map shows the area covered, when the battery left would
no longer cover the way home plus a reserve, on a return command over the mesh, or when the
decision budget is spent; it lands at the base (``landing``) and disarms (``landed``). A
``LinkLost`` event puts it in ``link-lost`` (the autopilot's failsafe holds the vehicle; when the
link is back the agent resumes the return); an ``AutopilotTookOver`` event in ``failsafe`` (it
stops commanding and waits for the landing). Stopped or failed, it is ``stopped`` (aborted), and
an airborne vehicle is handed to the autopilot's return to launch.

The Vehicle facade owns every retry; the agent asks once. Every wait is bounded.
"""

from __future__ import annotations

import asyncio
import contextlib
import time
from collections.abc import Awaitable, Callable, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

from uavfleet.core import Cell, UavfleetError
from uavfleet.mavlink.telemetry import Telemetry
from uavfleet.onboard.battery import BatteryMonitor
from uavfleet.onboard.decide import Decider
from uavfleet.onboard.errors import AgentError
from uavfleet.onboard.events import AutopilotTookOver, Event, Inbox, LinkBack, LinkLost
from uavfleet.onboard.flightlog import FlightLog
from uavfleet.onboard.navigator import Navigator
from uavfleet.onboard.phases import FlightPhase, PhaseMachine
from uavfleet.onboard.pilot import Pilot
from uavfleet.onboard.protocols import AreaLike, MeshLike, VehicleLike
from uavfleet.onboard.sensor import fresh_scan, sensed_obstacles
from uavfleet.onboard.settings import AgentConfig, FlightSettings, FlightSummary
from uavfleet.onboard.watchdog import Watchdog

if TYPE_CHECKING:
    from uavfleet.fusion.codec import VehicleState
    from uavfleet.mavlink.fence import FencePolygon

__all__ = ["Agent", "AgentConfig", "AgentError", "FlightPhase", "FlightSettings", "FlightSummary"]

P = FlightPhase


class Agent:
    """One vehicle's mission. Build it with its parts, then ``await agent.run()``."""

    def __init__(
        self,
        config: AgentConfig,
        *,
        area: AreaLike,
        decider: Decider,
        vehicle: VehicleLike,
        mesh: MeshLike,
        flight_log: FlightLog,
        battery: BatteryMonitor | None = None,
        make_state: Callable[..., VehicleState] | None = None,
        fence: Sequence[FencePolygon] = (),
    ) -> None:
        self.cfg = config
        self.fence = tuple(fence)
        """The area as the autopilot's geofence, installed before take-off (none: not asked)."""
        self.inbox = Inbox()
        self.fs = config.flight
        self.area = area
        self.grid = decider.grid
        self.vehicle = vehicle
        self.mesh = mesh
        self.flog = flight_log
        self.battery = battery or BatteryMonitor()
        self._make_state = make_state or _default_state_factory()
        self.summary = FlightSummary(vehicle=config.vehicle_id)
        self.machine = PhaseMachine(flight_log)
        self.pilot = Pilot(vehicle, config, flight_log)
        self.nav = Navigator(
            config,
            decider=decider,
            mesh=mesh,
            area=area,
            battery=self.battery,
            flight_log=flight_log,
            summary=self.summary,
        )
        self.watchdog = Watchdog(
            vehicle.telemetry,
            post=self.inbox.post,
            flight_log=flight_log,
            battery=self.battery,
            link_timeout_s=self.fs.link_timeout_s,
            position_log_period_s=self.fs.position_log_period_s,
        )
        self.cell: Cell | None = None
        self.target: Cell | None = None
        self._visited: set[Cell] = set()
        self._launch: Cell | None = None
        self._lost_at = 0.0
        self._return_waits = 0
        self._hop_s = 0.0
        """How long the last hop took: a WAIT lasts that long."""

    @property
    def phase(self) -> FlightPhase:
        return self.machine.phase

    # ------------------------------------------------------------------ top level

    async def run(self) -> FlightSummary:
        """Fly the whole mission; returns the summary (also written to the flight log)."""
        t_start: float | None = None
        try:
            await self._preflight()
            await self._take_off()
            t_start = time.monotonic()
            await self._fly_mission()
        except asyncio.CancelledError:
            # Stopped from outside (SIGTERM, Ctrl-C): do not leave the vehicle hovering.
            self.summary.error = "stopped"
            airborne = self._abort()
            if airborne:
                with contextlib.suppress(BaseException):
                    await asyncio.shield(self.pilot.abandon())
            raise
        except UavfleetError as exc:
            self.summary.error = str(exc)
            self.flog.write("error", message=str(exc))
            if self._abort(reason="error"):
                await self.pilot.abandon()
            raise
        finally:
            if t_start is not None and self.summary.landed:
                self.summary.mission_time_s = round(time.monotonic() - t_start, 3)
            self._finish_summary()
            self.flog.write("summary", **self.summary.to_dict())
        return self.summary

    def _abort(self, **fields: Any) -> bool:
        """Enter ``aborted``; whether the vehicle was airborne under the mission."""
        airborne = self.phase.airborne
        if self.machine.can(P.ABORTED):
            self.machine.to(P.ABORTED, **fields)
        return airborne

    async def _fly_mission(self) -> None:
        """The loop, with the watchdog beside it in one TaskGroup; a failure of either ends
        both and is raised as itself (not as a group)."""
        self.watchdog.watch_mesh(self.mesh)
        try:
            async with asyncio.TaskGroup() as tg:
                watchdog = tg.create_task(self.watchdog.run(), name="watchdog")
                try:
                    await self._mission()
                finally:
                    watchdog.cancel()
        except* UavfleetError as group:
            raise group.exceptions[0] from None

    async def _mission(self) -> None:
        handlers: dict[FlightPhase, Callable[[], Awaitable[None]]] = {
            P.EXPLORING: self._step,
            P.RETURNING: self._step,
            P.LINK_LOST: self._hold,
            P.FAILSAFE: self._wait_autopilot_landing,
            P.LANDING: self._land,
        }
        while self.phase is not P.LANDED:
            await handlers[self.phase]()

    # ------------------------------------------------------------------ events

    def _on_event(self, event: Event) -> None:
        """What an event means depends on the phase; elsewhere it is ignored."""
        if self.phase not in (P.EXPLORING, P.RETURNING):
            return
        if isinstance(event, LinkLost):
            self._lost_at = time.monotonic()
            age = self.vehicle.telemetry.link_age_s()
            self.flog.write("link", what="lost", age_s=round(age, 3))
            self.summary.return_reason = self.summary.return_reason or "link-lost"
            self.machine.to(P.LINK_LOST)
        elif isinstance(event, AutopilotTookOver):
            if self.vehicle.telemetry.latest.mode != event.mode:
                return  # stale: the agent has set another mode since
            self.flog.write("autopilot", what="took-over", mode=event.mode)
            self.summary.return_reason = (
                self.summary.return_reason or f"autopilot-{event.mode}".lower()
            )
            self.machine.to(P.FAILSAFE, mode=event.mode)

    async def _pause(self, seconds: float) -> None:
        """A pause that an event can cut short."""
        await self.inbox.race(asyncio.sleep(seconds), self._on_event, self._left(self.phase))

    def _left(self, phase: FlightPhase) -> Callable[[], bool]:
        return lambda: self.phase is not phase

    # ------------------------------------------------------------------ preflight, take-off

    async def _preflight(self) -> None:
        t = await self.pilot.wait_ready()
        start = self.nav.cell_of(t.lat_deg, t.lon_deg)
        if start is None:
            raise self.pilot.error(
                f"vehicle {self.cfg.vehicle_id} is at {t.lat_deg:.6f}, {t.lon_deg:.6f}, outside "
                "the area (or on a no-fly cell): move it into the area or fix the area file"
            )
        self.cell = self._launch = start
        self.summary.battery_start_pct = t.battery_remaining_pct
        if self.fence:
            await self.pilot.install_fence(self.fence, self.fs.fence_ceiling_m(self.cfg.num_agents))
        # Distinct draws per vehicle.
        self.nav.decider.reset([start], seed=self.fs.seed + self.cfg.vehicle_id)

    async def _take_off(self) -> None:
        assert self.cell is not None
        self.machine.to(P.TAKEOFF, cell=self.cell)
        await self.pilot.take_off()
        self.machine.to(P.EXPLORING)
        await self._arrive(self.cell)

    # ------------------------------------------------------------------ exploring, returning

    async def _step(self) -> None:
        """One decision and, if it moves, one hop (``exploring`` and ``returning``)."""
        assert self.cell is not None
        self.inbox.drain(self._on_event)
        if self.phase not in (P.EXPLORING, P.RETURNING):
            return
        if self.phase is P.EXPLORING and (reason := self.nav.return_reason(self.cell)):
            self.summary.return_reason = self.summary.return_reason or reason
            self.machine.to(P.RETURNING, reason=reason)
        if self.phase is P.RETURNING and self.cell == self.grid.base:
            self.machine.to(P.LANDING)
            return
        returning = self.phase is P.RETURNING
        override = returning and self._return_waits >= self.fs.return_wait_limit
        decision = self.nav.decide(
            self.cell, self.phase.value, self.phase.mesh, ignore_teammates=override
        )
        if not decision.moves:
            self._return_waits += returning
            self.summary.waits += 1
            # A WAIT is one step, as in the simulator: as long as a hop takes, so teammates
            # move on meanwhile (a policy that waits for one to pass sees it pass).
            await self._pause(max(self.fs.wait_s, self._hop_s))
            return
        target = decision.target
        if target != self.grid.base and not await self.nav.claim(target, override=override):
            self._return_waits += returning
            await self._pause(self.fs.wait_s / 2)
            return
        self._return_waits = 0
        self.target = target
        self._publish()
        started = time.monotonic()
        _, arrived = await self.inbox.race(
            self._fly_to(target), self._on_event, self._left(self.phase)
        )
        if arrived:
            self._hop_s = time.monotonic() - started
            await self._arrive(target)
            self.summary.moves += 1

    async def _fly_to(self, cell: Cell) -> bool:
        """One hop; whether the vehicle arrived. A silent link is the watchdog's to report (its
        LinkLost ends the hop meanwhile); the vehicle leaving GUIDED is the autopilot's doing."""
        lat, lon = self.area.cell_to_latlon(cell)
        hop = await self.pilot.fly_to(lat, lon, [int(cell[0]), int(cell[1])])
        if hop.interrupted is not None:
            self._on_event(AutopilotTookOver(hop.interrupted))
        elif not hop.arrived:
            await asyncio.sleep(self.fs.link_timeout_s)
        return hop.arrived

    async def _arrive(self, cell: Cell) -> None:
        new = not bool(self.mesh.fusion.explored[cell])
        self.mesh.record_visit(cell)
        await self._sense(cell)
        self.cell, self.target = cell, None
        if cell not in self._visited:
            self._visited.add(cell)
            self.summary.cells.append([int(cell[0]), int(cell[1])])
        self.summary.new_cells += new
        coverage = self.mesh.fusion.coverage(self.grid.area_obstacles)
        self.flog.write("visit", cell=cell, new=new, coverage=round(coverage, 4))
        self._publish()

    async def _sense(self, cell: Cell) -> None:
        """Record the obstacles a fresh proximity scan over ``cell`` shows within the sense
        radius (:func:`~uavfleet.onboard.sensor.fresh_scan`); a silent sensor is logged."""
        try:
            t = await fresh_scan(self.vehicle.telemetry, self.fs.sense_timeout_s)
        except UavfleetError as exc:
            self.flog.write("sense", cell=cell, error=str(exc))
            return
        if t is None or t.proximity is None:
            return
        fusion = self.mesh.fusion
        # What a return cannot add: a declared obstacle (the simulator knows those from the
        # start) or a cell some UAV flew through. A fix half a metre off moves a return across a
        # cell edge, into the cell in front of the obstacle's face.
        settled = fusion.obstacles | self.grid.area_obstacles | fusion.explored
        found = sensed_obstacles(
            settled,
            t.proximity,
            (t.lat_deg, t.lon_deg),
            cell,
            self.area,
            self.fs.sense_radius,
        )
        if len(found):
            cells = [(int(r), int(c)) for r, c in found]
            self.mesh.record_obstacles(cells)
            self.summary.obstacles_sensed += len(cells)
            self.flog.write("sense", cell=cell, obstacles=cells)

    # ------------------------------------------------------------------ the other phases

    async def _hold(self) -> None:
        """``link-lost``: command nothing until the link is back (bounded), then resume the
        return from wherever the vehicle is."""
        fs = self.fs
        left = fs.link_lost_abort_s - (time.monotonic() - self._lost_at)
        try:
            async with asyncio.timeout(max(0.0, left)):
                await self.inbox.next(LinkBack)  # nothing else matters while it is silent
        except TimeoutError:
            raise self.pilot.error(
                f"vehicle {self.cfg.vehicle_id}: link lost for {fs.link_lost_abort_s:g} s; "
                "the autopilot's failsafe has it"
            ) from None
        t = self.vehicle.telemetry.latest
        self.flog.write("link", what="back", mode=t.mode, armed=t.armed)
        if not t.armed:
            self._landed(at_base=self._at_base(t))
            return
        await self.pilot.ask("set GUIDED mode", self.vehicle.action.set_mode("GUIDED"))
        here = self.nav.cell_of(t.lat_deg, t.lon_deg)
        if here is not None:
            self.cell = here
        self.machine.to(P.RETURNING, reason="link-back")

    async def _wait_autopilot_landing(self) -> None:
        """``failsafe``: the autopilot is bringing the vehicle down; wait until it disarms."""
        self._landed(at_base=self._at_base(await self.pilot.wait_autopilot_landing()))

    async def _land(self) -> None:
        """``landing``: over the base, land and disarm."""
        await self.pilot.land()
        self._landed(at_base=True)

    def _landed(self, *, at_base: bool) -> None:
        self.watchdog.tracking = False
        with contextlib.suppress(UavfleetError):
            self.mesh.release_claim()
        self.summary.landed = True
        self.summary.landed_at_base = at_base
        self.machine.to(P.LANDED, at_base=at_base)

    # ------------------------------------------------------------------ helpers

    def _at_base(self, t: Telemetry) -> bool:
        """Landed at the base cell, or at the launch point (where the autopilot's RTL lands)."""
        return self.nav.cell_of(t.lat_deg, t.lon_deg) in {self.grid.base, self._launch}

    def _publish(self) -> None:
        t = self.vehicle.telemetry.latest
        assert self.cell is not None
        state = self._make_state(
            vehicle_id=self.cfg.vehicle_id,
            cell=self.cell,
            target=self.target,
            alt_layer=self.cfg.vehicle_id,
            mode=t.mode,
            battery_pct=t.battery_remaining_pct,
            phase=int(self.phase.mesh),
        )
        self.mesh.publish_state(state)

    def _finish_summary(self) -> None:
        s = self.summary
        s.cells_visited = len(self._visited)
        s.coverage = round(self.mesh.fusion.coverage(self.grid.area_obstacles), 4)
        s.obstacles_known = [[int(r), int(c)] for r, c in np.argwhere(self.mesh.fusion.obstacles)]
        s.battery_end_pct = self.vehicle.telemetry.latest.battery_remaining_pct
        s.distance_m = round(self.watchdog.distance_m, 2)
        s.decide_ms_median, s.decide_ms_max = self.nav.decide_ms_stats()


def _default_state_factory() -> Callable[..., VehicleState]:
    """The mesh's own state message type (imported late: the decision core and its tests do not
    need the mesh installed)."""
    from uavfleet.fusion.codec import VehicleState

    return VehicleState
