"""End-to-end fixtures: a small field and the policy the fleet flies."""

from __future__ import annotations

import json
import os
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
SHIPPED = REPO / "policies" / "paper-20x20"


def flight_policy() -> str:
    """``$UAVFLEET_E2E_POLICY`` if set, else the shipped policy when it is there, else the greedy
    baseline (the same code path but for the network)."""
    chosen = os.environ.get("UAVFLEET_E2E_POLICY")
    if chosen:
        return chosen
    return str(SHIPPED) if (SHIPPED / "policy.pt").exists() else "baseline:greedy"


def write_field(
    path: Path, rows: int, cols: int, cell_size_m: float, obstacles: list[str] | None = None
) -> Path:
    """An origin-JSON area of ``rows x cols`` cells, base in the south-west corner."""
    data = {
        "version": 1,
        "name": path.stem,
        "origin": {"lat_deg": -35.36210, "lon_deg": 149.16420},
        "cell_size_m": cell_size_m,
        "rows": rows,
        "cols": cols,
        "heading_deg": 0,
        "base": [rows - 1, 0],
        "obstacles": obstacles or ["." * cols] * rows,
    }
    path.write_text(json.dumps(data))
    return path


@pytest.fixture
def field_5x6(tmp_path: Path) -> Path:
    """5x6 cells of 10 m, one no-fly cell, base in the south-west corner: 29 cells to cover."""
    obstacles = ["......", "......", "...#..", "......", "......"]
    return write_field(tmp_path / "field.json", 5, 6, 10, obstacles)
