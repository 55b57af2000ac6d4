"""The agent's choices between hops: decide the next cell, claim it, and whether to go home.

Pure bookkeeping over the decider, the mesh and the battery model; it never talks to the
vehicle, so the mission loop (:mod:`uavfleet.onboard.agent`) only flies what this says.
"""

from __future__ import annotations

import asyncio
import time

from uavfleet.core import Cell, Phase
from uavfleet.core.sensing import cells_left
from uavfleet.onboard.battery import BatteryMonitor
from uavfleet.onboard.decide import Decider, Decision
from uavfleet.onboard.flightlog import FlightLog
from uavfleet.onboard.protocols import AreaLike, MeshLike
from uavfleet.onboard.settings import AgentConfig, FlightSummary


class Navigator:
    """Decisions, claims and return reasons for one vehicle; counts them in the summary."""

    def __init__(
        self,
        config: AgentConfig,
        *,
        decider: Decider,
        mesh: MeshLike,
        area: AreaLike,
        battery: BatteryMonitor,
        flight_log: FlightLog,
        summary: FlightSummary,
    ) -> None:
        self.cfg = config
        self.decider = decider
        self.grid = decider.grid
        self.mesh = mesh
        self.area = area
        self.battery = battery
        self.flog = flight_log
        self.summary = summary
        self.decide_ms: list[float] = []
        self.budget = config.flight.max_decisions or 20 * max(1, self.grid.free_cells)

    def decide(
        self, cell: Cell, phase_name: str, phase: Phase, *, ignore_teammates: bool = False
    ) -> Decision:
        t0 = time.perf_counter()
        teammates, claimed = ([], set()) if ignore_teammates else self.teammates()
        decision = self.decider.decide(self.mesh.fusion, cell, teammates, claimed, phase)
        ms = (time.perf_counter() - t0) * 1e3
        self.decide_ms.append(ms)
        self.summary.decisions += 1
        self.summary.fallback_decisions += decision.fallback
        self.summary.illegal_policy_actions += decision.illegal
        self.flog.write(
            "decision",
            cell=cell,
            phase=phase_name,
            action=decision.action,
            target=decision.target,
            policy_action=decision.policy_action,
            fallback=decision.fallback,
            illegal=decision.illegal,
            decide_ms=round(ms, 4),
        )
        return decision

    def teammates(self) -> tuple[list[Cell], set[Cell]]:
        """Cells of live teammates still in the air, and cells others have claimed."""
        cells: list[Cell] = []
        for vid, info in dict(self.mesh.peers).items():
            state = info.state
            if vid == self.cfg.vehicle_id or not info.alive or state is None:
                continue
            if state.cell is None or int(state.phase) == Phase.DONE:
                continue
            cell = Cell(int(state.cell[0]), int(state.cell[1]))
            if self.grid.in_area(cell):
                cells.append(cell)
        claimed = {Cell(int(r), int(c)) for r, c in self.mesh.claimed_by_others()}
        return cells, claimed

    async def claim(self, target: Cell, *, override: bool) -> bool:
        """Claim ``target`` on the mesh; True when this vehicle may fly there."""
        granted = bool(self.mesh.claim(target))
        settle = self.cfg.flight.claim_settle_s
        if granted and settle > 0:
            # Two vehicles that claim one cell at the same instant both see it free; after a
            # few mesh latencies both know both claims and agree on the winner.
            await asyncio.sleep(settle)
            granted = target not in self.mesh.claimed_by_others()
        if not granted and override:
            # Homeward and stuck behind a teammate: the altitude layers keep us apart.
            self.flog.write("claim", cell=target, granted=False, overridden=True)
            return True
        self.flog.write("claim", cell=target, granted=granted)
        if not granted:
            self.summary.claims_refused += 1
        return granted

    def return_reason(self, cell: Cell) -> str | None:
        """Why this vehicle should head home now, or None to keep exploring."""
        if self.mesh.return_requested:
            self.flog.write("mesh", what="return-requested")
            return "mesh-command"
        if self.cells_left() == 0:
            return "covered"
        home_m = max(0, self.decider.home_distance(cell)) * self.area.cell_size_m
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
        if self.summary.decisions >= self.budget:
            return "decision-budget"
        return None

    def cells_left(self) -> int:
        """Area cells the fused map still has to cover: reachable from the base around the
        known obstacles (declared and sensed), not explored; cells walled in by a found
        obstacle drop out, as they do in the simulator."""
        fusion = self.mesh.fusion
        known = fusion.known_obstacles(self.grid.area_obstacles)
        return cells_left(fusion.explored, known, self.grid.base)

    def cell_of(self, lat_deg: float, lon_deg: float) -> Cell | None:
        """The area cell at a position (None outside the area or on a no-fly cell)."""
        cell = self.area.latlon_to_cell(lat_deg, lon_deg)
        if cell is None:
            return None
        cell = Cell(int(cell[0]), int(cell[1]))
        return cell if self.grid.in_area(cell) else None

    def decide_ms_stats(self) -> tuple[float | None, float | None]:
        """(median, max) decision time in ms."""
        if not self.decide_ms:
            return None, None
        ordered = sorted(self.decide_ms)
        return round(ordered[len(ordered) // 2], 4), round(ordered[-1], 4)
