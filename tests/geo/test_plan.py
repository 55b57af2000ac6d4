"""The QGroundControl .plan export: QGC's field names and versions, and a round trip that gives
back the area's fence (every obstacle cell excluded, every free cell included), rally point and
mission."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from uavfleet.geo import load_area, points_in_polygon
from uavfleet.geo.fence import obstacle_rectangles
from uavfleet.geo.plan import plan_document, read_plan

ROOT = Path(__file__).resolve().parents[2]
AREAS = ROOT / "examples" / "areas"


@settings(max_examples=60, deadline=None)
@given(st.integers(1, 9), st.integers(1, 9), st.data())
def test_the_rectangles_cover_exactly_the_obstacle_cells(rows, cols, data):
    cells = data.draw(st.lists(st.booleans(), min_size=rows * cols, max_size=rows * cols))
    grid = np.array(cells, dtype=bool).reshape(rows, cols)
    covered = np.zeros_like(grid, dtype=np.int64)
    for r0, c0, r1, c1 in obstacle_rectangles(grid):
        covered[r0:r1, c0:c1] += 1
    assert np.array_equal(covered, grid.astype(np.int64))  # all of them, none twice


def test_the_plan_has_qgcs_fields_and_versions():
    doc = plan_document(load_area(AREAS / "demo-field.json"), alt_m=25.0)
    assert doc["fileType"] == "Plan" and doc["version"] == 1
    assert set(doc) == {
        "fileType",
        "version",
        "groundStation",
        "mission",
        "geoFence",
        "rallyPoints",
    }
    mission = doc["mission"]
    assert mission["version"] == 2 and mission["firmwareType"] == 3 and mission["vehicleType"] == 2
    assert {"cruiseSpeed", "hoverSpeed", "plannedHomePosition", "items"} <= set(mission)
    for item in mission["items"]:
        assert item["type"] == "SimpleItem" and len(item["params"]) == 7
        assert {"autoContinue", "command", "doJumpId", "frame"} <= set(item)
    assert [i["command"] for i in mission["items"]] == [22, 16, 20]  # take-off, survey, RTL
    assert mission["items"][0]["params"][6] == 25.0
    fence = doc["geoFence"]
    assert fence["version"] == 2 and fence["circles"] == []
    assert all(p["version"] == 1 and isinstance(p["inclusion"], bool) for p in fence["polygons"])
    assert doc["rallyPoints"]["version"] == 2 and len(doc["rallyPoints"]["points"]) == 1


def _inside(lonlat: np.ndarray, ring) -> np.ndarray:
    closed = np.array([*ring, ring[0]], dtype=np.float64)[:, ::-1]  # [lon, lat], closed
    return points_in_polygon(lonlat, [closed])


def _cell_centres(area) -> np.ndarray:
    rc = np.stack(np.meshgrid(np.arange(area.rows), np.arange(area.cols), indexing="ij"), -1)
    return area.cells_to_latlon(rc.reshape(-1, 2))


def test_a_plan_round_trips_to_the_areas_fence_rally_point_and_mission(tmp_path):
    for name in ("demo-field.json", "orchard_rotated.json", "farm.geojson"):
        area = load_area(AREAS / name)
        out = tmp_path / f"{name}.plan"
        run = subprocess.run(
            [sys.executable, "-m", "uavfleet", "plan", "export", "--area", str(AREAS / name),
             "--out", str(out)],
            cwd=ROOT, capture_output=True, text=True, timeout=60, check=False,
        )  # fmt: skip
        assert run.returncode == 0, run.stderr
        plan = read_plan(out.read_text(), str(out))
        centres = _cell_centres(area)  # [K, 2] lat, lon
        lonlat = centres[:, ::-1]
        inside = _inside(lonlat, plan.fence.inclusion)
        assert inside.all(), name
        excluded = np.zeros(len(centres), dtype=bool)
        for ring in plan.fence.exclusions:
            excluded |= _inside(lonlat, ring)
        assert np.array_equal(excluded, area.obstacles.reshape(-1)), name
        base = area.cell_to_latlon(area.base_cell)
        assert np.allclose(plan.rally[0][:2], base, atol=1e-8)
        assert np.allclose(plan.home[:2], base, atol=1e-8)
        assert plan.commands == (22, 16, 20)
        assert json.loads(out.read_text()) == plan_document(area)


def test_export_refuses_what_it_cannot_write_and_overwrites_nothing(tmp_path):
    def export(*args: str) -> subprocess.CompletedProcess[str]:
        return subprocess.run(
            [sys.executable, "-m", "uavfleet", "plan", "export", *args],
            cwd=ROOT, capture_output=True, text=True, timeout=60, check=False,
        )  # fmt: skip

    area = str(AREAS / "demo-field.json")
    kept = tmp_path / "kept.plan"
    kept.write_text("mine\n")
    cases = [
        (("--area", area, "--out", str(kept)), "exists; pass --force"),
        (("--area", area, "--out", str(tmp_path)), "is a folder"),
        (("--area", area, "--out", str(tmp_path / "no" / "m.plan")), "does not exist"),
        (("--area", str(tmp_path / "none.json"), "--out", str(tmp_path / "m.plan")), "none.json"),
        (("--area", area, "--out", str(tmp_path / "m.plan"), "--alt-m", "nan"), "--alt-m"),
        # a folder no file can be made in (as root too): named as --out, not its temporary
        (("--area", area, "--out", "/proc/m.plan"), "--out /proc/m.plan: cannot write it"),
    ]
    for args, message in cases:
        out = export(*args)
        assert out.returncode == 2 and message in out.stderr.strip().splitlines()[-1], out.stderr
        assert "Traceback" not in out.stderr
    assert kept.read_text() == "mine\n" and not (tmp_path / "m.plan").exists()
    assert export("--area", area, "--out", str(kept), "--force").returncode == 0
    assert read_plan(kept.read_text()).commands == (22, 16, 20)
