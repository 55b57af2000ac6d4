"""A mission's results from its flight logs: the summary, the coverage figure, the GeoJSON.

Used by ``uavfleet demo`` (and its tests) after the agents have landed, and for progress while
they fly. Works from the logs alone, so it tells what the vehicles actually flew. The figure is
:mod:`uavfleet.demo.figure`.
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from uavfleet.demo.figure import FOUND_FILL, save_tracks_figure
from uavfleet.geo.export import cells_geojson
from uavfleet.onboard.flightlog import read_flight_log


@dataclass
class VehicleLog:
    """What one vehicle's flight log says."""

    vehicle: int
    visits: list[tuple[float, tuple[int, int]]] = field(default_factory=list)
    """(wall time, cell) on each arrival, in order."""
    phase: str = "starting"
    phase_wall: float | None = None
    first_exploring_wall: float | None = None
    landed_wall: float | None = None
    summary: dict[str, Any] | None = None
    error: str | None = None
    records: int = 0
    sensed: set[tuple[int, int]] = field(default_factory=set)
    """Obstacle cells found in flight: its own scans' finds, and its map's at the end."""

    @property
    def track(self) -> list[tuple[int, int]]:
        return [cell for _, cell in self.visits]


def read_vehicle_log(path: str | Path, vehicle: int) -> VehicleLog:
    """Parse one flight log (a missing file reads as a vehicle that has not started)."""
    out = VehicleLog(vehicle)
    path = Path(path)
    if not path.exists():
        return out
    for rec in read_flight_log(path):
        out.records += 1
        event, wall = rec.get("event"), float(rec.get("wall", 0.0))
        if event == "visit":
            r, c = rec["cell"]
            out.visits.append((wall, (int(r), int(c))))
        elif event == "phase":
            out.phase, out.phase_wall = str(rec.get("phase")), wall
            if out.phase == "exploring" and out.first_exploring_wall is None:
                out.first_exploring_wall = wall
            if out.phase == "landed":
                out.landed_wall = wall
        elif event == "sense":
            out.sensed.update((int(r), int(c)) for r, c in rec.get("obstacles", []))
        elif event == "summary":
            out.summary = rec
            out.sensed.update((int(r), int(c)) for r, c in rec.get("obstacles_known", []))
        elif event == "error":
            out.error = str(rec.get("message"))
    return out


def owner_map(logs: Sequence[VehicleLog], shape: tuple[int, int]) -> npt.NDArray[np.int16]:
    """``int16 [rows, cols]``: the vehicle that first reached each cell (-1: nobody)."""
    owner = np.full(shape, -1, dtype=np.int16)
    first = np.full(shape, np.inf)
    for vlog in logs:
        for wall, (r, c) in vlog.visits:
            if wall < first[r, c]:
                first[r, c], owner[r, c] = wall, vlog.vehicle
    return owner


def discovered(logs: Sequence[VehicleLog]) -> list[tuple[int, int]]:
    """Obstacle cells the fleet found in flight (any vehicle's log), row-major."""
    return sorted(set().union(*(v.sensed for v in logs)))


def coverage_of(logs: Sequence[VehicleLog], obstacles: npt.NDArray[np.bool_]) -> float:
    covered = owner_map(logs, obstacles.shape) >= 0
    free = ~obstacles
    return float((covered & free).sum() / max(1, int(free.sum())))


def mission_summary(
    logs: Sequence[VehicleLog],
    obstacles: npt.NDArray[np.bool_],
    *,
    time_scale: float = 1.0,
    extra: Mapping[str, Any] | None = None,
) -> dict[str, Any]:
    """The demo's ``summary.json``: coverage, overlap (the share of explored cells that more
    than one vehicle visited, as the simulator counts it), mission time, cells per vehicle (cells
    each vehicle covered first, as the simulator's ``cells_per_agent``), who landed at base,
    fallback decisions, and per-vehicle details. Times are vehicle seconds (wall seconds times
    the mock vehicles' time scale) unless named ``wall``."""
    owner = owner_map(logs, obstacles.shape)
    explored = owner >= 0
    free_count = int((~obstacles).sum())
    coverage = float((explored & ~obstacles).sum() / max(1, free_count))
    overlap = float((_visitors(logs, obstacles.shape) > 1).sum() / max(1, int(explored.sum())))
    starts = [v.first_exploring_wall for v in logs if v.first_exploring_wall is not None]
    t0 = min(starts) if starts else None
    covered_at = _covered_at(logs, free_count) if coverage >= 1.0 and t0 is not None else None
    landed = [v.landed_wall for v in logs if v.landed_wall is not None]
    end = max(landed) if landed and len(landed) == len(logs) else None

    def span(t: float | None) -> float | None:
        return None if t is None or t0 is None else round((t - t0) * time_scale, 3)

    out: dict[str, Any] = {
        "coverage": round(coverage, 4),
        "overlap": round(overlap, 4),
        "mission_time_s": span(end),
        "coverage_time_s": span(covered_at),
        "wall_time_s": None if end is None or t0 is None else round(end - t0, 3),
        "time_scale": time_scale,
        "cells_per_vehicle": [int((owner == v.vehicle).sum()) for v in logs],
        "returned": sorted(v.vehicle for v in logs if (v.summary or {}).get("landed_at_base")),
        "fallback_decisions": sum(
            int((v.summary or {}).get("fallback_decisions", 0)) for v in logs
        ),
        "free_cells": free_count,
        "obstacles_discovered": [list(c) for c in discovered(logs)],
        "vehicles": {str(v.vehicle): _vehicle_details(v, owner) for v in logs},
    }
    if extra:
        out.update(extra)
    return out


def _visitors(logs: Sequence[VehicleLog], shape: tuple[int, ...]) -> npt.NDArray[np.int32]:
    """``int32 [rows, cols]``: how many vehicles visited each cell (at least once)."""
    visitors = np.zeros(shape, dtype=np.int32)
    for vlog in logs:
        for r, c in {cell for _, cell in vlog.visits}:
            visitors[r, c] += 1
    return visitors


def _covered_at(logs: Sequence[VehicleLog], free_count: int) -> float | None:
    """The wall time of the visit that completed coverage (the ``free_count``-th cell)."""
    seen: set[tuple[int, int]] = set()
    for wall, cell in sorted((w, c) for v in logs for w, c in v.visits):
        seen.add(cell)
        if len(seen) >= free_count:
            return wall
    return None


def _vehicle_details(v: VehicleLog, owner: npt.NDArray[np.int16]) -> dict[str, Any]:
    s = v.summary or {}
    return {
        "cells_first": int((owner == v.vehicle).sum()),
        "cells_visited": len({c for _, c in v.visits}),
        "moves": s.get("moves"),
        "decisions": s.get("decisions"),
        "fallback_decisions": s.get("fallback_decisions"),
        "return_reason": s.get("return_reason"),
        "landed_at_base": bool(s.get("landed_at_base", False)),
        "distance_m": s.get("distance_m"),
        "battery_end_pct": s.get("battery_end_pct"),
        "decide_ms_median": s.get("decide_ms_median"),
        "final_phase": v.phase,
        "error": v.error,
    }


def mark_obstacles(geo: dict[str, Any], found: Sequence[tuple[int, int]]) -> None:
    """Tell declared and discovered obstacles apart in a tracks GeoJSON (in place): each cell
    feature's ``obstacle`` is ``"declared"``, ``"discovered"`` (found in flight, filled red) or
    false."""
    found_set = set(found)
    for feature in geo["features"]:
        props = feature["properties"]
        if props.get("role") != "cell":
            continue
        if props.get("obstacle"):
            props["obstacle"] = "declared"
        elif (props["row"], props["col"]) in found_set:
            props.update({"obstacle": "discovered", "fill": FOUND_FILL, "fill-opacity": 0.6})


def write_outputs(
    out_dir: str | Path,
    area: Any,
    logs: Sequence[VehicleLog],
    summary: Mapping[str, Any],
) -> dict[str, Path]:
    """``summary.json``, ``tracks.png``, ``tracks.geojson`` and ``tracks.kml`` under
    ``out_dir``."""
    from uavfleet.geo.kml_export import flight_kml

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    owner = owner_map(logs, area.shape)
    tracks = [v.track for v in logs]
    paths = {
        "summary": out / "summary.json",
        "png": out / "tracks.png",
        "geojson": out / "tracks.geojson",
        "kml": out / "tracks.kml",
    }
    paths["summary"].write_text(json.dumps(summary, indent=2) + "\n")
    cov = summary.get("coverage", 0.0)
    found = discovered(logs)
    save_tracks_figure(
        paths["png"],
        area,
        owner,
        tracks,
        title=f"{area.name}: coverage {cov:.0%} by vehicle",
        found=found,
    )
    geo = cells_geojson(area, owner.astype(np.int64), tracks)
    mark_obstacles(geo, found)
    paths["geojson"].write_text(json.dumps(geo) + "\n")
    paths["kml"].write_text(flight_kml(area, owner, tracks), encoding="utf-8")
    return paths
