"""The agent's phases and the ONE table of transitions between them.

Every phase change goes through :meth:`PhaseMachine.to`, which refuses a transition the table
does not allow and writes the flight log's ``phase`` record. A phase's value is its flight-log
name; ``mesh`` is the coarser :class:`~uavfleet.core.Phase` the mesh state and the observation
carry; ``airborne`` says the vehicle is in the air under this agent's mission (an abandoned
mission then hands it to the autopilot's return to launch).
"""

from __future__ import annotations

import enum
from typing import Any

from uavfleet.core import Phase
from uavfleet.core.errors import UavfleetError
from uavfleet.onboard.flightlog import FlightLog


class FlightPhase(enum.Enum):
    """Where one vehicle's mission stands. Values are the flight log's names."""

    PREFLIGHT = "preflight", Phase.EXPLORING, False
    """Connecting, waiting for the vehicle to be ready (never logged: the initial phase)."""
    TAKEOFF = "takeoff", Phase.EXPLORING, False
    """GUIDED, armed, climbing to this vehicle's altitude layer."""
    EXPLORING = "exploring", Phase.EXPLORING, True
    """Flying the policy cell by cell."""
    RETURNING = "returning", Phase.RETURNING, True
    """Heading for the base cell by BFS (covered, battery, mesh command, budget, link back)."""
    LINK_LOST = "link-lost", Phase.RETURNING, True
    """The vehicle is silent: its own failsafe holds it; the agent commands nothing."""
    FAILSAFE = "failsafe", Phase.RETURNING, True
    """The autopilot took over (RTL, LAND, a pilot): the agent waits for the landing."""
    LANDING = "landing", Phase.RETURNING, True
    """Over the base: LAND, then disarm."""
    LANDED = "landed", Phase.DONE, False
    """On the ground and disarmed; the mission is over."""
    ABORTED = "stopped", Phase.RETURNING, False
    """Stopped from outside or failed; an airborne vehicle was handed to its RTL."""

    def __new__(cls, name: str, mesh: Phase, airborne: bool) -> FlightPhase:
        member = object.__new__(cls)
        member._value_ = name
        member.mesh = mesh
        member.airborne = airborne
        return member

    mesh: Phase
    airborne: bool


P = FlightPhase
#: The allowed transitions: the whole life of a mission, in one table.
TRANSITIONS: dict[FlightPhase, frozenset[FlightPhase]] = {
    P.PREFLIGHT: frozenset({P.TAKEOFF, P.ABORTED}),
    P.TAKEOFF: frozenset({P.EXPLORING, P.ABORTED}),
    P.EXPLORING: frozenset({P.RETURNING, P.LINK_LOST, P.FAILSAFE, P.ABORTED}),
    P.RETURNING: frozenset({P.LANDING, P.LINK_LOST, P.FAILSAFE, P.ABORTED}),
    P.LINK_LOST: frozenset({P.RETURNING, P.LANDED, P.ABORTED}),
    P.FAILSAFE: frozenset({P.LANDED, P.ABORTED}),
    P.LANDING: frozenset({P.LANDED, P.ABORTED}),
    P.LANDED: frozenset(),
    P.ABORTED: frozenset(),
}


class TransitionError(UavfleetError):
    """A phase change the table does not allow (a bug in the agent, never a vehicle fault)."""


class PhaseMachine:
    """The current phase; changes it only along :data:`TRANSITIONS` and logs each change."""

    def __init__(self, flight_log: FlightLog) -> None:
        self.phase = FlightPhase.PREFLIGHT
        self._flog = flight_log

    def can(self, phase: FlightPhase) -> bool:
        return phase in TRANSITIONS[self.phase]

    def to(self, phase: FlightPhase, **fields: Any) -> None:
        """Enter ``phase`` (its ``phase`` record carries ``fields``: reason, cell, mode...)."""
        if not self.can(phase):
            raise TransitionError(f"no transition from {self.phase.value} to {phase.value}")
        self.phase = phase
        self._flog.write("phase", phase=phase.value, **fields)
