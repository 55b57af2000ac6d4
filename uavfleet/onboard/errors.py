"""The agent's one error type, keeping the vehicle error that caused it."""

from __future__ import annotations

from uavfleet.core.errors import UavfleetError


class AgentError(UavfleetError):
    """The mission cannot go on (no heartbeat, arming refused, vehicle outside the area...).

    ``vehicle_id`` is the fleet index; ``cause`` the facade's own error when there is one (a
    :class:`~uavfleet.mavlink.errors.CommandError` keeps its command and MAV_RESULT there). The
    text is one line, ready for the CLI."""

    def __init__(
        self, message: str, *, vehicle_id: int, cause: UavfleetError | None = None
    ) -> None:
        super().__init__(message)
        self.vehicle_id = vehicle_id
        self.cause = cause
