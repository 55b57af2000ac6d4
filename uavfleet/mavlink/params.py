"""The facade's parameter plugin (``vehicle.params``): read and set autopilot parameters.

PARAM_SET is resent until the vehicle echoes the new value in PARAM_VALUE, PARAM_REQUEST_READ
until it answers, each under the facade's one retry policy
(:meth:`~uavfleet.mavlink.commands.Commander.exchange`). Values are floats, as MAVLink carries
them (REAL32); names are the autopilot's own (ArduPilot's ``FENCE_ALT_MAX``, PX4's
``GF_MAX_VER_DIST``).
"""

from __future__ import annotations

from uavfleet.mavlink.codec import dialect
from uavfleet.mavlink.commands import Commander


class Params:
    """``vehicle.params``: get and set by name."""

    def __init__(self, commander: Commander) -> None:
        self._cmd = commander

    async def set(self, name: str, value: float) -> None:
        """PARAM_SET until the vehicle echoes the value back (to 1e-3)."""
        target = self._cmd.require(f"set {name}")
        await self._cmd.exchange(
            self._cmd.link.mav.param_set_encode(
                target, self._cmd.component, name.encode(), value, dialect.MAV_PARAM_TYPE_REAL32
            ),
            "PARAM_VALUE",
            lambda m: m.param_id == name and abs(m.param_value - value) < 1e-3,
            f"set {name}",
        )

    async def get(self, name: str) -> float:
        """The vehicle's value of ``name`` (PARAM_REQUEST_READ by name)."""
        target = self._cmd.require(f"read {name}")
        answer = await self._cmd.exchange(
            self._cmd.link.mav.param_request_read_encode(
                target, self._cmd.component, name.encode(), -1
            ),
            "PARAM_VALUE",
            lambda m: m.param_id == name,
            f"read {name}",
        )
        return float(answer.param_value)
