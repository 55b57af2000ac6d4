"""``uavfleet mesh`` (the daemon) and ``uavfleet mesh status`` as a user runs them."""

from __future__ import annotations

import json
import subprocess
import sys
import time

import pytest

from tests.fusion.procs import ROOT, Daemon, Node, endpoint
from tests.fusion.vehicles import reporting_vehicle
from uavfleet.core.ports import free_port
from uavfleet.fusion.store import MapStore

pytestmark = pytest.mark.zenoh

KEY_HEX = "ab" * 32


def uavfleet(*args: str, timeout_s: float = 30) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "uavfleet", *args],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=timeout_s,
        check=False,
    )


def status(port: int, key_file, *extra: str) -> subprocess.CompletedProcess[str]:
    return uavfleet(
        "mesh",
        "status",
        "--mission",
        "cli",
        "--connect",
        endpoint(port),
        "--key-file",
        str(key_file),
        "--timeout",
        "1",
        *extra,
    )


def test_daemon_persists_restarts_and_status_reports(tmp_path):
    key_file = tmp_path / "mission.key"
    key_file.write_text(KEY_HEX + "\n")
    port, store = free_port(), tmp_path / "store"
    args = (
        "--mission",
        "cli",
        "--listen",
        endpoint(port),
        "--store",
        str(store),
        "--key-file",
        str(key_file),
        "--persist-period-s",
        "0.2",
    )
    daemon = Daemon("daemon", *args)
    vehicle = Node(
        "v1",
        "--mission",
        "cli",
        "--vid",
        "1",
        "--agents",
        "2",
        "--rows",
        "4",
        "--cols",
        "5",
        "--mode",
        "client",
        "--connect",
        endpoint(port),
        "--key-hex",
        KEY_HEX,
    )
    try:
        vehicle.visit((0, 0), (3, 4), (3, 4))
        time.sleep(0.3)
        out = status(port, key_file, "--json")
        assert out.returncode == 0, out.stderr
        report = json.loads(out.stdout)
        assert report["vehicles"]["1"]["alive"] is True
        assert report["fused_map"]["explored_cells"] == 2
        assert report["fused_map"]["shape"] == [4, 5]
        assert any(c.get("deltas_merged", 0) >= 1 for c in report["nodes"].values())
        text = status(port, key_file)
        assert text.returncode == 0 and "2/20 cells explored" in text.stdout
        assert "1 vehicle(s) alive" in text.stdout
    finally:
        vehicle.close()
        assert daemon.terminate() == 0  # SIGTERM: clean shutdown, final persist
        daemon.close()
    stored = MapStore(store, "cli", bytes.fromhex(KEY_HEX)).load()
    assert stored is not None
    assert int(stored.visits[1, 3, 4]) == 2
    assert not list(store.glob("*.tmp"))

    again = Daemon("daemon2", *args)  # no vehicle left: the map comes from the store
    try:
        report = json.loads(status(port, key_file, "--json").stdout)
        assert report["fused_map"]["explored_cells"] == 2
        assert report["vehicles"] == {} or not any(v["alive"] for v in report["vehicles"].values())
        wrong = tmp_path / "wrong.key"
        wrong.write_text("cd" * 32)
        rejected = json.loads(status(port, wrong, "--json").stdout)
        assert rejected["fused_map"] is None and rejected["rejected_replies"] >= 1
    finally:
        again.terminate()
        again.close()


def test_user_mistakes_are_one_line_errors(tmp_path):
    nobody = uavfleet(
        "mesh", "status", "--mission", "cli", "--connect", endpoint(free_port()), "--timeout", "0.3"
    )
    assert nobody.returncode == 2 and nobody.stderr.startswith("error: no mesh node")
    no_store = uavfleet("mesh", "--mission", "cli")
    assert no_store.returncode == 2 and "--store" in no_store.stderr
    short = tmp_path / "k"
    short.write_text("abcd")
    bad_key = uavfleet(
        "mesh", "--mission", "cli", "--store", str(tmp_path), "--key-file", str(short)
    )
    assert bad_key.returncode == 2 and "at least 16" in bad_key.stderr
    bad_mission = uavfleet("mesh", "--mission", "a/b", "--store", str(tmp_path))
    assert bad_mission.returncode == 2 and "mission name" in bad_mission.stderr
    bad_endpoint = uavfleet("mesh", "--mission", "m", "--store", str(tmp_path), "--listen", "7447")
    assert bad_endpoint.returncode == 2 and "protocol" in bad_endpoint.stderr
    for r in (nobody, no_store, short and bad_key, bad_mission, bad_endpoint):
        assert "Traceback" not in r.stderr


async def _mesh_return(port: int, key_file, *extra: str) -> tuple[int, str, str]:
    import asyncio

    proc = await asyncio.create_subprocess_exec(
        sys.executable, "-m", "uavfleet", "mesh", "return", "--mission", "cli",
        "--connect", endpoint(port), "--key-file", str(key_file), "--timeout", "8", *extra,
        cwd=ROOT, stdout=asyncio.subprocess.PIPE, stderr=asyncio.subprocess.PIPE,
    )  # fmt: skip
    out, err = await asyncio.wait_for(proc.communicate(), 30)
    assert proc.returncode is not None
    return proc.returncode, out.decode(), err.decode()


async def test_mesh_return_calls_one_vehicle_then_the_fleet_home(tmp_path):
    key_file = tmp_path / "mission.key"
    key_file.write_text(KEY_HEX + "\n")
    port = free_port()
    daemon = Daemon(
        "daemon", "--mission", "cli", "--listen", endpoint(port), "--store",
        str(tmp_path / "store"), "--key-file", str(key_file),
    )  # fmt: skip
    vehicles = []
    try:
        for vid in (0, 1):
            vehicles.append(await reporting_vehicle(port, vid, bytes.fromhex(KEY_HEX)))
        (v0, _), (v1, _) = vehicles
        code, out, _ = await _mesh_return(port, key_file, "--vehicle", "1")
        assert code == 0 and "vehicle 1: returning" in out and "vehicle 0" not in out
        assert v1.return_requested and not v0.return_requested
        code, out, _ = await _mesh_return(port, key_file)
        assert code == 0, out
        assert "vehicle 0: returning" in out and "vehicle 1: returning" in out
        assert v0.return_requested
        code, _, err = await _mesh_return(port, key_file, "--vehicle", "7")
        assert code == 2 and "vehicle 7 is not on mission 'cli'" in err and "(alive: 0, 1)" in err
        assert "Traceback" not in err
        vehicles.append(await reporting_vehicle(port, 2, bytes.fromhex(KEY_HEX), obeys=False))
        code, out, err = await _mesh_return(port, key_file, "--timeout", "1.5")
        assert code == 1 and "vehicle 2: no acknowledgement" in out
        assert "not acknowledged within 1.5 s: 2" in err
    finally:
        for mesh, task in vehicles:
            task.cancel()
            await mesh.close()
        daemon.close()
