"""The per-vehicle onboard agent: fly a coverage policy over MAVLink, share maps over the mesh.

One agent runs beside each vehicle. It connects, waits until the vehicle is ready, switches to
GUIDED, arms and climbs to its own altitude layer, then loops, one grid cell at a time:

1. read the fused map (the mesh merges peer maps into ``mesh.fusion`` as they arrive);
2. decide (:mod:`uavfleet.onboard.decide`: observation, mask, policy, planner fallback);
3. claim the next cell on the mesh before flying there (a refused claim re-decides);
4. fly to the cell centre; on arrival mark it explored (``mesh.record_visit``) and publish state.

It returns to base when the fused map shows the area covered, when the battery left would no
longer cover the way home plus a reserve, on a return command over the mesh, or when the vehicle
link has been silent longer than a timeout (the autopilot's own failsafe holds meanwhile; when the
link comes back the agent resumes the return). It lands at the base and disarms. If the autopilot
takes over on its own (its battery failsafe switches to RTL or LAND), the agent stops commanding and
waits for the landing.

Every wait is bounded by ``asyncio.timeout``; every deadline uses the monotonic clock.
"""

from __future__ import annotations

import asyncio
import contextlib
import inspect
import logging
import math
import time
from collections.abc import Awaitable, Callable
from dataclasses import asdict, dataclass, field
from typing import Any, Protocol, TypeVar

from uavfleet.core import Cell, FusionMap, Phase, UavfleetError
from uavfleet.mavlink.errors import CommandError, FlightInterrupted
from uavfleet.onboard.battery import BatteryMonitor
from uavfleet.onboard.decide import Decider
from uavfleet.onboard.flightlog import FlightLog

log = logging.getLogger(__name__)
T = TypeVar("T")

#: Flight-log phase names, in mission order. The mesh carries the coarser :class:`Phase`.
PHASE_TO_MESH = {
    "takeoff": Phase.EXPLORING,
    "exploring": Phase.EXPLORING,
    "returning": Phase.RETURNING,
    "link-lost": Phase.RETURNING,
    "failsafe": Phase.RETURNING,
    "landing": Phase.RETURNING,
    "landed": Phase.DONE,
}
#: Autopilot modes in which the autopilot, not the agent, is flying the vehicle home or down.
#: Seconds after the agent sets a mode during which telemetry may still show the old one.
MODE_GRACE_S = 2.5
AUTOPILOT_MODES = frozenset({"RTL", "LAND", "SMART_RTL", "AUTO_RTL", "AUTO_LAND"})


class AgentError(UavfleetError):
    """The mission cannot go on (no heartbeat, arming refused, vehicle outside the area...)."""


class _LinkLost(Exception):
    pass


class _AutopilotTookOver(Exception):
    pass


# ----------------------------------------------------------------------------- what it drives


class TelemetryLike(Protocol):
    lat_deg: float
    lon_deg: float
    alt_rel_m: float
    battery_remaining_pct: float | None
    mode: str
    armed: bool


class VehicleLike(Protocol):
    """The parts of :class:`uavfleet.mavlink.Vehicle` the agent uses."""

    @property
    def telemetry(self) -> Any: ...

    def link_age_s(self) -> float: ...

    async def wait_ready(self) -> Any: ...

    async def set_mode(self, mode: str) -> Any: ...

    async def arm(self) -> Any: ...

    async def disarm(self) -> Any: ...

    async def takeoff(self, alt_m: float) -> Any: ...

    async def goto(
        self, lat_deg: float, lon_deg: float, alt_m: float, radius_m: float = 1.0
    ) -> Any: ...


class MeshLike(Protocol):
    """The parts of :class:`uavfleet.fusion.Mesh` the agent uses."""

    @property
    def fusion(self) -> FusionMap: ...

    @property
    def peers(self) -> Any: ...

    @property
    def return_requested(self) -> Any: ...

    def record_visit(self, cell: Cell) -> Any: ...

    def publish_state(self, state: Any) -> Any: ...

    def claim(self, cell: Cell) -> Any: ...

    def claimed_by_others(self) -> Any: ...


class AreaLike(Protocol):
    """The parts of :class:`uavfleet.geo.Area` the agent uses."""

    cell_size_m: float

    def cell_to_latlon(self, cell: tuple[int, int]) -> tuple[float, float]: ...

    def latlon_to_cell(self, lat_deg: float, lon_deg: float) -> Any: ...


async def _maybe(value: T | Awaitable[T]) -> T:
    """The mesh's calls may be plain or coroutines; accept both."""
    if inspect.isawaitable(value):
        return await value
    return value


# ----------------------------------------------------------------------------- config and result


@dataclass(frozen=True, slots=True)
class AgentConfig:
    vehicle_id: int
    """This vehicle's index in the fleet (0..N-1): its row of the visit maps."""
    num_agents: int
    """Fleet size."""
    endpoint: str = "the vehicle"
    """The vehicle's endpoint text, for error messages."""
    base_alt_m: float = 20.0
    """Altitude of layer 0, above home."""
    alt_separation_m: float = 3.0
    """Extra altitude per vehicle id: each vehicle flies its own layer."""
    ready_timeout_s: float = 30.0
    command_timeout_s: float = 15.0
    takeoff_timeout_s: float = 60.0
    goto_timeout_s: float = 60.0
    """Longest a one-cell hop may take before the agent gives up on the vehicle."""
    land_timeout_s: float = 180.0
    link_timeout_s: float = 5.0
    """Vehicle silence after which the agent calls the link lost and returns."""
    link_lost_abort_s: float = 120.0
    """Silence after which the agent gives up and leaves the vehicle to its failsafe."""
    wait_s: float = 0.5
    """Pause after a WAIT decision or a refused claim."""
    claim_settle_s: float = 0.02
    """Pause between claiming a cell and flying there, to detect a simultaneous claim."""
    return_wait_limit: int = 6
    """Consecutive waits on the way home after which teammates' cells no longer block (the
    altitude layers keep vehicles apart)."""
    arrival_radius_m: float = 1.0
    telemetry_period_s: float = 0.2
    position_log_period_s: float = 1.0
    max_decisions: int | None = None
    """Decision budget (None: 20 per free cell); when spent, the vehicle returns."""
    seed: int = 0

    @property
    def alt_m(self) -> float:
        return self.base_alt_m + self.alt_separation_m * self.vehicle_id


@dataclass
class FlightSummary:
    """The end-of-mission figures of one vehicle (also the log's ``summary`` record)."""

    vehicle: int
    decisions: int = 0
    moves: int = 0
    waits: int = 0
    fallback_decisions: int = 0
    illegal_policy_actions: int = 0
    claims_refused: int = 0
    cells_visited: int = 0
    new_cells: int = 0
    cells: list[list[int]] = field(default_factory=list)
    return_reason: str | None = None
    landed: bool = False
    landed_at_base: bool = False
    coverage: float = 0.0
    mission_time_s: float | None = None
    distance_m: float = 0.0
    battery_start_pct: float | None = None
    battery_end_pct: float | None = None
    decide_ms_median: float | None = None
    decide_ms_max: float | None = None
    error: str | None = None

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


def _ground_m(lat1: float, lon1: float, lat2: float, lon2: float) -> float:
    """Ground distance for nearby points (equirectangular; sub-millimetre at telemetry steps)."""
    r = 6_371_008.8
    x = math.radians(lon2 - lon1) * math.cos(math.radians((lat1 + lat2) / 2))
    y = math.radians(lat2 - lat1)
    return r * math.hypot(x, y)


# ----------------------------------------------------------------------------- the agent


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
        make_state: Callable[..., Any] | None = None,
    ) -> None:
        self.cfg = config
        self.area = area
        self.decider = decider
        self.grid = decider.grid
        self.vehicle = vehicle
        self.mesh = mesh
        self.flog = flight_log
        self.battery = battery or BatteryMonitor()
        self._make_state = make_state or _default_state_factory()
        self.summary = FlightSummary(vehicle=config.vehicle_id)
        self.phase = "takeoff"
        self.cell: Cell | None = None
        self.target: Cell | None = None
        self._visited: set[Cell] = set()
        self._decide_ms: list[float] = []
        self._link_lost_since: float | None = None
        self._autopilot_mode: str | None = None
        self._airborne = False
        self._last_fix: tuple[float, float] | None = None
        self._lost_peers: set[int] = set()
        self._launch: Cell | None = None
        self._mode_set_at = -math.inf

    # ------------------------------------------------------------------ top level

    async def run(self) -> FlightSummary:
        """Fly the whole mission; returns the summary (also written to the flight log)."""
        t_start: float | None = None
        try:
            await self._prepare()
            t_start = time.monotonic()
            await self._fly_mission()
        except asyncio.CancelledError:
            # Stopped from outside (SIGTERM, Ctrl-C): do not leave the vehicle hovering.
            self.summary.error = "stopped"
            self.flog.write("phase", phase="stopped")
            with contextlib.suppress(BaseException):
                await asyncio.shield(self._abandon())
            raise
        except UavfleetError as exc:
            self.summary.error = str(exc)
            self.flog.write("error", message=str(exc))
            await self._abandon()
            raise (exc if isinstance(exc, AgentError) else AgentError(str(exc))) from None
        finally:
            if t_start is not None and self.summary.landed:
                self.summary.mission_time_s = round(time.monotonic() - t_start, 3)
            self._finish_summary()
            self.flog.write("summary", **self.summary.to_dict())
        return self.summary

    async def _fly_mission(self) -> None:
        """The loop, with the telemetry watcher beside it; a failure of either ends both and is
        raised as itself (not as a group)."""
        try:
            async with asyncio.TaskGroup() as tg:
                watcher = tg.create_task(self._watch_telemetry(), name="telemetry")
                try:
                    await self._mission()
                finally:
                    watcher.cancel()
        except* UavfleetError as group:
            raise group.exceptions[0] from None

    async def _prepare(self) -> None:
        cfg, v = self.cfg, self.vehicle
        try:
            async with asyncio.timeout(cfg.ready_timeout_s):
                while True:
                    try:
                        await v.wait_ready()
                        break
                    except UavfleetError:
                        # The facade gives up after its own link timeout of silence; the
                        # vehicle may still be booting: keep listening until our deadline.
                        await asyncio.sleep(cfg.telemetry_period_s)
                # Ready (heartbeat, fix, home) can come before the first position report.
                while not self._has_position(v.telemetry.latest):  # noqa: ASYNC110 - telemetry is polled
                    await asyncio.sleep(cfg.telemetry_period_s / 4)
        except TimeoutError:
            if v.telemetry.link_age_s() > cfg.ready_timeout_s:
                raise AgentError(
                    f"no heartbeat from {cfg.endpoint} within {cfg.ready_timeout_s:g} s"
                ) from None
            raise AgentError(
                f"{cfg.endpoint} answers but is not ready within {cfg.ready_timeout_s:g} s "
                "(no GPS 3D fix or no home position)"
            ) from None
        tel = v.telemetry.latest
        start = self._cell_of(tel.lat_deg, tel.lon_deg)
        if start is None:
            raise AgentError(
                f"vehicle {cfg.vehicle_id} is at {tel.lat_deg:.6f}, {tel.lon_deg:.6f}, outside "
                "the area (or on a no-fly cell): move it into the area or fix the area file"
            )
        self.cell = self._launch = start
        self.summary.battery_start_pct = tel.battery_remaining_pct
        self.decider.reset([start], seed=cfg.seed + cfg.vehicle_id)  # distinct draws per vehicle
        self.flog.write("phase", phase="takeoff", cell=start)
        await self._set_guided()
        await self._command("arm", v.action.arm, done=lambda t: bool(t.armed))
        await self._takeoff()
        self._airborne = True
        await self._arrive(start)

    async def _abandon(self) -> None:
        """The mission failed with the vehicle in the air: hand it to the autopilot's own return
        to launch (best effort, bounded) rather than leave it hovering in GUIDED."""
        if not self._airborne:
            return
        rtl = self.vehicle.action.return_to_launch
        if rtl is None:
            return
        try:
            async with asyncio.timeout(self.cfg.command_timeout_s):
                await rtl(wait=False)
            self.flog.write("autopilot", what="rtl-commanded", note="mission abandoned")
        except (TimeoutError, UavfleetError) as exc:
            self.flog.write("autopilot", what="rtl-failed", message=str(exc))

    async def _set_guided(self) -> None:
        # Telemetry reports the mode with the next heartbeat: until then an old RTL is no take-over.
        self._mode_set_at = time.monotonic()
        await self._command(
            "set GUIDED mode",
            lambda: self.vehicle.action.set_mode("GUIDED"),
            done=lambda t: str(t.mode) == "GUIDED",
        )
        self._mode_set_at = time.monotonic()

    async def _command(
        self,
        what: str,
        call: Callable[[], Awaitable[Any]],
        *,
        done: Callable[[Any], bool] | None = None,
    ) -> None:
        """Run a vehicle command, retrying while it goes unanswered (a lossy link eats commands
        and acknowledgements alike) until ``command_timeout_s``; ``done(telemetry)`` says it took
        effect even though its acknowledgement was lost. A refusal is final."""
        cfg = self.cfg
        deadline = time.monotonic() + cfg.command_timeout_s
        last: Exception | None = None
        while time.monotonic() < deadline:
            if done is not None and done(self.vehicle.telemetry.latest):
                return
            try:
                async with asyncio.timeout(max(0.1, deadline - time.monotonic())):
                    await call()
                return
            except TimeoutError:
                break
            except CommandError as exc:
                raise AgentError(f"{what} refused by vehicle {cfg.vehicle_id}: {exc}") from None
            except UavfleetError as exc:  # no ACK, not confirmed: try again
                last = exc
                await asyncio.sleep(cfg.telemetry_period_s)
        if done is not None and done(self.vehicle.telemetry.latest):
            return
        detail = f": {last}" if last is not None else ""
        raise AgentError(
            f"{what}: no answer from vehicle {cfg.vehicle_id} within "
            f"{cfg.command_timeout_s:g} s{detail}"
        )

    async def _takeoff(self) -> None:
        """Take off to this vehicle's layer. The facade already counts a refused resend of its
        own as accepted once the vehicle climbs; a take-off this agent sends again (after the
        facade gave up on an answer) can be refused the same way ("already flying") while the
        vehicle climbs, and that counts as accepted too."""
        cfg, v = self.cfg, self.vehicle

        def climbing(t: Any) -> bool:
            return bool(t.armed) and float(t.alt_rel_m) > 0.3

        try:
            async with asyncio.timeout(cfg.takeoff_timeout_s):
                try:
                    await self._command(
                        "take-off", lambda: v.action.takeoff(cfg.alt_m), done=climbing
                    )
                except AgentError:
                    if not climbing(v.telemetry.latest):
                        raise
                while float(v.telemetry.latest.alt_rel_m) < cfg.alt_m - 1.0:
                    if not v.telemetry.latest.armed:
                        raise AgentError(f"vehicle {cfg.vehicle_id} disarmed during take-off")
                    await asyncio.sleep(cfg.telemetry_period_s / 2)
        except TimeoutError:
            raise AgentError(
                f"vehicle {cfg.vehicle_id} did not reach {cfg.alt_m:g} m within "
                f"{cfg.takeoff_timeout_s:g} s of take-off"
            ) from None

    # ------------------------------------------------------------------ the loop

    async def _mission(self) -> None:
        cfg = self.cfg
        self._set_phase("exploring")
        budget = cfg.max_decisions or 20 * max(1, self.grid.free_cells)
        return_waits = 0
        while True:
            if self._autopilot_mode is not None:
                await self._autopilot_landing()
                return
            if self._link_lost_since is not None:
                await self._on_link_lost()
                if self.summary.landed:
                    return
                continue
            if self.phase == "exploring":
                reason = await self._return_reason(budget)
                if reason is not None:
                    self._start_return(reason)
            assert self.cell is not None
            if self.phase == "returning" and self.cell == self.grid.base:
                await self._land()
                return
            returning = self.phase == "returning"
            override = returning and return_waits >= cfg.return_wait_limit
            decision = self._decide(ignore_teammates=override)
            if not decision.moves:
                return_waits += returning
                self.summary.waits += 1
                await asyncio.sleep(cfg.wait_s)
                continue
            target = decision.target
            if target != self.grid.base and not await self._claim(target, override=override):
                return_waits += returning
                await asyncio.sleep(cfg.wait_s / 2)
                continue
            return_waits = 0
            self.target = target
            await self._publish()
            try:
                await self._fly_to(target)
            except _LinkLost:
                continue  # handled at the top of the loop
            except _AutopilotTookOver:
                continue
            await self._arrive(target)
            self.summary.moves += 1

    async def _claim(self, target: Cell, *, override: bool) -> bool:
        """Claim ``target`` on the mesh; True when this vehicle may fly there."""
        granted = bool(await _maybe(self.mesh.claim(target)))
        if granted and self.cfg.claim_settle_s > 0:
            # Two vehicles that claim one cell at the same instant both see it free; after a
            # few mesh latencies both know both claims and agree on the winner.
            await asyncio.sleep(self.cfg.claim_settle_s)
            granted = target not in self.mesh.claimed_by_others()
        if not granted and override:
            # Homeward and stuck behind a teammate: the altitude layers keep us apart.
            self.flog.write("claim", cell=target, granted=False, overridden=True)
            return True
        self.flog.write("claim", cell=target, granted=granted)
        if not granted:
            self.summary.claims_refused += 1
        return granted

    def _release_claim(self) -> None:
        release = getattr(self.mesh, "release_claim", None)
        if release is not None:
            with contextlib.suppress(UavfleetError):
                release()

    def _decide(self, *, ignore_teammates: bool = False) -> Any:
        assert self.cell is not None
        phase = PHASE_TO_MESH[self.phase]
        t0 = time.perf_counter()
        fusion = self.mesh.fusion
        teammates, claimed = ([], set()) if ignore_teammates else self._teammates()
        decision = self.decider.decide(fusion, self.cell, teammates, claimed, phase)
        ms = (time.perf_counter() - t0) * 1e3
        self._decide_ms.append(ms)
        self.summary.decisions += 1
        self.summary.fallback_decisions += decision.fallback
        self.summary.illegal_policy_actions += decision.illegal
        self.flog.write(
            "decision",
            cell=self.cell,
            phase=self.phase,
            action=decision.action,
            target=decision.target,
            policy_action=decision.policy_action,
            fallback=decision.fallback,
            illegal=decision.illegal,
            decide_ms=round(ms, 4),
        )
        return decision

    def _teammates(self) -> tuple[list[Cell], set[Cell]]:
        """Cells of live teammates still in the air, and cells others have claimed."""
        cells: list[Cell] = []
        for vid, info in dict(self.mesh.peers).items():
            if vid == self.cfg.vehicle_id or not getattr(info, "alive", True):
                continue
            state = getattr(info, "state", None)
            if state is None or getattr(state, "cell", None) is None:
                continue
            if int(getattr(state, "phase", 0)) == Phase.DONE:
                continue
            cell = Cell(int(state.cell[0]), int(state.cell[1]))
            if self.grid.in_area(cell):
                cells.append(cell)
        claimed = {Cell(int(r), int(c)) for r, c in self.mesh.claimed_by_others()}
        return cells, claimed

    async def _return_reason(self, budget: int) -> str | None:
        if self.mesh.return_requested:
            self.flog.write("mesh", what="return-requested")
            return "mesh-command"
        fusion = self.mesh.fusion
        if fusion.coverage(self.grid.area_obstacles) >= 1.0:
            return "covered"
        assert self.cell is not None
        home_m = max(0, self.decider.home_distance(self.cell)) * self.area.cell_size_m
        if self.battery.should_return(home_m):
            per_m, per_s = self.battery.rates()
            self.flog.write(
                "battery",
                battery_pct=self.battery.remaining_pct,
                cost_home_pct=round(self.battery.cost_home_pct(home_m), 3),
                per_m=round(per_m, 5),
                per_s=round(per_s, 5),
                home_m=home_m,
            )
            return "battery"
        if self.summary.decisions >= budget:
            return "decision-budget"
        return None

    def _start_return(self, reason: str) -> None:
        if self.summary.return_reason is None:
            self.summary.return_reason = reason
        self._set_phase("returning", reason=reason)

    # ------------------------------------------------------------------ flying

    async def _fly_to(self, cell: Cell) -> None:
        lat, lon = self.area.cell_to_latlon(cell)
        try:
            async with asyncio.timeout(self.cfg.goto_timeout_s):
                await self._guarded(
                    self.vehicle.action.goto(
                        lat, lon, self.cfg.alt_m, radius_m=self.cfg.arrival_radius_m
                    )
                )
        except TimeoutError:
            if self._link_age() > self.cfg.link_timeout_s:
                self._link_lost_since = self._link_lost_since or time.monotonic()
                raise _LinkLost from None
            raise AgentError(
                f"vehicle {self.cfg.vehicle_id} did not reach cell {list(cell)} within "
                f"{self.cfg.goto_timeout_s:g} s"
            ) from None
        except FlightInterrupted as exc:
            # The vehicle left GUIDED or disarmed under us: a failsafe or a pilot has it.
            self._autopilot_mode = self._autopilot_mode or exc.mode
            raise _AutopilotTookOver from None
        except UavfleetError as exc:
            if self._link_age() > self.cfg.link_timeout_s:
                self._link_lost_since = self._link_lost_since or time.monotonic()
                raise _LinkLost from None
            raise AgentError(f"goto cell {list(cell)} failed: {exc}") from None

    async def _guarded(self, call: Awaitable[T]) -> T:
        """Await ``call`` unless the link goes silent or the autopilot takes over first."""
        task: asyncio.Future[T] = asyncio.ensure_future(call)
        try:
            while True:
                done, _ = await asyncio.wait({task}, timeout=self.cfg.telemetry_period_s)
                if done:
                    return task.result()
                if self._link_lost_since is not None:
                    raise _LinkLost
                if self._autopilot_mode is not None:
                    raise _AutopilotTookOver
        finally:
            if not task.done():
                task.cancel()
                with contextlib.suppress(asyncio.CancelledError, Exception):
                    await task

    async def _arrive(self, cell: Cell) -> None:
        fusion = self.mesh.fusion
        new = not bool(fusion.explored[cell])
        await _maybe(self.mesh.record_visit(cell))
        self.cell, self.target = cell, None
        if cell not in self._visited:
            self._visited.add(cell)
            self.summary.cells.append([int(cell[0]), int(cell[1])])
        self.summary.new_cells += new
        coverage = self.mesh.fusion.coverage(self.grid.area_obstacles)
        self.flog.write("visit", cell=cell, new=new, coverage=round(coverage, 4))
        await self._publish()

    async def _land(self) -> None:
        """Land at the base: LAND mode (what NAV_LAND does on ArduCopter), then wait until the
        vehicle is down and disarmed (it disarms itself after touch-down; else we disarm)."""
        self._set_phase("landing")
        v = self.vehicle
        try:
            async with asyncio.timeout(self.cfg.land_timeout_s):
                await self._command(
                    "land",
                    lambda: v.action.set_mode("LAND"),
                    done=lambda t: str(t.mode) == "LAND" or not bool(t.armed),
                )
                while True:
                    tel = v.telemetry.latest
                    on_ground = (
                        int(getattr(tel, "landed_state", 0)) == 1
                    )  # MAV_LANDED_STATE_ON_GROUND
                    if not tel.armed or (on_ground and float(tel.alt_rel_m) < 0.5):
                        break
                    await asyncio.sleep(self.cfg.telemetry_period_s)
        except TimeoutError:
            raise AgentError(
                f"vehicle {self.cfg.vehicle_id} did not land within {self.cfg.land_timeout_s:g} s"
            ) from None
        if v.telemetry.latest.armed:
            await self._command("disarm", v.action.disarm, done=lambda t: not bool(t.armed))
        self._landed(at_base=True)

    def _landed(self, *, at_base: bool) -> None:
        self._airborne = False
        self._release_claim()
        self.summary.landed = True
        self.summary.landed_at_base = at_base
        self._set_phase("landed", at_base=at_base)

    async def _wait_landed(self) -> None:
        """The autopilot is bringing the vehicle down: wait (bounded) until it has disarmed."""
        deadline = time.monotonic() + self.cfg.land_timeout_s
        while time.monotonic() < deadline:
            tel = self.vehicle.telemetry.latest
            if not tel.armed and self._link_age() < self.cfg.link_timeout_s:
                self._landed(at_base=self._at_base(tel))
                return
            await asyncio.sleep(self.cfg.telemetry_period_s)
        raise AgentError(
            f"vehicle {self.cfg.vehicle_id} was not seen landed within "
            f"{self.cfg.land_timeout_s:g} s of the autopilot taking over"
        )

    async def _autopilot_landing(self) -> None:
        mode = self._autopilot_mode
        self.summary.return_reason = self.summary.return_reason or f"autopilot-{mode}".lower()
        self._set_phase("failsafe", mode=mode)
        await self._wait_landed()

    async def _on_link_lost(self) -> None:
        """The vehicle went silent: the autopilot's failsafe holds it; wait for the link (bounded),
        then resume the return from wherever the vehicle is."""
        since = self._link_lost_since or time.monotonic()
        self.flog.write("link", what="lost", age_s=round(self._link_age(), 3))
        self._set_phase("link-lost")
        if self.summary.return_reason is None:
            self.summary.return_reason = "link-lost"
        while self._link_age() > self.cfg.link_timeout_s / 2:
            if time.monotonic() - since > self.cfg.link_lost_abort_s:
                raise AgentError(
                    f"vehicle {self.cfg.vehicle_id}: link lost for "
                    f"{self.cfg.link_lost_abort_s:g} s; the autopilot's failsafe has it"
                )
            await asyncio.sleep(self.cfg.telemetry_period_s)
        self._link_lost_since = None
        tel = self.vehicle.telemetry.latest
        self.flog.write("link", what="back", mode=tel.mode, armed=tel.armed)
        if not tel.armed:
            self._landed(at_base=self._at_base(tel))
            return
        self._autopilot_mode = None
        await self._set_guided()
        here = self._cell_of(tel.lat_deg, tel.lon_deg)
        if here is not None:
            self.cell = here
        self._set_phase("returning", reason="link-back")

    # ------------------------------------------------------------------ background

    async def _watch_telemetry(self) -> None:
        """Battery and odometry, link age, autopilot take-over, sampled position log."""
        cfg = self.cfg
        next_log = 0.0
        while True:
            now = time.monotonic()
            tel = self.vehicle.telemetry.latest
            age = self._link_age()
            if age > cfg.link_timeout_s:
                if self._link_lost_since is None and self._airborne:
                    self._link_lost_since = now
            if tel is not None and age < cfg.link_timeout_s:
                self._track(now, tel)
                mode = str(getattr(tel, "mode", "") or "")
                if (
                    self._airborne
                    and mode in AUTOPILOT_MODES
                    and self.phase not in ("landing", "landed", "link-lost")
                    and self._autopilot_mode is None
                    and now - self._mode_set_at > MODE_GRACE_S
                ):
                    self._autopilot_mode = mode
                    self.flog.write("autopilot", what="took-over", mode=mode)
                if now >= next_log:
                    next_log = now + cfg.position_log_period_s
                    self.flog.write(
                        "position",
                        lat_deg=round(float(tel.lat_deg), 7),
                        lon_deg=round(float(tel.lon_deg), 7),
                        alt_m=round(float(tel.alt_rel_m), 2),
                        battery_pct=tel.battery_remaining_pct,
                        mode=mode,
                    )
            self._check_peers()
            await asyncio.sleep(cfg.telemetry_period_s)

    def _track(self, now: float, tel: Any) -> None:
        lat, lon = float(tel.lat_deg), float(tel.lon_deg)
        step = 0.0 if self._last_fix is None else _ground_m(*self._last_fix, lat, lon)
        self._last_fix = (lat, lon)
        if self._airborne:
            self.summary.distance_m += step
            pct = tel.battery_remaining_pct
            if pct is not None and pct >= 0:
                self.battery.update(now, float(pct), step)

    def _check_peers(self) -> None:
        for vid, info in dict(self.mesh.peers).items():
            alive = bool(getattr(info, "alive", True))
            if not alive and vid not in self._lost_peers:
                self._lost_peers.add(vid)
                self.flog.write("mesh", what="member-lost", peer=vid)
            elif alive and vid in self._lost_peers:
                self._lost_peers.discard(vid)
                self.flog.write("mesh", what="member-back", peer=vid)

    # ------------------------------------------------------------------ helpers

    def _link_age(self) -> float:
        return float(self.vehicle.telemetry.link_age_s())

    def _cell_of(self, lat_deg: float, lon_deg: float) -> Cell | None:
        cell = self.area.latlon_to_cell(lat_deg, lon_deg)
        if cell is None:
            return None
        cell = Cell(int(cell[0]), int(cell[1]))
        return cell if self.grid.in_area(cell) else None

    @staticmethod
    def _has_position(tel: Any) -> bool:
        return bool(tel is not None and (tel.lat_deg != 0.0 or tel.lon_deg != 0.0))

    def _at_base(self, tel: Any) -> bool:
        """Landed at the base cell, or at the launch point (where the autopilot's RTL lands)."""
        return self._cell_of(tel.lat_deg, tel.lon_deg) in {self.grid.base, self._launch}

    def _set_phase(self, phase: str, **fields: Any) -> None:
        if phase != self.phase or fields:
            self.phase = phase
            self.flog.write("phase", phase=phase, **fields)

    async def _publish(self) -> None:
        tel = self.vehicle.telemetry.latest
        assert self.cell is not None
        state = self._make_state(
            vehicle_id=self.cfg.vehicle_id,
            cell=self.cell,
            target=self.target,
            alt_layer=self.cfg.vehicle_id,
            mode=str(getattr(tel, "mode", "") or ""),
            battery_pct=getattr(tel, "battery_remaining_pct", None),
            phase=int(PHASE_TO_MESH[self.phase]),
        )
        await _maybe(self.mesh.publish_state(state))

    def _finish_summary(self) -> None:
        s = self.summary
        s.cells_visited = len(self._visited)
        s.coverage = round(self.mesh.fusion.coverage(self.grid.area_obstacles), 4)
        tel = self.vehicle.telemetry.latest
        s.battery_end_pct = getattr(tel, "battery_remaining_pct", None) if tel else None
        s.distance_m = round(s.distance_m, 2)
        if self._decide_ms:
            ordered = sorted(self._decide_ms)
            s.decide_ms_median = round(ordered[len(ordered) // 2], 4)
            s.decide_ms_max = round(ordered[-1], 4)


def _default_state_factory() -> Callable[..., Any]:
    """The mesh's own state message type (imported late: the decision core and its tests do not
    need the mesh installed)."""
    from uavfleet.fusion.codec import VehicleState

    return VehicleState
