"""The live view: a vehicle-less observer on the mission's mesh, turned into the state document.

The station joins the mesh as a client, like ``uavfleet mesh status``; it records nothing of its
own. Vehicles report their cell (not a GPS fix), so a vehicle is drawn at its cell's centre, at
its altitude layer (``alt_m + layer * alt_sep_m``, the ``uavfleet fly`` defaults).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from uavfleet.core.fusion import FusionMap
from uavfleet.core.observation import Phase
from uavfleet.fusion.config import MeshConfig
from uavfleet.fusion.mesh import Mesh
from uavfleet.fusion.recall import RecallResult, recall
from uavfleet.gcs.state import TRAIL_MAX, VehicleView, build_state
from uavfleet.geo import Area


@dataclass(frozen=True, slots=True)
class Altitudes:
    """How the fleet stacks its layers (as ``uavfleet fly --alt-m --alt-sep-m``)."""

    alt_m: float = 20.0
    alt_sep_m: float = 3.0


def owner_of(
    visits: npt.NDArray[np.uint16], explored: npt.NDArray[np.bool_]
) -> npt.NDArray[np.int64]:
    """The vehicle that visited each explored cell most (the lowest id on a tie), -1 elsewhere."""
    owner: npt.NDArray[np.int64] = np.argmax(visits, axis=0).astype(np.int64)
    owner[~explored] = -1
    return owner


class LiveFeed:
    """The mesh observer behind ``uavfleet gcs --connect``. Runs on the event loop."""

    def __init__(self, area: Area, config: MeshConfig, altitudes: Altitudes = Altitudes()):
        if config.vehicle_id is not None:
            raise ValueError("the ground station observes; it is no vehicle")
        self.area = area
        self.config = config
        self.altitudes = altitudes
        self.mesh: Mesh | None = None
        self.warning: str | None = None
        self._trails: dict[int, list[tuple[float, float]]] = {}
        self._last_cell: dict[int, tuple[int, int]] = {}
        self._t0: float | None = None

    async def open(self) -> None:
        self.mesh = await Mesh.open(self.config)

    async def close(self) -> None:
        if self.mesh is not None:
            await self.mesh.close()

    def on_change(self, callback: Callable[[], None]) -> None:
        """``callback()`` whenever the fused map changes (the server pushes then)."""
        assert self.mesh is not None
        self.mesh.on_map_changed(callback)

    async def recall(self, vehicle: int | None, timeout_s: float) -> RecallResult:
        assert self.mesh is not None
        where = f"mission {self.config.mission!r} on {', '.join(self.config.connect)}"
        return await recall(self.mesh, vehicle, timeout_s, where)

    def _map(self) -> FusionMap | None:
        """The fused map, when it is of this area's grid."""
        mesh = self.mesh
        if mesh is None or not mesh.has_map:
            return None
        fmap = mesh.fusion
        if fmap.shape != self.area.shape:
            self.warning = (
                f"the mesh maps a {fmap.shape[0]}x{fmap.shape[1]} grid; the area is "
                f"{self.area.rows}x{self.area.cols} (another area file?)"
            )
            return None
        return fmap

    def vehicles(self) -> list[VehicleView]:
        mesh = self.mesh
        if mesh is None:
            return []
        now = time.monotonic()
        views = []
        for vid, peer in mesh.peers.items():
            state = peer.state
            cell = (int(state.cell[0]), int(state.cell[1]))
            if not self.area.in_grid(cell):
                continue
            if self._t0 is None:
                self._t0 = now
            lat, lon = self.area.cell_to_latlon(cell)
            trail = self._trails.setdefault(vid, [])
            if self._last_cell.get(vid) != cell:
                self._last_cell[vid] = cell
                trail.append((lat, lon))
                del trail[:-TRAIL_MAX]
            claim = mesh.claim_of(vid)
            views.append(
                VehicleView(
                    id=vid,
                    lat=lat,
                    lon=lon,
                    alt_m=self.altitudes.alt_m + state.alt_layer * self.altitudes.alt_sep_m,
                    phase=_phase_name(state.phase),
                    mode=state.mode or None,
                    battery_pct=state.battery_pct,
                    link_age_s=max(0.0, now - peer.last_seen_s),
                    cell=cell,
                    claim=(int(claim[0]), int(claim[1])) if claim is not None else None,
                    alive=peer.alive,
                    trail=list(trail),
                )
            )
        return views

    def state(self, *, with_area: bool = True) -> dict[str, Any]:
        vehicles = self.vehicles()
        elapsed = None if self._t0 is None else time.monotonic() - self._t0
        fmap = self._map()
        return build_state(
            self.area,
            self.config.mission,
            None if fmap is None else owner_of(fmap.visits, fmap.explored),
            vehicles,
            discovered=None if fmap is None else fmap.obstacles,
            mode="live",
            elapsed_s=elapsed,
            with_area=with_area,
            extra={"warning": self.warning, "commands": True},
        )


def _phase_name(value: int) -> str:
    try:
        return Phase(value).name.lower()
    except ValueError:
        return f"phase {value}"
