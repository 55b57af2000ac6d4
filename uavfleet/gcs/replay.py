"""Replay: the state document at any moment of one or more ``uavfleet fly`` flight logs.

Logs are lined up by their ``wall`` clock; time 0 is the first record of any of them. A cell
belongs to the vehicle that reached it first (as the demo's summary counts it).
"""

from __future__ import annotations

import bisect
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from uavfleet.core.errors import UavfleetError
from uavfleet.gcs.state import TRAIL_MAX, VehicleView, build_state
from uavfleet.geo import Area
from uavfleet.onboard.flightlog import read_flight_log


class ReplayError(UavfleetError):
    """A flight log that cannot be replayed."""


@dataclass
class _Track:
    """One vehicle's log as sorted event lists (times relative to the replay's start)."""

    vehicle: int
    positions: list[tuple[float, float, float, float | None, float | None, str | None]] = field(
        default_factory=list
    )  # t, lat, lon, alt_m, battery_pct, mode
    visits: list[tuple[float, tuple[int, int]]] = field(default_factory=list)
    phases: list[tuple[float, str]] = field(default_factory=list)
    claims: list[tuple[float, tuple[int, int] | None]] = field(default_factory=list)
    heard: list[float] = field(default_factory=list)


def _latest(items: Sequence[tuple[Any, ...]], t: float) -> tuple[Any, ...] | None:
    i = bisect.bisect_right([item[0] for item in items], t)
    return items[i - 1] if i else None


class Replay:
    """Flight logs held in memory; :meth:`state` answers for any time in ``[0, duration_s]``."""

    def __init__(self, paths: Sequence[Path], area: Area | None = None) -> None:
        records: list[dict[str, Any]] = []
        for path in paths:
            try:
                got = [r for r in read_flight_log(path) if isinstance(r.get("wall"), int | float)]
            except OSError as exc:
                raise ReplayError(f"cannot read flight log {path}: {exc.strerror}") from None
            except UnicodeDecodeError:
                raise ReplayError(f"{path} is not a flight log (not UTF-8 text)") from None
            if not any(r.get("event") == "start" for r in got):
                raise ReplayError(f"{path} is not a uavfleet fly log (no start record)")
            records.extend(got)
        self.mission = next(str(r.get("mission")) for r in records if r.get("event") == "start")
        self.area = area if area is not None else _area_of(records, paths)
        self.t0 = min(float(r["wall"]) for r in records)
        self.duration_s = max(float(r["wall"]) for r in records) - self.t0
        self.tracks: dict[int, _Track] = {}
        for rec in sorted(records, key=lambda r: float(r["wall"])):
            self._add(rec)

    def _add(self, rec: dict[str, Any]) -> None:
        vid = rec.get("vehicle")
        if not isinstance(vid, int) or isinstance(vid, bool) or vid < 0:
            return
        track = self.tracks.setdefault(vid, _Track(vid))
        t, event = float(rec["wall"]) - self.t0, rec.get("event")
        track.heard.append(t)
        cell = _cell(rec.get("cell"))
        if event == "position" and isinstance(rec.get("lat_deg"), int | float):
            track.positions.append(
                (t, float(rec["lat_deg"]), float(rec["lon_deg"]), rec.get("alt_m"),
                 rec.get("battery_pct"), rec.get("mode"))
            )  # fmt: skip
        elif event == "visit" and cell is not None and self.area.in_grid(cell):
            track.visits.append((t, cell))
        elif event == "phase" and rec.get("phase"):
            track.phases.append((t, str(rec["phase"])))
        elif event == "claim" and rec.get("granted"):
            track.claims.append((t, cell))

    def owner(self, t: float) -> np.ndarray[Any, np.dtype[np.int64]]:
        owner = np.full(self.area.shape, -1, dtype=np.int64)
        first = np.full(self.area.shape, np.inf)
        for track in self.tracks.values():
            for when, (r, c) in track.visits:
                if when > t:
                    break
                if when < first[r, c]:
                    first[r, c], owner[r, c] = when, track.vehicle
        return owner

    def vehicle(self, track: _Track, t: float) -> VehicleView:
        view = VehicleView(id=track.vehicle)
        visit = _latest(track.visits, t)
        if visit is not None:
            view.cell = visit[1]
            view.lat, view.lon = self.area.cell_to_latlon(visit[1])
        pos = _latest(track.positions, t)
        if pos is not None:
            _, view.lat, view.lon, view.alt_m, view.battery_pct, view.mode = pos
        phase = _latest(track.phases, t)
        view.phase = phase[1] if phase is not None else "starting"
        claim = _latest(track.claims, t)
        view.claim = claim[1] if claim is not None else None
        heard = bisect.bisect_right(track.heard, t)
        view.link_age_s = t - track.heard[heard - 1] if heard else None
        upto = [p for p in track.positions if p[0] <= t][-TRAIL_MAX:]
        view.trail = [(p[1], p[2]) for p in upto]
        return view

    def state(self, t: float | None = None, *, with_area: bool = True) -> dict[str, Any]:
        """The state at ``t`` seconds into the logs (None: their end)."""
        t = self.duration_s if t is None else min(max(0.0, t), self.duration_s)
        vehicles = [self.vehicle(track, t) for track in self.tracks.values()]
        return build_state(
            self.area,
            self.mission,
            self.owner(t),
            vehicles,
            mode="replay",
            elapsed_s=t,
            with_area=with_area,
            extra={"replay": {"t": round(t, 3), "duration_s": round(self.duration_s, 3)}},
        )


def _cell(value: Any) -> tuple[int, int] | None:
    if (
        isinstance(value, list)
        and len(value) == 2
        and all(isinstance(v, int) and not isinstance(v, bool) for v in value)
    ):
        return (value[0], value[1])
    return None


def _area_of(records: Sequence[dict[str, Any]], paths: Sequence[Path]) -> Area:
    """The area the first log's start record names (``--area`` overrides it)."""
    from uavfleet.geo import load_area

    named = next((r.get("area") for r in records if r.get("event") == "start"), None)
    if not isinstance(named, str):
        raise ReplayError(f"{paths[0]} names no area; pass --area FILE")
    if not Path(named).exists():
        raise ReplayError(f"the logs fly area {named}, which is not here; pass --area FILE")
    return load_area(named)
