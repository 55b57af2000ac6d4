"""What the agent drives, typed: the parts of the Vehicle facade, the mesh and the area it uses.

The real ones are :class:`uavfleet.mavlink.Vehicle`, :class:`uavfleet.fusion.Mesh` and
:class:`uavfleet.geo.Area`; these protocols keep the agent importable without pymavlink or
Zenoh (the decision core's tests need neither).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from typing import TYPE_CHECKING, Protocol

import numpy as np
import numpy.typing as npt

from uavfleet.core import Cell, FusionMap
from uavfleet.mavlink.telemetry import Position, Telemetry

if TYPE_CHECKING:
    from uavfleet.fusion.codec import VehicleState
    from uavfleet.mavlink.commands import CommandResult
    from uavfleet.mavlink.fence import FencePolygon
    from uavfleet.mavlink.stream import Stream


class TelemetryLike(Protocol):
    """``vehicle.telemetry``."""

    @property
    def latest(self) -> Telemetry: ...

    def link_age_s(self) -> float: ...

    def positions(self, maxsize: int = 32) -> Stream[Position]: ...

    def modes(self, maxsize: int = 8) -> Stream[str]: ...

    async def silent_for(self, seconds: float) -> None: ...

    async def heard(self) -> None: ...

    async def wait_for(
        self,
        done: Callable[[Telemetry], bool],
        *,
        what: str,
        timeout_s: float | None = None,
        silence_ok: bool = False,
    ) -> Telemetry: ...


class ActionLike(Protocol):
    """``vehicle.action``."""

    async def set_mode(self, mode: str) -> CommandResult: ...

    async def arm(self) -> CommandResult: ...

    async def disarm(self, *, force: bool = False) -> CommandResult: ...

    async def takeoff(self, alt_m: float) -> CommandResult: ...

    async def goto(
        self, lat_deg: float, lon_deg: float, alt_m: float, radius_m: float = 1.0
    ) -> Telemetry: ...

    async def return_to_launch(self, *, wait: bool = True) -> CommandResult: ...


class FenceLike(Protocol):
    async def install(self, polygons: Sequence[FencePolygon], alt_max_m: float) -> float: ...


class VehicleLike(Protocol):
    @property
    def telemetry(self) -> TelemetryLike: ...

    @property
    def action(self) -> ActionLike: ...

    @property
    def fence(self) -> FenceLike: ...

    async def wait_ready(self) -> Telemetry: ...


class PeerLike(Protocol):
    @property
    def alive(self) -> bool: ...

    @property
    def state(self) -> VehicleState | None: ...


class MeshLike(Protocol):
    """The parts of the map mesh the agent uses."""

    @property
    def fusion(self) -> FusionMap: ...

    @property
    def peers(self) -> Mapping[int, PeerLike]: ...

    @property
    def return_requested(self) -> bool: ...

    def record_visit(self, cell: tuple[int, int]) -> bool: ...

    def record_obstacles(self, cells: Sequence[tuple[int, int]]) -> int: ...

    def publish_state(self, state: VehicleState) -> None: ...

    def claim(self, cell: tuple[int, int], *, priority: int = 0) -> bool: ...

    def release_claim(self) -> None: ...

    def claimed_by_others(self) -> set[Cell]: ...

    def on_member_lost(self, callback: Callable[[int], None]) -> None: ...

    def on_member_joined(self, callback: Callable[[int], None]) -> None: ...


class GridFrameLike(Protocol):
    """The area's grid frame: local metres (x east, y north) and fractional grid cells."""

    def latlon_to_xy(self, latlon: npt.ArrayLike) -> npt.NDArray[np.float64]: ...

    def xy_to_rc(self, xy: npt.ArrayLike) -> npt.NDArray[np.float64]: ...


class AreaLike(Protocol):
    """The parts of the mission area the agent uses."""

    @property
    def frame(self) -> GridFrameLike: ...

    @property
    def shape(self) -> tuple[int, int]: ...

    @property
    def cell_size_m(self) -> float: ...

    def cell_to_latlon(self, cell: tuple[int, int]) -> tuple[float, float]: ...

    def latlon_to_cell(self, lat_deg: float, lon_deg: float) -> tuple[int, int] | None: ...
