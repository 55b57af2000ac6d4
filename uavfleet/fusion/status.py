"""What a node knows and reports of the mesh: :class:`PeerInfo` (``Mesh.peers``) and the info
document (``Mesh.info``, served on ``info/<node>``, read by ``mesh status``): the vehicles it
knows, its daemons, its map's size and its counters."""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

from uavfleet.core.fusion import FusionMap
from uavfleet.core.grid import Cell
from uavfleet.fusion.codec import VehicleState


@dataclass(frozen=True, slots=True)
class PeerInfo:
    """What this node knows of another vehicle. ``last_seen_s`` is ``time.monotonic()``."""

    state: VehicleState
    last_seen_s: float
    alive: bool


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


def node_report(
    node: str,
    vehicle_id: int | None,
    mode: str,
    fusion: FusionMap | None,
    vehicles: dict[str, Any],
    daemons: set[str],
    return_requested: bool,
    counters: Mapping[str, int],
) -> dict[str, Any]:
    """One node's whole report; ``fusion`` None: an observer that has not learnt the grid."""
    return {
        "node": node,
        "vehicle_id": vehicle_id,
        "mode": mode,
        "vehicles": vehicles,
        "daemons": sorted(daemons),
        "shape": list(fusion.shape) if fusion is not None else None,
        "num_agents": fusion.num_agents if fusion is not None else None,
        "explored_cells": int(fusion.explored.sum()) if fusion is not None else 0,
        "cells": fusion.explored.size if fusion is not None else 0,
        "return_requested": return_requested,
        "counters": dict(counters),
    }
