"""Interop with a ground station nobody here wrote: MAVProxy drives the mock vehicle, and the
Vehicle facade flies the mock through MAVProxy as a router (as behind a companion-computer router).

Needs ``pip install --no-deps MAVProxy pyserial`` (the Makefile's install step does it)."""

from __future__ import annotations

import asyncio
import contextlib
import re
import socket
import sys
from collections.abc import AsyncIterator
from pathlib import Path

import pytest

from sim.mock_vehicle import MockVehicle, MockVehicleConfig
from tests.mavlink.helpers import fly_up, offset
from uavfleet.core.ports import free_port
from uavfleet.mavlink import Vehicle, ground_distance_m

MAVPROXY = Path(sys.executable).parent / "mavproxy.py"
# MAVProxy comes with the set-up (make install): a missing one fails here rather than skipping.
pytestmark = [pytest.mark.timeout(90), pytest.mark.slow]


class MavProxy:
    """A mavproxy.py subprocess: lines of its output, commands on its stdin."""

    def __init__(self, proc: asyncio.subprocess.Process) -> None:
        self.proc = proc
        self.lines: list[str] = []
        self._new = asyncio.Event()
        self._reader = asyncio.ensure_future(self._read())

    async def _read(self) -> None:
        assert self.proc.stdout is not None
        while line := await self.proc.stdout.readline():
            self.lines.append(line.decode(errors="replace").rstrip())
            self._new.set()

    def send(self, command: str) -> None:
        assert self.proc.stdin is not None
        self.proc.stdin.write(command.encode() + b"\n")

    async def expect(self, pattern: str, *, start: int = 0) -> re.Match[str]:
        """Wait for an output line matching ``pattern`` (caller bounds the wait)."""
        regex = re.compile(pattern)
        seen = start
        while True:
            for line in self.lines[seen:]:
                if match := regex.search(line):
                    return match
            seen = len(self.lines)
            if self._reader.done():
                raise AssertionError("MAVProxy exited; output:\n" + "\n".join(self.lines))
            self._new.clear()
            await self._new.wait()

    async def stop(self) -> None:
        if self.proc.returncode is None:
            self.proc.terminate()
            try:
                async with asyncio.timeout(5):
                    await self.proc.wait()
            except TimeoutError:
                self.proc.kill()
                await self.proc.wait()
        self._reader.cancel()
        with contextlib.suppress(asyncio.CancelledError):
            await self._reader
        if self.proc.stdin is not None:
            self.proc.stdin.close()
        transport = getattr(self.proc, "_transport", None)
        if transport is not None:  # close the pipes now, not in a finalizer (ResourceWarning)
            transport.close()


@contextlib.asynccontextmanager
async def mavproxy(tmp_path: Path, *args: str) -> AsyncIterator[MavProxy]:
    proc = await asyncio.create_subprocess_exec(
        sys.executable,
        str(MAVPROXY),
        *args,
        f"--state-basedir={tmp_path}",
        stdin=asyncio.subprocess.PIPE,
        stdout=asyncio.subprocess.PIPE,
        stderr=asyncio.subprocess.STDOUT,
        cwd=tmp_path,
    )
    mp = MavProxy(proc)
    try:
        yield mp
    finally:
        await mp.stop()


async def test_mavproxy_sees_the_mock_and_its_commands_are_accepted(tmp_path):
    port = free_port(socket.SOCK_DGRAM)
    async with mavproxy(tmp_path, f"--master=udpin:127.0.0.1:{port}", "--nowait") as mp:
        config = MockVehicleConfig(sysid=1, out=f"udpout:127.0.0.1:{port}", time_scale=2.0)
        async with MockVehicle(config) as mock:
            async with asyncio.timeout(60):
                await mp.expect(r"Detected vehicle 1:1")
                await mp.expect(r"online system 1")
                mp.send("mode GUIDED")
                await mp.expect(r"DO_SET_MODE: ACCEPTED|SET_MODE: ACCEPTED")
                await mp.expect(r"^Mode GUIDED|GUIDED>")
                mp.send("arm throttle")
                await mp.expect(r"COMPONENT_ARM_DISARM: ACCEPTED")
                await mp.expect(r"ARMED")
                mp.send("takeoff 10")
                await mp.expect(r"NAV_TAKEOFF: ACCEPTED")
                # The altitude MAVProxy reports (GLOBAL_POSITION_INT.relative_alt, mm) rises.
                alts: list[int] = []
                while len(alts) < 2 or alts[-1] <= alts[0] or alts[-1] < 3000:
                    mark = len(mp.lines)
                    mp.send("status GLOBAL_POSITION_INT")
                    match = await mp.expect(
                        r"GLOBAL_POSITION_INT \{.*relative_alt : (-?\d+)", start=mark
                    )
                    alts.append(int(match.group(1)))
                    await asyncio.sleep(0.5)
            assert mock.state.armed and mock.state.mode == "GUIDED"
            assert alts[-1] > alts[0]
            assert mock.counters["commands"] >= 3


async def test_vehicle_flies_the_mock_through_mavproxy_as_a_router(tmp_path):
    port = free_port(socket.SOCK_DGRAM)
    async with Vehicle.connect(
        "udpin:127.0.0.1:0", source_system=254, source_component=191, command_timeout_s=1.0
    ) as v:
        out_port = v.link.local_address[1]
        async with mavproxy(
            tmp_path,
            f"--master=udpin:127.0.0.1:{port}",
            f"--out=udpout:127.0.0.1:{out_port}",
            "--daemon",
            "--no-state",
            "--nowait",
        ):
            config = MockVehicleConfig(sysid=4, out=f"udpout:127.0.0.1:{port}", time_scale=5.0)
            async with MockVehicle(config) as mock:
                async with asyncio.timeout(60):
                    await fly_up(v, 5.0)
                    lat, lon = offset(v, 20.0, 10.0)
                    await v.action.goto(lat, lon, 6.0, radius_m=1.0)
                    truth = mock.state
                    assert ground_distance_m(truth.lat_deg, truth.lon_deg, lat, lon) < 1.5
                    await v.action.land()
                assert v.target_system == 4  # MAVProxy's own heartbeats (a GCS) were ignored
                assert not mock.state.armed and mock.state.alt_rel_m < 0.1
