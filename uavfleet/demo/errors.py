"""The demo's one error type (its own module: the fault parser, the process supervisor and the
fleet all raise it)."""

from __future__ import annotations

from uavfleet.core import UavfleetError


class DemoError(UavfleetError):
    """A demo option that cannot work, or a fleet that did not start."""
