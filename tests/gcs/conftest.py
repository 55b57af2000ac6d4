"""A live ground station in the test's event loop, over a real daemon and real mesh vehicles."""

from __future__ import annotations

import asyncio
import contextlib
from collections.abc import AsyncIterator
from dataclasses import dataclass
from pathlib import Path

import aiohttp
import pytest

from tests.fusion.procs import ROOT, Daemon, endpoint
from tests.fusion.vehicles import reporting_vehicle
from uavfleet.core.ports import free_port
from uavfleet.fusion.config import MeshConfig
from uavfleet.gcs.live import LiveFeed
from uavfleet.gcs.server import Station, serve
from uavfleet.geo import Area, load_area

KEY = bytes.fromhex("cd" * 32)
AREA = ROOT / "examples" / "areas" / "demo-field.json"
#: What the two vehicles fly: vehicle 0 the top row's first three cells, vehicle 1 two more.
PATHS = {0: [(0, 0), (0, 1), (0, 2)], 1: [(1, 0), (1, 1)]}


@dataclass
class Running:
    station: Station
    area: Area
    vehicles: dict[int, object]
    http: aiohttp.ClientSession

    @property
    def base(self) -> str:
        return self.station.origin


@pytest.fixture
async def live(tmp_path: Path) -> AsyncIterator[Running]:
    port = free_port()
    daemon = Daemon(
        "daemon", "--mission", "gcs", "--listen", endpoint(port), "--store",
        str(tmp_path / "store"), "--key-file", str(_key_file(tmp_path)),
    )  # fmt: skip
    area = load_area(AREA)
    vehicles, tasks = {}, []
    feed = None
    stop = asyncio.Event()
    server = None
    try:
        for vid, cells in PATHS.items():
            mesh, task = await reporting_vehicle(
                port, vid, KEY, mission="gcs", num_agents=2, shape=area.shape, cells=cells
            )
            vehicles[vid], _ = mesh, tasks.append(task)
        config = MeshConfig(
            mission="gcs", vehicle_id=None, connect=(endpoint(port),), key=KEY, mode="client",
            lease_s=2.0,
        )  # fmt: skip
        feed = LiveFeed(area, config)
        await feed.open()
        station = Station(feed, "127.0.0.1", free_port())
        feed.on_change(station.changed.set)
        ready = asyncio.Event()
        server = asyncio.create_task(serve(station, stop, ready.set))
        await asyncio.wait_for(ready.wait(), 10)
        async with aiohttp.ClientSession() as http:
            yield Running(station, area, vehicles, http)
    finally:
        stop.set()
        if server is not None:
            await server
        if feed is not None:
            await feed.close()
        for task in tasks:
            task.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await task
        for mesh in vehicles.values():
            await mesh.close()  # type: ignore[attr-defined]
        daemon.close()


def _key_file(tmp_path: Path) -> Path:
    path = tmp_path / "mission.key"
    path.write_text(KEY.hex() + "\n")
    return path
