"""MAVLink link figures on loopback: command-to-ACK round trip and telemetry messages per second.

    .venv/bin/python benchmarks/mavlink_link.py [--commands 2000] [--frames 200000]

1. Round trip: a mock vehicle runs in its own process (``uavfleet mock-vehicle``, time scale 1);
   this process sends COMMAND_LONG (DO_CHANGE_SPEED, accepted) and waits for its COMMAND_ACK, one
   at a time, through the raw link and through the ``Vehicle`` facade.
2. Telemetry: another process blasts pre-encoded, distinct telemetry frames (GLOBAL_POSITION_INT,
   ATTITUDE, VFR_HUD, one per datagram, as autopilots send them) as fast as it can; the receiver
   decodes and dispatches them. Reported: messages/s from the first to the last one received (the
   rest the kernel dropped: the sender is faster than any Python receiver). The same blast is
   measured, in the same run, against the STACK.md prototype: ``mavutil.mavlink_connection`` +
   ``loop.add_reader`` draining ``recv_match(blocking=False)``.
   Also the receive path without sockets (decode + dispatch of the same frames, in process): the
   CPU cost per message, the ceiling for any transport.
3. The mock vehicle's own telemetry at ``--time-scale 100``, counted through the link.

Prints one line per figure; nothing is asserted (figures go to benchmarks/README.md).
"""

from __future__ import annotations

import argparse
import asyncio
import os
import statistics
import sys
import time
from collections.abc import Callable
from typing import Any

from uavfleet.mavlink import Vehicle
from uavfleet.mavlink.link import MavlinkLink, dialect

BLASTER = r"""
import socket, sys, time
from uavfleet.mavlink.link import dialect
port, count = int(sys.argv[1]), int(sys.argv[2])
mav = dialect.MAVLink(None, srcSystem=1, srcComponent=1)
msgs = [
    mav.global_position_int_encode(1, -353632610, 1491652300, 584000, 10000, 1, 2, 3, 4),
    mav.attitude_encode(1, 0.01, 0.02, 0.03, 0.0, 0.0, 0.0),
    mav.vfr_hud_encode(5.0, 5.0, 90, 50, 594.0, 0.1),
]
frames = []
for i in range(768):  # distinct sequence numbers, as on a real link
    frames.append(msgs[i % 3].pack(mav))
    mav.seq = (mav.seq + 1) % 256
sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
sock.connect(("127.0.0.1", port))
time.sleep(0.3)
n = len(frames)
for i in range(count):
    try:
        sock.send(frames[i % n])
    except (BlockingIOError, ConnectionRefusedError):
        pass
"""


def percentile(values: list[float], q: float) -> float:
    ordered = sorted(values)
    return ordered[min(len(ordered) - 1, int(q * len(ordered)))]


async def start_mock(port: int, time_scale: float) -> asyncio.subprocess.Process:
    return await asyncio.create_subprocess_exec(
        sys.executable, "-m", "uavfleet", "mock-vehicle", "--out", f"udpout:127.0.0.1:{port}",
        "--time-scale", str(time_scale), "--sysid", "1",
        stdout=asyncio.subprocess.DEVNULL, stderr=asyncio.subprocess.DEVNULL,
    )  # fmt: skip


async def stop(proc: asyncio.subprocess.Process) -> None:
    if proc.returncode is None:
        proc.terminate()
    try:
        async with asyncio.timeout(5):
            await proc.wait()
    except TimeoutError:
        proc.kill()
        await proc.wait()


async def round_trips(n: int) -> None:
    async with Vehicle.connect("udpin:127.0.0.1:0", request_streams=False) as vehicle:
        link = vehicle.link
        proc = await start_mock(link.local_address[1], 1.0)
        try:
            async with asyncio.timeout(30):
                await vehicle.wait_ready()
            target = vehicle.target_system
            cmd = dialect.MAV_CMD_DO_CHANGE_SPEED

            def is_ack(m: Any) -> bool:
                return bool(m.get_type() == "COMMAND_ACK" and m.command == cmd)

            raw: list[float] = []
            for _ in range(n):
                msg = link.mav.command_long_encode(target, 1, cmd, 0, 1, 5.0, -1, 0, 0, 0, 0)
                t0 = time.perf_counter()
                link.send(msg)
                await link.wait_for(is_ack, timeout_s=2.0)
                raw.append(time.perf_counter() - t0)
            facade: list[float] = []
            for _ in range(n):
                t0 = time.perf_counter()
                await vehicle.action.set_speed(5.0)
                facade.append(time.perf_counter() - t0)
        finally:
            await stop(proc)
    for name, values in (("MavlinkLink", raw), ("Vehicle.set_speed", facade)):
        print(
            f"command->ACK round trip, {name}, {n} sequential: median "
            f"{statistics.median(values) * 1e3:.3f} ms, p99 {percentile(values, 0.99) * 1e3:.3f} ms"
        )


class Tally:
    def __init__(self) -> None:
        self.n = 0
        self.first = self.last = 0.0

    def __call__(self, _msg: object = None) -> None:
        now = time.perf_counter()
        if self.n == 0:
            self.first = now
        self.last = now
        self.n += 1

    @property
    def rate(self) -> float:
        return self.n / (self.last - self.first) if self.n > 1 else 0.0


async def blast_into(port: int, count: int, tally: Tally) -> None:
    proc = await asyncio.create_subprocess_exec(
        sys.executable, "-c", BLASTER, str(port), str(count)
    )
    async with asyncio.timeout(120):
        await proc.wait()
        while True:  # drain what is still queued in the socket buffer
            seen = tally.n
            await asyncio.sleep(0.2)
            if tally.n == seen:
                return


async def telemetry_link(count: int) -> tuple[Tally, int]:
    async with await MavlinkLink.open(
        "udpin:127.0.0.1:0", source_system=255, source_component=190
    ) as link:
        tally = Tally()
        link.add_handler(tally)
        await blast_into(link.local_address[1], count, tally)
        return tally, link.counters["bad"]


async def telemetry_prototype(count: int) -> Tally:
    os.environ.setdefault("MAVLINK20", "1")
    from pymavlink import mavutil

    conn = mavutil.mavlink_connection("udpin:127.0.0.1:0", source_system=255)
    port = conn.port.getsockname()[1]
    tally = Tally()
    drain: Callable[[], None]

    def drain() -> None:
        while conn.recv_match(blocking=False) is not None:
            tally()

    loop = asyncio.get_running_loop()
    loop.add_reader(conn.fd, drain)
    try:
        await blast_into(port, count, tally)
    finally:
        loop.remove_reader(conn.fd)
        conn.close()
    return tally


def decode_in_process(count: int) -> float:
    from uavfleet.mavlink.endpoint import Endpoint

    mav = dialect.MAVLink(None, srcSystem=1, srcComponent=1)
    msgs = [
        mav.global_position_int_encode(1, -353632610, 1491652300, 584000, 10000, 1, 2, 3, 4),
        mav.attitude_encode(1, 0.01, 0.02, 0.03, 0.0, 0.0, 0.0),
        mav.vfr_hud_encode(5.0, 5.0, 90, 50, 594.0, 0.1),
    ]
    frames = []
    for i in range(count):
        frames.append(msgs[i % 3].pack(mav))
        mav.seq = (mav.seq + 1) % 256
    link = MavlinkLink(Endpoint.parse("udpin:127.0.0.1:0"), source_system=255, source_component=190)
    tally = Tally()
    link.add_handler(tally)
    t0 = time.perf_counter()
    for frame in frames:
        link.receive_datagram(frame)  # the per-datagram receive path, minus the socket
    return count / (time.perf_counter() - t0)


async def mock_telemetry(seconds: float, time_scale: float) -> None:
    async with await MavlinkLink.open(
        "udpin:127.0.0.1:0", source_system=255, source_component=190
    ) as link:
        tally = Tally()
        proc = await start_mock(link.local_address[1], time_scale)
        try:
            await link.wait_for(lambda m: m.get_type() == "HEARTBEAT", timeout_s=30)
            link.add_handler(tally)
            await asyncio.sleep(seconds)
        finally:
            await stop(proc)
        print(
            f"mock vehicle's own telemetry at --time-scale {time_scale:g}: {tally.rate:,.0f} msg/s"
        )


async def main() -> None:
    parser = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    parser.add_argument("--commands", type=int, default=2000, help="round trips per method")
    parser.add_argument("--frames", type=int, default=200_000, help="telemetry frames to blast")
    args = parser.parse_args()
    print(f"load average before: {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores")
    await round_trips(args.commands)
    for _ in range(2):  # alternate, so both see the same machine load
        tally, bad = await telemetry_link(args.frames)
        print(
            f"telemetry, MavlinkLink: {tally.rate:,.0f} msg/s dispatched "
            f"({tally.n} of {args.frames} blasted frames received, {bad} bad)"
        )
        proto = await telemetry_prototype(args.frames)
        print(
            f"telemetry, prototype (mavutil + add_reader + recv_match): {proto.rate:,.0f} msg/s "
            f"({proto.n} received)"
        )
    rate = decode_in_process(60_000)
    print(f"telemetry, MavlinkLink receive path without sockets: {rate:,.0f} msg/s")
    await mock_telemetry(3.0, 100.0)


if __name__ == "__main__":
    asyncio.run(main())
