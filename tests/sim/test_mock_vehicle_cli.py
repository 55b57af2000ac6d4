"""``uavfleet mock-vehicle``: options, several vehicles in one process, clean shutdown."""

import argparse
import asyncio
import signal
import sys

import pytest

from sim import mock_vehicle_cli
from sim.mock_vehicle import MockVehicleError
from uavfleet.mavlink.link import MavlinkLink

pytestmark = pytest.mark.timeout(60)


def parse(*argv: str) -> argparse.Namespace:
    parser = argparse.ArgumentParser()
    mock_vehicle_cli.add_arguments(parser)
    return parser.parse_args(argv)


def test_options_become_configs():
    args = parse(
        "--out",
        "udpout:127.0.0.1:14560",
        "--home",
        "47.1,8.2,500",
        "--sysid",
        "3",
        "--count",
        "3",
        "--time-scale",
        "4",
        "--loss-in",
        "0.1",
        "--loss-out",
        "0.2",
        "--latency-ms",
        "30",
        "--outage",
        "10:5",
        "--outage",
        "40:2",
        "--gps-loss",
        "20",
        "--battery-failsafe-at",
        "60",
        "--crash-at",
        "90",
        "--seed",
        "7",
        "--signing-key",
        "secret",
    )
    configs = mock_vehicle_cli.build_configs(args)
    assert [c.sysid for c in configs] == [3, 4, 5]
    assert [c.out for c in configs] == [f"udpout:127.0.0.1:{p}" for p in (14560, 14561, 14562)]
    c = configs[0]
    assert c.home == (47.1, 8.2, 500.0) and c.time_scale == 4.0
    f = c.faults
    assert (f.loss_in, f.loss_out, f.latency_ms) == (0.1, 0.2, 30.0)
    assert f.outages == ((10.0, 5.0), (40.0, 2.0))
    assert f.gps_loss == (20.0, None)
    assert (f.battery_failsafe_at, f.crash_at) == (60.0, 90.0)
    assert c.signing_key is not None and len(c.signing_key) == 32
    assert [cfg.seed for cfg in configs] == [7, 8, 9]


def test_southern_and_western_homes_parse():
    (c,) = mock_vehicle_cli.build_configs(parse("--home", "-35.363261,-149.165230,584"))
    assert c.home == (-35.363261, -149.16523, 584.0)
    (c,) = mock_vehicle_cli.build_configs(parse("--home=-33.9,-70.6"))
    assert c.home == (-33.9, -70.6, 0.0)


def test_listen_and_defaults():
    configs = mock_vehicle_cli.build_configs(
        parse("--listen", "tcpin:127.0.0.1:5760", "--count", "2")
    )
    assert [c.listen for c in configs] == ["tcpin:127.0.0.1:5760", "tcpin:127.0.0.1:5761"]
    (default,) = mock_vehicle_cli.build_configs(parse())
    assert default.out == "udpout:127.0.0.1:14550" and default.sysid == 1


@pytest.mark.parametrize(
    ("argv", "fragment"),
    [
        (["--out", "udpin:127.0.0.1:14550"], "use udpin:/tcpin: with --listen"),
        (["--listen", "udpout:127.0.0.1:14550"], "use udpin:/tcpin: with --listen"),
        (["--out", "nonsense"], "unknown kind"),
        (["--sysid", "250", "--count", "10"], "254"),
        (["--listen", "udpin:127.0.0.1:0", "--count", "2"], "explicit port"),
        (["--out", "/dev/ttyUSB0:57600"], "network endpoint"),
        (["--outage", "5:0"], "outage"),
    ],
)
def test_bad_options_are_user_errors(argv, fragment):
    with pytest.raises(MockVehicleError, match=fragment):
        mock_vehicle_cli.build_configs(parse(*argv))


@pytest.mark.parametrize(
    "argv",
    [["--home", "47.1"], ["--loss-in", "2"], ["--gps-loss", "x"], ["--count", "0"]],
)
def test_bad_option_syntax_is_rejected_by_argparse(argv, capsys):
    with pytest.raises(SystemExit) as exited:
        parse(*argv)
    assert exited.value.code == 2


async def _consecutive_listeners(count: int) -> list[MavlinkLink]:
    """``count`` udpin links on consecutive ports (retry until a free run is found)."""
    for _ in range(50):
        first = await MavlinkLink.open("udpin:127.0.0.1:0", source_system=255, source_component=190)
        links = [first]
        try:
            base = first.local_address[1]
            for i in range(1, count):
                links.append(
                    await MavlinkLink.open(
                        f"udpin:127.0.0.1:{base + i}", source_system=255, source_component=190
                    )
                )
            return links
        except Exception:
            for link in links:
                await link.close()
    raise RuntimeError("no consecutive free UDP ports")


@pytest.mark.parametrize("stop_signal", [signal.SIGTERM, signal.SIGINT])
async def test_cli_runs_a_fleet_and_stops_cleanly(stop_signal):
    links = await _consecutive_listeners(2)
    base = links[0].local_address[1]
    proc = await asyncio.create_subprocess_exec(
        sys.executable,
        "-m",
        "uavfleet",
        "mock-vehicle",
        "--out",
        f"udpout:127.0.0.1:{base}",
        "--count",
        "2",
        "--sysid",
        "11",
        "--time-scale",
        "5",
        stdout=asyncio.subprocess.PIPE,
        stderr=asyncio.subprocess.PIPE,
    )
    try:
        async with asyncio.timeout(20):
            for link, sysid in zip(links, (11, 12), strict=True):
                hb = await link.wait_for(lambda m: m.get_type() == "HEARTBEAT", timeout_s=15)
                assert hb.get_srcSystem() == sysid
            proc.send_signal(stop_signal)
            out, err = await proc.communicate()
        assert proc.returncode == 0, err.decode()
        lines = out.decode().splitlines()
        assert lines[0].startswith("mock-vehicle sysid=11 endpoint=udpout:127.0.0.1:")
        assert lines[1].startswith("mock-vehicle sysid=12")
        assert "stopped" in err.decode() and "Traceback" not in err.decode()
    finally:
        if proc.returncode is None:
            proc.kill()
            await proc.wait()
        for link in links:
            await link.close()


async def test_cli_bad_option_exits_2_without_traceback():
    proc = await asyncio.create_subprocess_exec(
        sys.executable,
        "-m",
        "uavfleet",
        "mock-vehicle",
        "--out",
        "udpin:127.0.0.1:1",
        stdout=asyncio.subprocess.PIPE,
        stderr=asyncio.subprocess.PIPE,
    )
    async with asyncio.timeout(20):
        _out, err = await proc.communicate()
    assert proc.returncode == 2
    assert err.decode().startswith("error: ") and "Traceback" not in err.decode()


def test_a_vehicle_loop_that_fails_ends_the_command_with_the_bug_status(monkeypatch, capsys):
    """It used to log the error and keep the process up, silent, until its --duration, then
    exit 0. Without a --duration it would never end: the file's timeout fails the test."""
    from sim.mock_vehicle.copter import Copter
    from uavfleet.cli import EXIT_INTERNAL, main

    real_advance, calls = Copter.advance, []

    def failing_advance(self, now):
        calls.append(now)
        if len(calls) > 20:  # once it has flown a little
            raise RuntimeError("the physics blew up")
        return real_advance(self, now)

    monkeypatch.setattr(Copter, "advance", failing_advance)
    status = main(["mock-vehicle", "--listen", "udpin:127.0.0.1:0", "--count", "1"])
    out, err = capsys.readouterr()
    assert status == EXIT_INTERNAL
    assert out.startswith("mock-vehicle sysid=1 ")  # it was up, then its loop failed
    assert err.count("\n") == 1 and "RuntimeError: the physics blew up" in err
    assert "Traceback" not in err and "mock-vehicle stopped" not in err


async def test_a_failed_loop_is_raised_by_run_and_by_the_context_manager(monkeypatch):
    from sim.mock_vehicle import MockVehicle, MockVehicleConfig
    from sim.mock_vehicle.copter import Copter

    def failing_advance(self, now):
        raise RuntimeError("boom")

    monkeypatch.setattr(Copter, "advance", failing_advance)
    config = MockVehicleConfig(sysid=1, listen="udpin:127.0.0.1:0")
    with pytest.raises(RuntimeError, match="boom"):
        await MockVehicle(config).run()
    with pytest.raises(RuntimeError, match="boom"):
        async with MockVehicle(config) as vehicle:
            await asyncio.wait([vehicle.loop_task])  # it ends at once: its first step fails
