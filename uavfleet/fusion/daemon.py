"""The map-sharing daemon: a Zenoh router beside each vehicle that keeps, persists and serves the
fused map.

Run as a router so maps hop across vehicles that cannot all reach each other (Zenoh peers do not
relay in 1.x). It is an observer node of the mesh (no vehicle id): it merges every delta and
snapshot, answers ``snapshot/**`` queries, and writes its copy to ``<store>/<mission>.ufm``
(:mod:`uavfleet.fusion.store`: checksummed, or MAC'd with the mission key; written atomically) at
most every ``persist_period_s`` and on shutdown. On start it reloads that file, so a restarted
daemon loses nothing and can serve late joiners at once; a damaged file stops the start.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from uavfleet.fusion.config import MeshConfig, MeshError
from uavfleet.fusion.mesh import Mesh
from uavfleet.fusion.store import MapStore, StoreError

__all__ = ["DaemonConfig", "MapStore", "StoreError", "run_daemon"]

log = logging.getLogger(__name__)


@dataclass(frozen=True, slots=True)
class DaemonConfig:
    """The daemon: its node of the mesh (a router, no vehicle id) and where it keeps the map."""

    mesh: MeshConfig
    store: Path
    persist_period_s: float = 1.0

    def __post_init__(self) -> None:
        if self.mesh.mode != "router" or self.mesh.vehicle_id is not None:
            raise MeshError(
                "the map-sharing daemon is a router without a vehicle id "
                f"(got mode {self.mesh.mode!r}, vehicle id {self.mesh.vehicle_id})"
            )


async def run_daemon(
    config: DaemonConfig,
    stop: asyncio.Event,
    on_ready: Callable[[Mesh], None] | None = None,
) -> Mesh:
    """Serve until ``stop`` is set, then persist a last time and close; returns the closed mesh
    (its counters and map stay readable)."""
    store = MapStore(config.store, config.mesh.mission, config.mesh.key)
    initial = store.load()
    if initial is not None:
        log.info("loaded stored map %s", store.path, extra={"event": {"cells": initial.shape}})
    mesh = await Mesh.open(config.mesh, initial=initial)
    saved = mesh.version if initial is not None else -1
    try:
        if on_ready is not None:
            on_ready(mesh)
        while not stop.is_set():
            with contextlib.suppress(TimeoutError):
                async with asyncio.timeout(config.persist_period_s):
                    await stop.wait()
            if mesh.has_map and mesh.version != saved:
                saved = mesh.version
                await asyncio.to_thread(store.save, mesh.fusion.copy())
    finally:
        if mesh.has_map and mesh.version != saved:
            store.save(mesh.fusion)
        await mesh.close()
    return mesh
