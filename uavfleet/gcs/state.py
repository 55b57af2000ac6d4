"""The ground station's state document: what the page draws and ``GET /api/state`` returns.

One builder for the live view and the replay, so both serve the same JSON (docs/gcs.md).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt

from uavfleet.geo import Area
from uavfleet.geo.export import PALETTE, area_geojson

SCHEMA = 1
#: Cell values in ``cells``: an obstacle found in flight (sensed, not declared), an obstacle
#: of the area file (outside the area or no-fly), a cell nobody covered.
DISCOVERED, OBSTACLE, UNCOVERED = -3, -2, -1
#: Trail points kept per vehicle (the newest).
TRAIL_MAX = 500


@dataclass
class VehicleView:
    """One vehicle as the station knows it."""

    id: int
    lat: float | None = None
    lon: float | None = None
    alt_m: float | None = None
    phase: str = "unknown"
    mode: str | None = None
    battery_pct: float | None = None
    link_age_s: float | None = None
    cell: tuple[int, int] | None = None
    claim: tuple[int, int] | None = None
    alive: bool = True
    trail: list[tuple[float, float]] = field(default_factory=list)

    def to_json(self) -> dict[str, Any]:
        return {
            "id": self.id,
            "lat": _round(self.lat, 8),
            "lon": _round(self.lon, 8),
            "alt_m": _round(self.alt_m, 2),
            "phase": self.phase,
            "mode": self.mode,
            "battery_pct": _round(self.battery_pct, 1),
            "link_age_s": _round(self.link_age_s, 2),
            "cell": list(self.cell) if self.cell is not None else None,
            "claim": list(self.claim) if self.claim is not None else None,
            "alive": self.alive,
            "colour": PALETTE[self.id % len(PALETTE)],
            "trail": [[round(a, 8), round(b, 8)] for a, b in self.trail[-TRAIL_MAX:]],
        }


def _round(value: float | None, digits: int) -> float | None:
    return None if value is None else round(float(value), digits)


def cell_values(
    area: Area,
    owner: npt.NDArray[np.integer[Any]] | None,
    discovered: npt.NDArray[np.bool_] | None = None,
) -> list[list[int]]:
    """``rows x cols`` ints: the covering vehicle, :data:`UNCOVERED`, :data:`OBSTACLE` or
    :data:`DISCOVERED`."""
    cells = np.full(area.shape, UNCOVERED, dtype=np.int64)
    if owner is not None:
        cells[:] = owner
    if discovered is not None:
        cells[discovered] = DISCOVERED
    cells[area.obstacles] = OBSTACLE
    rows: list[list[int]] = cells.tolist()
    return rows


def coverage(area: Area, owner: npt.NDArray[np.integer[Any]] | None) -> tuple[float, int]:
    """(covered share of the free cells, rounded as the demo's summary rounds it; covered)."""
    free = ~area.obstacles
    covered = 0 if owner is None else int(((owner >= 0) & free).sum())
    return round(covered / max(1, int(free.sum())), 4), covered


def build_state(
    area: Area,
    mission: str,
    owner: npt.NDArray[np.integer[Any]] | None,
    vehicles: Sequence[VehicleView],
    *,
    mode: str,
    elapsed_s: float | None,
    with_area: bool = True,
    discovered: npt.NDArray[np.bool_] | None = None,
    extra: dict[str, Any] | None = None,
) -> dict[str, Any]:
    """The state document (``with_area=False``: without the area's GeoJSON, for pushes)."""
    share, covered = coverage(area, owner)
    state: dict[str, Any] = {
        "schema": SCHEMA,
        "mission": mission,
        "mode": mode,
        "elapsed_s": _round(elapsed_s, 2),
        "coverage": share,
        "covered_cells": covered,
        "free_cells": area.free_cells,
        "grid": {
            "rows": area.rows,
            "cols": area.cols,
            "cell_size_m": area.cell_size_m,
            "heading_deg": area.heading_deg,
            "origin": [area.origin_lat_deg, area.origin_lon_deg],
            "base": list(area.base_cell),
        },
        "cells": cell_values(area, owner, discovered),
        "vehicles": [v.to_json() for v in sorted(vehicles, key=lambda v: v.id)],
        **(extra or {}),
    }
    if with_area:
        state["area"] = area_geojson(area)
    return state
