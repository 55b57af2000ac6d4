"""What a node reports of the vehicles it knows (the ``vehicles`` part of ``Mesh.info``)."""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping
from typing import Any

from uavfleet.core.grid import Cell
from uavfleet.fusion.codec import VehicleState


def vehicle_row(
    state: VehicleState | None, seen: float | None, alive: bool, claim: Cell | None, now: float
) -> dict[str, Any]:
    """One vehicle as JSON-ready values; ``seen`` and ``now`` are ``time.monotonic()``."""
    return {
        "alive": alive,
        "last_seen_ago_s": round(now - seen, 3) if seen is not None else None,
        "cell": list(state.cell) if state else None,
        "target": list(state.target) if state and state.target else None,
        "mode": state.mode if state else None,
        "battery_pct": state.battery_pct if state else None,
        "phase": state.phase if state else None,
        "claim": list(claim) if claim else None,
    }


def vehicle_rows(
    vids: set[int],
    states: Mapping[int, VehicleState],
    last_seen: Mapping[int, float],
    members: set[int],
    claim_of: Callable[[int], Cell | None],
) -> dict[str, Any]:
    """Every vehicle of ``vids`` by its id (as a string), in id order."""
    now = time.monotonic()
    return {
        str(vid): vehicle_row(
            states.get(vid), last_seen.get(vid), vid in members, claim_of(vid), now
        )
        for vid in sorted(vids)
    }
