import json

import pytest

from tests.onboard.conftest import write_area
from uavfleet.demo.report import mission_summary, read_vehicle_log, write_outputs
from uavfleet.geo import load_area
from uavfleet.onboard.flightlog import FlightLog


def fake_mission(tmp_path, area):
    """Two vehicles' logs as the agent writes them: both visit (0, 1), vehicle 0 first, and
    vehicle 1 twice (one overlapping cell)."""
    tracks = {0: [(1, 0), (0, 0), (0, 1)], 1: [(1, 1), (0, 1), (0, 2), (0, 1)]}
    for vid, cells in tracks.items():
        with FlightLog(tmp_path / f"uav_{vid}.jsonl", vid) as log:
            log.write("phase", phase="exploring")
            for cell in cells:
                log.write("visit", cell=cell, new=True, coverage=0.0)
            log.write("phase", phase="landed")
            log.write("summary", fallback_decisions=vid + 1, landed_at_base=vid == 0)
    return [read_vehicle_log(tmp_path / f"uav_{v}.jsonl", v) for v in (0, 1)]


def test_summary_counts_first_coverage_overlap_and_returns(tmp_path):
    area = load_area(write_area(tmp_path / "a.json", ["...", "..#"], (1, 0)))
    logs = fake_mission(tmp_path, area)
    s = mission_summary(logs, area.obstacles, time_scale=4.0)
    assert s["coverage"] == 1.0 and s["free_cells"] == 5
    assert s["cells_per_vehicle"] == [3, 2]  # (0, 1) went to vehicle 0, which got there first
    assert s["overlap"] == pytest.approx(1 / 5)
    assert s["returned"] == [0] and s["fallback_decisions"] == 3
    assert s["mission_time_s"] >= s["coverage_time_s"] >= 0
    paths = write_outputs(tmp_path / "out", area, logs, s)
    assert paths["png"].read_bytes()[:4] == b"\x89PNG"
    geo = json.loads(paths["geojson"].read_text())
    tracks = [f for f in geo["features"] if f["properties"].get("role") == "track"]
    assert len(tracks) == 2
    assert paths["kml"].read_text().count("<Placemark>") == 5 + 2 + 2  # cells, tracks, grid+base
    assert json.loads(paths["summary"].read_text())["cells_per_vehicle"] == [3, 2]
