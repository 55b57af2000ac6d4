"""What one agent is told (its identity and flight settings) and what it reports (the summary)."""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import Any

from uavfleet.core.sensing import DEFAULT_SENSE_RADIUS


@dataclass(frozen=True, slots=True)
class FlightSettings:
    """The tunables of one mission (altitudes, timeouts, pauses); ``uavfleet fly`` flags."""

    base_alt_m: float = 20.0
    """Altitude of layer 0, above home."""
    alt_separation_m: float = 3.0
    """Extra altitude per vehicle id: each vehicle flies its own layer."""
    ready_timeout_s: float = 30.0
    command_timeout_s: float = 15.0
    """Longest one vehicle command may take, every resend included (the facade's deadline)."""
    takeoff_timeout_s: float = 60.0
    goto_timeout_s: float = 60.0
    """Longest a one-cell hop may take before the agent gives up on the vehicle."""
    land_timeout_s: float = 180.0
    link_timeout_s: float = 5.0
    """Vehicle silence after which the agent calls the link lost and returns."""
    link_lost_abort_s: float = 120.0
    """Silence after which the agent gives up and leaves the vehicle to its failsafe."""
    wait_s: float = 0.5
    """Pause after a refused claim, and the least a WAIT decision lasts (it lasts as long as the
    last hop took: one step, as in the simulator)."""
    claim_settle_s: float = 0.02
    """Pause between claiming a cell and flying there, to detect a simultaneous claim."""
    return_wait_limit: int = 6
    """Consecutive waits on the way home after which teammates' cells no longer block (the
    altitude layers keep vehicles apart)."""
    arrival_radius_m: float = 1.0
    position_log_period_s: float = 1.0
    max_decisions: int | None = None
    """Decision budget (None: 20 per free cell); when spent, the vehicle returns."""
    seed: int = 0
    sense_radius: int = DEFAULT_SENSE_RADIUS
    """Cells (Chebyshev) around each cell entered whose obstacles a proximity scan records, as
    the simulator's ``sense_radius``; the sensor's range must reach the window's corners."""
    sense_timeout_s: float = 1.0
    """Longest wait on arrival for a fresh proximity scan (vehicles without a sensor: none)."""
    fence_timeout_s: float = 60.0
    """Longest the geofence install may take (each of its ~2 messages per vertex is resent on
    a lossy link: at 20 % loss both ways a dozen vertices take some 15 s)."""
    fence_margin_m: float = 10.0
    """The geofence's ceiling is this far above the fleet's highest layer."""

    def fence_ceiling_m(self, num_agents: int) -> float:
        """FENCE_ALT_MAX: the top layer of ``num_agents`` vehicles plus the margin."""
        top = self.base_alt_m + self.alt_separation_m * max(0, num_agents - 1)
        return top + self.fence_margin_m


@dataclass(frozen=True, slots=True)
class AgentConfig:
    """One vehicle of a fleet and how it flies."""

    vehicle_id: int
    """This vehicle's index in the fleet (0..N-1): its row of the visit maps."""
    num_agents: int
    """Fleet size."""
    endpoint: str = "the vehicle"
    """The vehicle's endpoint text, for error messages."""
    flight: FlightSettings = field(default_factory=FlightSettings)

    @property
    def alt_m(self) -> float:
        """This vehicle's own altitude layer."""
        return self.flight.base_alt_m + self.flight.alt_separation_m * self.vehicle_id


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
    obstacles_sensed: int = 0
    """Obstacle cells this vehicle's own proximity scans found first (within its map)."""
    obstacles_known: list[list[int]] = field(default_factory=list)
    """The sensed obstacles of its fused map at the end (its own and its teammates' finds)."""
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
