"""End-to-end fixtures: a small field, the policy the fleet flies and one flight of it."""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

import pytest

from uavfleet.demo.config import DemoConfig
from uavfleet.demo.faults import parse_faults
from uavfleet.demo.mission import run_demo

REPO = Path(__file__).resolve().parents[2]
SHIPPED = REPO / "policies" / "paper-20x20"
#: Vehicle seconds per wall second of the loopback fleets.
SCALE = 10.0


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


def demo_config(
    area: Path,
    out: Path,
    faults: tuple[str, ...] | list[str] = (),
    uavs: int = 3,
    timeout_s: float = 90.0,
    hidden: Path | None = None,
    policy: str | None = None,
) -> DemoConfig:
    """A quiet loopback demo of ``area`` at SCALE with the flight policy unless one is given."""
    return DemoConfig(
        hidden_obstacles=hidden,
        uavs=uavs,
        area=area,
        policy=policy or flight_policy(),
        faults=parse_faults(list(faults), uavs),
        time_scale=SCALE,
        out=out,
        timeout_s=timeout_s,
        progress=False,
    )


def _write_field_5x6(folder: Path) -> Path:
    obstacles = ["......", "......", "...#..", "......", "......"]
    return write_field(folder / "field.json", 5, 6, 10, obstacles)


@pytest.fixture
def field_5x6(tmp_path: Path) -> Path:
    """5x6 cells of 10 m, one no-fly cell, base in the south-west corner: 29 cells to cover."""
    return _write_field_5x6(tmp_path)


@pytest.fixture(scope="session")
def clean_flight(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path, dict[str, Any]]:
    """One fault-free demo of the 5x6 field with the flight policy, shared by the tests that only
    read what it left: (the field file, the output folder, the summary)."""
    where = tmp_path_factory.mktemp("clean-flight")
    field = _write_field_5x6(where)
    return field, where / "out", run_demo(demo_config(field, where / "out"))
