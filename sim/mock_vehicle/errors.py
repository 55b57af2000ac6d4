"""The mock vehicle's one error type (its own module: the config and the faults both raise it)."""

from uavfleet.core.errors import UavfleetError


class MockVehicleError(UavfleetError):
    """A bad mock-vehicle option (the CLI prints it and exits 2)."""
