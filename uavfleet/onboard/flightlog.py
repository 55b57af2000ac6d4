"""The flight log: one JSON object per line, one file per vehicle.

Every record has ``t`` (seconds since the log opened, monotonic), ``wall`` (Unix time, for lining
logs of several vehicles up), ``vehicle`` (the agent id) and ``event``. Events and their fields:

* ``start``: mission, area shape, policy, grid, fleet size, altitude layer.
* ``phase``: ``phase`` (a :class:`~uavfleet.onboard.phases.FlightPhase` value: takeoff,
  exploring, returning, link-lost, failsafe, landing, landed, stopped), ``reason``.
* ``decision``: ``cell``, ``action``, ``target``, ``policy_action``, ``fallback`` (bool),
  ``illegal`` (the policy asked for a masked move), ``decide_ms``.
* ``claim``: ``cell``, ``granted`` (bool).
* ``visit``: ``cell`` on arrival, ``new`` (first time in this vehicle's fused map), ``coverage``.
* ``sense``: ``cell`` (where the proximity scan was taken), ``obstacles`` (the cells it added to
  the map) or ``error`` (no fresh scan in time).
* ``position``: ``lat_deg``, ``lon_deg``, ``alt_m``, ``battery_pct`` (sampled, not every message).
* ``fence``: ``what`` (installed), ``polygons``, ``alt_max_m``, ``took_s``: the geofence the
  autopilot holds, before take-off.
* ``battery``: ``battery_pct``, ``cost_home_pct``, ``per_m``, ``per_s`` when a return is decided.
* ``mesh``: ``what`` (member-lost, return-requested, ...), ``peer``.
* ``link``: ``what`` (lost, back), ``age_s``.
* ``error``: ``message``.
* ``summary``: the end of mission figures (see :class:`uavfleet.onboard.settings.FlightSummary`).
"""

from __future__ import annotations

import json
import math
import time
from collections.abc import Iterator
from pathlib import Path
from types import TracebackType
from typing import IO, Any

from uavfleet.core import UavfleetError


class FlightLog:
    """Appends JSON lines to ``path`` (or keeps them only in memory when ``path`` is None).

    Lines are flushed as written: a log must survive the process being killed mid-flight.
    """

    def __init__(self, path: str | Path | None, vehicle: int, *, keep: bool = False) -> None:
        self.vehicle = vehicle
        self.path = Path(path) if path is not None else None
        self.records: list[dict[str, Any]] = []
        self._keep = keep or path is None
        self._t0 = time.monotonic()
        self._file: IO[str] | None = None
        if self.path is not None:
            try:
                self.path.parent.mkdir(parents=True, exist_ok=True)
                self._file = self.path.open("a", encoding="utf-8")
            except OSError as exc:
                raise UavfleetError(
                    f"cannot write the flight log {self.path}: {exc.strerror}"
                ) from None

    def write(self, event: str, **fields: Any) -> dict[str, Any]:
        record: dict[str, Any] = {
            "t": round(time.monotonic() - self._t0, 4),
            "wall": round(time.time(), 4),
            "vehicle": self.vehicle,
            "event": event,
            **fields,
        }
        if self._file is not None:
            self._file.write(to_json(record) + "\n")
            self._file.flush()
        if self._keep:
            self.records.append(record)
        return record

    def close(self) -> None:
        if self._file is not None:
            self._file.close()
            self._file = None

    def __enter__(self) -> FlightLog:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()


def to_json(value: Any) -> str:
    """``value`` as strict JSON text: numpy values as lists and numbers, and a NaN or an
    infinity (a reading the vehicle did not have) as null, never the bare ``NaN`` that JSON
    readers refuse."""
    try:
        return json.dumps(value, default=_jsonable, allow_nan=False)
    except ValueError:
        return json.dumps(_finite(value), default=_jsonable, allow_nan=False)


def _finite(value: Any) -> Any:
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {k: _finite(v) for k, v in value.items()}
    if isinstance(value, list | tuple | set | frozenset):
        return [_finite(v) for v in value]
    if hasattr(value, "tolist"):
        return _finite(value.tolist())
    return value


def _jsonable(value: Any) -> Any:
    if hasattr(value, "tolist"):
        return value.tolist()
    if isinstance(value, set | frozenset | tuple):
        return list(value)
    return str(value)


def read_flight_log(path: str | Path) -> Iterator[dict[str, Any]]:
    """The records of a flight log; a torn last line (the writer was killed) is skipped."""
    with Path(path).open(encoding="utf-8") as f:
        for line in f:
            line = line.strip()
            if not line:
                continue
            try:
                record = json.loads(line)
            except json.JSONDecodeError:
                continue
            if isinstance(record, dict):
                yield record
