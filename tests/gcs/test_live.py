"""The live station over a real mesh: the state document, the event stream, and recall behind
its guards (a request without the token, or from another origin, commands nothing)."""

from __future__ import annotations

import asyncio
import json

import pytest

from tests.gcs.conftest import PATHS, Running

pytestmark = pytest.mark.zenoh


async def _state(run: Running, *, until=lambda s: True, timeout_s: float = 10.0) -> dict:
    deadline = asyncio.get_running_loop().time() + timeout_s
    while True:
        async with run.http.get(f"{run.base}/api/state") as r:
            assert r.status == 200
            state = await r.json()
        if until(state) or asyncio.get_running_loop().time() > deadline:
            return state
        await asyncio.sleep(0.1)


def _walked(state: dict) -> bool:
    return state["covered_cells"] == 5 and len(state["vehicles"]) == 2


async def test_state_holds_the_area_the_cells_each_vehicle_covered_and_every_vehicle(live):
    state = await _state(live, until=_walked)
    assert state["mission"] == "gcs" and state["mode"] == "live"
    assert state["covered_cells"] == 5 and state["free_cells"] == live.area.free_cells
    assert state["coverage"] == round(5 / live.area.free_cells, 4)
    assert state["area"]["type"] == "FeatureCollection"
    roles = {f["properties"]["role"] for f in state["area"]["features"]}
    assert roles == {"grid", "cell", "base"}
    cells = state["cells"]
    for vid, path in PATHS.items():
        assert all(cells[r][c] == vid for r, c in path)
    assert cells[2][3] == -2 and cells[5][5] == -1  # a no-fly cell, a cell nobody covered
    by_id = {v["id"]: v for v in state["vehicles"]}
    for vid, path in PATHS.items():
        v = by_id[vid]
        assert set(v) >= {"id", "lat", "lon", "alt_m", "phase", "battery_pct", "link_age_s", "cell"}
        assert v["cell"] == list(path[-1]) and v["phase"] == "exploring"
        lat, lon = live.area.cell_to_latlon(path[-1])
        assert (v["lat"], v["lon"]) == (round(lat, 8), round(lon, 8))
        assert v["alt_m"] == 20.0 + 3.0 * 0 and v["battery_pct"] == 90.0
        assert 0.0 <= v["link_age_s"] < 2.0
        assert len(v["trail"]) >= 1
    # An obstacle a vehicle finds in flight reaches the page as one.
    live.vehicles[0].record_obstacles([(5, 6)])
    state = await _state(live, until=lambda s: s["cells"][5][6] == -3)
    assert state["cells"][5][6] == -3 and state["cells"][5][5] == -1


async def test_the_page_gets_states_pushed_without_the_area(live):
    async with live.http.get(f"{live.base}/api/events") as r:
        assert r.headers["Content-Type"].startswith("text/event-stream")
        pushed = []
        async with asyncio.timeout(10):
            async for line in r.content:
                if line.startswith(b"data: "):
                    pushed.append(json.loads(line[6:]))
                    if len(pushed) == 3:
                        break
    assert all("area" not in s and "vehicles" in s for s in pushed)


def _headers(run: Running, **over: str | None) -> dict[str, str]:
    headers = {
        "Origin": run.base,
        "X-CSRF-Token": run.station.csrf,
        "X-GCS-Token": run.station.token,
        "Content-Type": "application/json",
    }
    headers.update(over)  # type: ignore[arg-type]
    return {k: v for k, v in headers.items() if v is not None}


async def test_recall_without_the_token_or_from_another_origin_commands_nothing(live):
    await _state(live, until=_walked)
    refused = [
        _headers(live, **{"X-GCS-Token": None}),
        _headers(live, **{"X-GCS-Token": "guess"}),
        _headers(live, **{"X-CSRF-Token": None}),
        _headers(live, Origin="http://evil.example"),
        _headers(live, Origin=None),
    ]
    for headers in refused:
        async with live.http.post(
            f"{live.base}/api/return", json={"vehicle": None}, headers=headers
        ) as r:
            assert r.status == 403, headers
            assert "error" in await r.json()
    # A rebinding page (another Host) is not served at all.
    async with live.http.get(f"{live.base}/api/state", headers={"Host": "evil.example:80"}) as r:
        assert r.status == 421
    await asyncio.sleep(1.0)  # what a command would have needed to arrive
    assert not any(m.return_requested for m in live.vehicles.values())
    state = await _state(live)
    assert {v["phase"] for v in state["vehicles"]} == {"exploring"}


async def test_recall_with_the_tokens_calls_one_vehicle_home_and_reports_its_ack(live):
    await _state(live, until=_walked)
    async with live.http.post(
        f"{live.base}/api/return", json={"vehicle": 1}, headers=_headers(live)
    ) as r:
        assert r.status == 200
        ack = await r.json()
    assert ack == {"vehicle": 1, "targets": [1], "acknowledged": [1], "missing": []}
    assert live.vehicles[1].return_requested and not live.vehicles[0].return_requested
    state = await _state(live, until=lambda s: {v["id"]: v["phase"] for v in s["vehicles"]}[1]
                         == "returning")  # fmt: skip
    assert {v["id"]: v["phase"] for v in state["vehicles"]} == {0: "exploring", 1: "returning"}
    async with live.http.post(
        f"{live.base}/api/return", json={"vehicle": 7}, headers=_headers(live)
    ) as r:
        assert r.status == 404 and "vehicle 7 is not on" in (await r.json())["error"]
    async with live.http.post(
        f"{live.base}/api/return", json={"vehicle": "all"}, headers=_headers(live)
    ) as r:
        assert r.status == 400
