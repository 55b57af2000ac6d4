"""Helpers for the agent's tests: small area files, free ports, in-process mock vehicles."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

#: Canberra, next to ArduPilot's SITL home.
ORIGIN = {"lat_deg": -35.36210, "lon_deg": 149.16420}


def write_area(
    path: Path, grid: list[str], base: tuple[int, int], cell_size_m: float = 10.0
) -> Path:
    """An origin-form area file from row strings ('#' no-fly)."""
    data = {
        "version": 1,
        "name": path.stem,
        "origin": ORIGIN,
        "cell_size_m": cell_size_m,
        "rows": len(grid),
        "cols": len(grid[0]),
        "heading_deg": 0,
        "base": list(base),
        "obstacles": grid,
    }
    path.write_text(json.dumps(data))
    return path


@pytest.fixture
def small_area(tmp_path: Path) -> Path:
    """A 3x4 field with one no-fly cell, base in the south-west corner."""
    return write_area(tmp_path / "small.json", ["....", ".#..", "...."], (2, 0))


def export_random_policy(directory: Path, grid: tuple[int, int]) -> Path:
    """A real exported TorchScript policy (an untrained actor) for ``grid``."""
    from uavfleet.train.export import export_untrained_policy

    return export_untrained_policy(
        directory, grid, command="tests: untrained actor", conv_padding=1
    )
