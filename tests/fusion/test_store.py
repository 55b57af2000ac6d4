"""The daemon's store file is checked: a flipped bit, a cut, another key or an old unframed file
is refused with one message, and the daemon does not start on it (nor overwrite it)."""

from __future__ import annotations

import asyncio
from pathlib import Path

import pytest

from tests.fusion.procs import endpoint
from tests.fusion.test_mesh import KEY, cfg, until
from uavfleet.cli import main
from uavfleet.core.ports import free_port
from uavfleet.fusion.config import MeshConfig
from uavfleet.fusion.daemon import DaemonConfig, MapStore, StoreError, run_daemon
from uavfleet.fusion.mesh import Mesh

pytestmark = pytest.mark.zenoh


def router(mission: str, port: int, key: bytes | None) -> MeshConfig:
    return MeshConfig(mission, None, mode="router", listen=[endpoint(port)], key=key)


UNREADABLE = r"stored map .*m1\.ufm is unreadable \(.*\); move it away to start afresh"


async def _daemon_store(tmp_path: Path, key: bytes | None) -> Path:
    """A store file written by the real daemon, from a real vehicle's visits over Zenoh."""
    port = free_port()
    config = DaemonConfig(router("m1", port, key), tmp_path / "store", persist_period_s=0.05)
    stop, ready = asyncio.Event(), asyncio.Event()
    task = asyncio.create_task(run_daemon(config, stop, on_ready=lambda _: ready.set()))
    await asyncio.wait_for(ready.wait(), 10)
    vehicle = await Mesh.open(cfg(1, port, key=key))
    try:
        vehicle.record_visits([(0, 0), (3, 4), (4, 7)])
        store = MapStore(config.store, "m1", key)
        await until(lambda: store.path.exists() and store.load().explored.sum() == 3)
    finally:
        await vehicle.close()
        stop.set()
        await task
    return store.path


@pytest.mark.parametrize("key", [KEY, None], ids=["mac", "sha256"])
async def test_every_flipped_byte_of_a_real_store_is_refused(tmp_path, key):
    path = await _daemon_store(tmp_path, key)
    good = path.read_bytes()
    assert MapStore(path.parent, "m1", key).load().explored.sum() == 3
    for i in range(len(good)):
        damaged = bytearray(good)
        damaged[i] ^= 0x01
        path.write_bytes(bytes(damaged))
        with pytest.raises(StoreError, match=UNREADABLE):
            MapStore(path.parent, "m1", key).load()


async def test_a_damaged_store_stops_the_daemon_and_stays_as_it_is(tmp_path):
    path = await _daemon_store(tmp_path, KEY)
    damaged = bytearray(path.read_bytes())
    damaged[len(damaged) // 2] ^= 0x40
    path.write_bytes(bytes(damaged))
    config = DaemonConfig(router("m1", free_port(), KEY), path.parent)
    with pytest.raises(StoreError, match=r"MAC mismatch"):
        await run_daemon(config, asyncio.Event())
    assert path.read_bytes() == bytes(damaged)  # neither published nor overwritten


async def test_truncated_foreign_key_and_old_files_get_the_same_message(tmp_path):
    path = await _daemon_store(tmp_path, KEY)
    good = path.read_bytes()
    cases = {
        good[:-1]: "truncated",
        good[:5]: "truncated",
        good + b"\0": "truncated",
        b"UFM\x01" + good[60:]: "older uavfleet",
    }
    for data, reason in cases.items():
        path.write_bytes(data)
        with pytest.raises(StoreError, match=UNREADABLE) as info:
            MapStore(path.parent, "m1", KEY).load()
        assert reason in str(info.value)
    path.write_bytes(good)
    with pytest.raises(StoreError, match="MAC mismatch"):
        MapStore(path.parent, "m1", b"another key of 32 bytes.........").load()
    with pytest.raises(StoreError, match="signed with a mission key"):
        MapStore(path.parent, "m1", None).load()
    (path.parent / "m2.ufm").write_bytes(good)  # a copy under another mission's name
    with pytest.raises(StoreError, match="MAC mismatch"):
        MapStore(path.parent, "m2", KEY).load()


def test_the_cli_daemon_refuses_a_damaged_store_in_one_line(tmp_path, capsys):
    path = asyncio.run(_daemon_store(tmp_path, None))
    path.write_bytes(path.read_bytes()[:-2])
    port = free_port()
    args = ["mesh", "--mission", "m1", "--store", str(path.parent), "--listen", endpoint(port)]
    assert main(args) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "is unreadable (truncated" in err
