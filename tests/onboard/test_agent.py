"""The agent against real parts in one process: the mock ArduCopter over real MAVLink/UDP, the
Vehicle facade, real Zenoh mesh sessions on loopback, real area files."""

from __future__ import annotations

import asyncio
import dataclasses
import socket
import subprocess
import sys

import pytest

from sim.mock_vehicle import MockVehicle, MockVehicleConfig
from tests.onboard.conftest import export_random_policy, write_area
from uavfleet.core import UavfleetError
from uavfleet.core.ports import free_port
from uavfleet.fusion.config import MeshConfig
from uavfleet.geo import load_area
from uavfleet.mavlink import CommandError
from uavfleet.onboard.battery import BatteryConfig
from uavfleet.onboard.flightlog import read_flight_log
from uavfleet.onboard.runner import FlyOptions, fly
from uavfleet.onboard.settings import FlightSettings

pytestmark = pytest.mark.zenoh
SCALE = 20.0


def options(
    area_path, i, n, vport, mports, tmp_path, policy="baseline:greedy", **agent
) -> FlyOptions:
    return FlyOptions(
        vehicle=f"udpin:127.0.0.1:{vport}",
        vehicle_id=i,
        num_agents=n,
        area=str(area_path),
        policy=policy,
        mesh=MeshConfig(
            "agenttest",
            None,
            listen=[f"tcp/127.0.0.1:{mports[i]}"],
            connect=[f"tcp/127.0.0.1:{p}" for p in mports[:i]],
            lease_s=2.0,
        ),
        log_path=str(tmp_path / f"uav_{i}.jsonl"),
        flight=FlightSettings(**{"wait_s": 0.5 / SCALE, "ready_timeout_s": 10.0, **agent}),
        battery=BatteryConfig(landing_s=25.0 / SCALE),
    )


async def fly_fleet(
    area_path, tmp_path, n, *, mock_options=None, agent=None, policy="baseline:greedy"
):
    area = load_area(area_path)
    starts = area.to_scenario(num_agents=n).starts
    vports = [free_port(socket.SOCK_DGRAM) for _ in range(n)]
    mports = [free_port(socket.SOCK_STREAM) for _ in range(n)]
    mocks = []
    for i in range(n):
        lat, lon = area.cell_to_latlon(starts[i])
        cfg = MockVehicleConfig(
            sysid=i + 1,
            home=(lat, lon, 584.0),
            out=f"udpout:127.0.0.1:{vports[i]}",
            time_scale=SCALE,
            **((mock_options or {}).get(i, {})),
        )
        mocks.append(MockVehicle(cfg))
    try:
        for m in mocks:
            await m.start()
        async with asyncio.timeout(90):
            results = await asyncio.gather(
                *(
                    fly(
                        options(
                            area_path, i, n, vports[i], mports, tmp_path, policy, **(agent or {})
                        )
                    )
                    for i in range(n)
                ),
                return_exceptions=True,
            )
    finally:
        for m in mocks:
            await m.stop()
    return area, results


async def test_one_vehicle_covers_the_area_lands_at_base_and_logs_it(small_area, tmp_path):
    area, (summary,) = await fly_fleet(small_area, tmp_path, 1)
    assert not isinstance(summary, BaseException), summary
    assert summary.coverage == 1.0
    assert summary.landed and summary.landed_at_base and summary.return_reason == "covered"
    assert summary.cells_visited == area.free_cells
    records = list(read_flight_log(tmp_path / "uav_0.jsonl"))
    events = {r["event"] for r in records}
    assert {"start", "phase", "decision", "claim", "visit", "position", "summary"} <= events
    phases = [r["phase"] for r in records if r["event"] == "phase"]
    assert phases[0] == "takeoff" and phases[-1] == "landed"
    assert phases.index("exploring") < phases.index("returning") < phases.index("landing")
    # Positions come from the vehicle's own telemetry, climbing to the layer-0 altitude.
    alts = [r["alt_m"] for r in records if r["event"] == "position"]
    assert max(alts) == pytest.approx(20.0, abs=1.0)


async def test_three_vehicles_share_maps_split_the_area_and_fly_their_own_layers(tmp_path):
    path = write_area(tmp_path / "field.json", ["......", "..#...", "......", "......"], (3, 0))
    area, results = await fly_fleet(path, tmp_path, 3)
    assert all(not isinstance(r, BaseException) for r in results), results
    assert all(r.coverage == 1.0 and r.landed_at_base for r in results)
    # With shared maps, nobody has to sweep everything itself.
    assert all(0 < r.cells_visited < area.free_cells for r in results)
    covered = {tuple(c) for r in results for c in r.cells}
    assert len(covered) == area.free_cells
    for i in range(3):
        alts = [
            r["alt_m"]
            for r in read_flight_log(tmp_path / f"uav_{i}.jsonl")
            if r["event"] == "position"
        ]
        assert max(alts) == pytest.approx(20.0 + 3.0 * i, abs=1.0)


async def test_a_low_battery_vehicle_returns_home_early(tmp_path):
    path = write_area(tmp_path / "strip.json", ["." * 12, "." * 12], (1, 0))
    _, (summary,) = await fly_fleet(
        path,
        tmp_path,
        1,
        # 27 % at take-off, 20 % reserve: a few cells, then home before the autopilot's own 20 %.
        mock_options={0: {"battery_start_pct": 27.0, "battery_drain_pct_per_m": 0.02}},
    )
    assert not isinstance(summary, BaseException), summary
    assert summary.return_reason == "battery"
    assert summary.landed_at_base and summary.coverage < 1.0
    battery = [r for r in read_flight_log(tmp_path / "uav_0.jsonl") if r["event"] == "battery"]
    assert battery and battery[0]["battery_pct"] - battery[0]["cost_home_pct"] < 20.0


async def test_no_heartbeat_is_a_one_line_error(small_area, tmp_path):
    opts = options(
        small_area, 0, 1, free_port(socket.SOCK_DGRAM), [free_port(socket.SOCK_STREAM)], tmp_path
    )
    opts = dataclasses.replace(opts, flight=FlightSettings(ready_timeout_s=1.0))
    with pytest.raises(UavfleetError, match=r"no heartbeat from udpin:127\.0\.0\.1:\d+ within 1 s"):
        await fly(opts)


async def test_arming_refused_is_a_clear_error(small_area, tmp_path):
    # The mock refuses to arm below its battery failsafe level ("PreArm: Battery below minimum").
    _, (err,) = await fly_fleet(
        small_area, tmp_path, 1, mock_options={0: {"battery_start_pct": 10.0}}
    )
    assert isinstance(err, UavfleetError)
    assert "arm refused by vehicle 0" in str(err) and "MAV_RESULT_FAILED" in str(err)
    # The facade's error keeps its structure under the agent's one-line one.
    assert isinstance(err.cause, CommandError) and (err.cause.command, err.cause.result) == (
        "arm",
        4,
    )
    assert err.vehicle_id == 0


def fly_cli(area: object, policy: object) -> subprocess.CompletedProcess[str]:
    """``uavfleet fly`` in a subprocess, for the mistakes it must refuse before connecting."""
    return subprocess.run(
        [
            sys.executable,
            "-m",
            "uavfleet",
            "fly",
            "--vehicle",
            "udpin:127.0.0.1:14999",
            "--id",
            "0",
            "--uavs",
            "1",
            "--mission",
            "m",
            "--area",
            str(area),
            "--policy",
            str(policy),
        ],
        capture_output=True,
        text=True,
        timeout=60,
    )


def test_cli_reports_a_bad_area_file_on_one_line(tmp_path):
    bad = tmp_path / "bad.json"
    bad.write_text('{"version": 1, "rows": 3}')
    out = fly_cli(str(bad), "baseline:greedy")
    assert out.returncode == 2
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: ") and "Traceback" not in out.stderr


def test_cli_refuses_an_unknown_policy_folder(small_area, tmp_path):
    out = fly_cli(str(small_area), str(tmp_path / "nope"))
    assert out.returncode == 2 and "no such folder" in out.stderr and "Traceback" not in out.stderr


async def test_a_torchscript_policy_flies_padded_to_its_grid_with_the_fallback(
    small_area, tmp_path
):
    # An untrained exported actor for a 6x6 grid flies the 3x4 field: the area is padded with
    # obstacles to 6x6, and where the policy makes no progress the BFS fallback takes over.
    policy = export_random_policy(tmp_path / "rand6", (6, 6))
    _, (summary,) = await fly_fleet(small_area, tmp_path, 1, policy=str(policy))
    assert not isinstance(summary, BaseException), summary
    assert summary.coverage == 1.0 and summary.landed_at_base
    assert summary.fallback_decisions > 0
    start = next(r for r in read_flight_log(tmp_path / "uav_0.jsonl") if r["event"] == "start")
    assert start["grid"] == [6, 6] and start["area_shape"] == [3, 4]
    assert start["policy_kind"] == "torchscript"


def test_an_area_larger_than_the_policy_grid_is_refused_naming_the_grid_it_needs(tmp_path):
    policy = export_random_policy(tmp_path / "rand6", (6, 6))
    big = write_area(tmp_path / "big.json", ["." * 8] * 5, (4, 0))
    out = fly_cli(str(big), str(policy))
    assert out.returncode == 2 and "Traceback" not in out.stderr
    assert "5x8" in out.stderr and "6x6" in out.stderr and "at least 5x8" in out.stderr


async def test_a_lost_vehicle_link_returns_the_vehicle_once_it_is_back(tmp_path):
    from sim.mock_vehicle import Faults

    path = write_area(tmp_path / "strip.json", ["." * 10, "." * 10], (1, 0))
    _, (summary,) = await fly_fleet(
        path,
        tmp_path,
        1,
        # Silent both ways from 20 s to 50 s (vehicle time): 1.5 s of wall time at SCALE.
        mock_options={0: {"faults": Faults(outages=((20.0, 30.0),))}},
        agent={"link_timeout_s": 0.5},
    )
    assert not isinstance(summary, BaseException), summary
    assert summary.return_reason == "link-lost" and summary.landed_at_base
    records = list(read_flight_log(tmp_path / "uav_0.jsonl"))
    link = [r["what"] for r in records if r["event"] == "link"]
    assert link[:2] == ["lost", "back"]
    phases = [r["phase"] for r in records if r["event"] == "phase"]
    assert phases.index("link-lost") < phases.index("returning") < phases.index("landed")


async def test_a_return_command_over_the_mesh_brings_the_vehicle_home(tmp_path):
    from uavfleet.fusion.config import MeshConfig
    from uavfleet.fusion.mesh import Mesh

    path = write_area(tmp_path / "strip.json", ["." * 12, "." * 12], (1, 0))
    area = load_area(path)
    vport, mport = free_port(socket.SOCK_DGRAM), free_port(socket.SOCK_STREAM)
    lat, lon = area.cell_to_latlon(area.base_cell)
    mock = MockVehicle(
        MockVehicleConfig(home=(lat, lon, 584.0), out=f"udpout:127.0.0.1:{vport}", time_scale=SCALE)
    )
    log_path = tmp_path / "uav_0.jsonl"

    async def operator() -> None:
        # A ground node joins the mission and calls everyone home after a few cells.
        cfg = MeshConfig("agenttest", None, connect=[f"tcp/127.0.0.1:{mport}"], lease_s=2.0)
        async with Mesh.open(cfg) as ground:
            while sum(r["event"] == "visit" for r in read_flight_log(log_path)) < 4:  # noqa: ASYNC110 - polls a file
                await asyncio.sleep(0.05)
            ground.request_return()
            await asyncio.sleep(0.5)

    await mock.start()
    try:
        async with asyncio.timeout(60), asyncio.TaskGroup() as tg:
            flying = tg.create_task(fly(options(path, 0, 1, vport, [mport], tmp_path)))
            while not log_path.exists():  # noqa: ASYNC110 - polls a file
                await asyncio.sleep(0.02)
            tg.create_task(operator())
    finally:
        await mock.stop()
    summary = flying.result()
    assert summary.return_reason == "mesh-command" and summary.landed_at_base
    assert summary.coverage < 1.0


def test_sigterm_mid_flight_hands_the_vehicle_to_its_return_to_launch(tmp_path):
    import json
    import signal
    import time

    path = write_area(tmp_path / "strip.json", ["." * 12, "." * 12], (1, 0))
    area = load_area(path)
    vport = free_port(socket.SOCK_DGRAM)
    lat, lon = area.cell_to_latlon(area.base_cell)
    log = tmp_path / "uav_0.jsonl"
    mock = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "uavfleet",
            "mock-vehicle",
            "--out",
            f"udpout:127.0.0.1:{vport}",
            f"--home={lat},{lon},584",
            "--time-scale",
            "10",
            "--duration",
            "60",
        ],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    agent = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "uavfleet",
            "fly",
            "--vehicle",
            f"udpin:127.0.0.1:{vport}",
            "--id",
            "0",
            "--uavs",
            "1",
            "--mission",
            "sigterm",
            "--area",
            str(path),
            "--policy",
            "baseline:greedy",
            "--wait-s",
            "0.05",
            "--log",
            str(log),
        ],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        deadline = time.monotonic() + 40
        while time.monotonic() < deadline:
            if (
                log.exists()
                and sum('"visit"' in line for line in log.read_text().splitlines()) >= 3
            ):
                break
            time.sleep(0.05)
        agent.send_signal(signal.SIGTERM)
        _, err = agent.communicate(timeout=30)
    finally:
        for p in (agent, mock):
            if p.poll() is None:
                p.kill()
                p.wait(timeout=10)
    assert agent.returncode == 130 and "Traceback" not in err
    events = [json.loads(line) for line in log.read_text().splitlines()]
    assert any(r["event"] == "phase" and r["phase"] == "stopped" for r in events)
    assert any(r["event"] == "autopilot" and r["what"] == "rtl-commanded" for r in events)
    assert events[-1]["event"] == "summary" and events[-1]["error"] == "stopped"
