"""Whole missions: mock vehicles, map-sharing daemons and agents as separate processes on
loopback (real MAVLink over UDP, real Zenoh over TCP), driven through ``uavfleet demo``."""

from __future__ import annotations

import asyncio
import json

import pytest

from tests.e2e.conftest import demo_config
from uavfleet.demo.mission import run_demo
from uavfleet.onboard.flightlog import read_flight_log

pytestmark = [pytest.mark.e2e, pytest.mark.zenoh, pytest.mark.slow]


async def fly_demo(area, out, faults=(), uavs=3, timeout_s=90.0, hidden=None, policy=None):
    cfg = demo_config(area, out, faults, uavs, timeout_s, hidden, policy)
    # run_demo blocks on its children: keep the event loop (and the timeout) free.
    async with asyncio.timeout(timeout_s + 60):
        return await asyncio.to_thread(run_demo, cfg)


def test_three_vehicles_cover_a_small_area_and_all_return(clean_flight):
    _, out, summary = clean_flight
    assert summary["agent_failures"] == {}
    assert summary["coverage"] == 1.0
    assert summary["returned"] == [0, 1, 2]
    assert sum(summary["cells_per_vehicle"]) == summary["free_cells"] == 29
    assert all(n > 0 for n in summary["cells_per_vehicle"])
    assert summary["mission_time_s"] > summary["coverage_time_s"] > 0
    assert json.loads((out / "summary.json").read_text())["coverage"] == 1.0
    assert (out / "tracks.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    geo = json.loads((out / "tracks.geojson").read_text())
    owners = [
        f["properties"].get("owner")
        for f in geo["features"]
        if f["properties"].get("role") == "cell"
    ]
    assert owners and {o for o in owners if o is not None and o >= 0} == {0, 1, 2}


def hidden_block(area_path, out, r0, c0, r1, c1):
    """A GeoJSON file with one polygon over cells r0..r1 x c0..c1 of the area (not in it)."""
    from uavfleet.geo import load_area

    area = load_area(area_path)
    corners = [(r0, c0), (r0, c1 + 1), (r1 + 1, c1 + 1), (r1 + 1, c0), (r0, c0)]
    ring = [[lon, lat] for lat, lon in area.frame.rc_to_latlon(corners).tolist()]
    polygon = {"type": "Polygon", "coordinates": [ring]}
    out.write_text(json.dumps({"type": "Feature", "properties": {}, "geometry": polygon}))
    return out


async def test_hidden_obstacles_and_a_crash_the_survivors_find_share_and_avoid(field_5x6, tmp_path):
    """A vehicle lost mid-mission leaves its share to the others, who also find the hidden block
    and share and avoid it."""
    hidden = hidden_block(field_5x6, tmp_path / "hidden.geojson", 1, 1, 2, 2)
    block = {(1, 1), (1, 2), (2, 1), (2, 2)}
    summary = await fly_demo(
        field_5x6, tmp_path / "out", faults=["crash:1@20"], hidden=hidden, timeout_s=120.0
    )
    assert summary["crashed"] == [1] and summary["cells_per_vehicle"][1] > 0  # lost mid-mission
    assert summary["vehicles"]["1"]["final_phase"] != "landed"
    assert summary["free_cells"] == 29 - len(block)  # the truth: declared and hidden
    assert summary["coverage"] == 1.0 and summary["returned"] == [0, 2]
    assert {tuple(c) for c in summary["obstacles_discovered"]} == block
    out = tmp_path / "out"
    for i in range(3):
        records = list(read_flight_log(out / "logs" / f"uav_{i}.jsonl"))
        visited = {tuple(r["cell"]) for r in records if r["event"] == "visit"}
        assert not visited & (block | {(2, 3)}), i  # nobody entered an obstacle
        if i == 1:
            continue
        # the survivors saw the crashed vehicle's liveliness token go
        lost = [r for r in records if r["event"] == "mesh" and r["what"] == "member-lost"]
        assert lost and lost[0]["peer"] == 1  # (landed teammates leave the mesh later)
        (final,) = [r for r in records if r["event"] == "summary"]
        assert final["return_reason"] == "covered" and final["landed_at_base"]
        assert {tuple(c) for c in final["obstacles_known"]} == block
    cells = [f["properties"] for f in json.loads((out / "tracks.geojson").read_text())["features"]]
    kinds = {(p["row"], p["col"]): p["obstacle"] for p in cells if p.get("role") == "cell"}
    assert kinds[(2, 3)] == "declared" and all(kinds[c] == "discovered" for c in block)
    assert sum(1 for k in kinds.values() if k) == 5


async def test_twenty_percent_mavlink_loss_both_ways_still_completes(field_5x6, tmp_path):
    summary = await fly_demo(field_5x6, tmp_path / "out", faults=["loss:0.2"])
    assert summary["agent_failures"] == {}
    assert summary["coverage"] == 1.0
    assert summary["returned"] == [0, 1, 2]


async def test_a_restarted_mesh_daemon_loses_no_map(field_5x6, tmp_path):
    from uavfleet.fusion.daemon import MapStore

    summary = await fly_demo(field_5x6, tmp_path / "out", faults=["mesh-restart:0@15"])
    assert summary["agent_failures"] == {}
    assert summary["coverage"] == 1.0
    assert summary["returned"] == [0, 1, 2]
    assert summary["coverage_time_s"] > 15  # the restart happened mid-mission
    assert (tmp_path / "out" / "procs" / "mesh_0.log").read_text().count("mesh daemon ready") == 2
    # The restarted daemon came back with its stored map and caught up with the fleet.
    stored = MapStore(tmp_path / "out" / "mesh" / "uav_0", summary["mission"]).load()
    assert stored is not None and int(stored.explored.sum()) == summary["free_cells"]


async def test_a_battery_failsafe_sends_one_home_while_the_others_finish(field_5x6, tmp_path):
    summary = await fly_demo(field_5x6, tmp_path / "out", faults=["battery-failsafe:2@30"])
    assert summary["agent_failures"] == {}
    assert summary["coverage"] == 1.0
    v2 = summary["vehicles"]["2"]
    assert v2["return_reason"].startswith("autopilot")
    assert v2["landed_at_base"]  # RTL lands at its launch point, next to the base
    others = [summary["vehicles"][str(i)] for i in (0, 1)]
    assert all(v["return_reason"] == "covered" and v["landed_at_base"] for v in others)
    # From the moment its autopilot took over, vehicle 2 covered nothing: the failsafe, not the
    # policy, flew it home. (How the other two split the rest is the fleet's business.)
    records = list(read_flight_log(tmp_path / "out" / "logs" / "uav_2.jsonl"))
    (takeover,) = [i for i, r in enumerate(records) if r.get("what") == "took-over"]
    assert any(r["event"] == "visit" for r in records[:takeover])
    assert not [r for r in records[takeover:] if r["event"] == "visit" and r["new"]]
