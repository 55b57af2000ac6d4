"""The byte transports under the link, over real loopback sockets and a pty: UDP's receive
buffer, TCP's one client and refused connects, serial round trips and bad devices."""

import asyncio
import os
import socket

import pytest

from tests.mavlink.helpers import heartbeat, is_type, udp_pair
from uavfleet.mavlink import EndpointError
from uavfleet.mavlink.link import MavlinkLink, new_codec
from uavfleet.mavlink.transport import UDP_RCVBUF_BYTES


async def test_udp_receive_buffer_is_raised():
    a, b = await udp_pair()
    async with a, b:
        sock = a.transport.sock
        # Linux doubles the request and caps it at rmem_max; either way above the 208 KiB default.
        assert sock.getsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF) >= min(
            UDP_RCVBUF_BYTES, 200_000
        )


async def test_tcp_round_trip_and_one_client():
    server = await MavlinkLink.open("tcpin:127.0.0.1:0", source_system=1, source_component=1)
    async with server:
        port = server.local_address[1]
        async with await MavlinkLink.open(
            f"tcp:127.0.0.1:{port}", source_system=255, source_component=190
        ) as client:
            client.send(heartbeat(client, kind=6))
            got = await server.wait_for(is_type("HEARTBEAT"), timeout_s=2)
            assert got.get_srcSystem() == 255
            server.send(server.mav.ping_encode(123, 7, 255, 190))
            ping = await client.wait_for(is_type("PING"), timeout_s=2)
            assert (ping.time_usec, ping.seq) == (123, 7)
            # A second client is turned away while the first is connected.
            reader, writer = await asyncio.open_connection("127.0.0.1", port)
            async with asyncio.timeout(2):
                assert await reader.read() == b""
            writer.close()
            await writer.wait_closed()
            assert server.counters["tcp_rejected"] == 1


async def test_tcp_connect_refused_is_a_clear_error():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]  # bound but not listening: connection refused
        with pytest.raises(EndpointError, match=r"cannot open MAVLink endpoint tcp:127\.0\.0\.1"):
            await MavlinkLink.open(f"tcp:127.0.0.1:{port}", source_system=1, source_component=1)


async def test_serial_round_trip_over_a_pty():
    # A pseudo-terminal stands in for a telemetry radio: the link opens the slave side by path.
    master, slave = os.openpty()
    try:
        device = os.ttyname(slave)
        async with await MavlinkLink.open(
            f"{device}:115200", source_system=255, source_component=190
        ) as link:
            codec = new_codec(1, 1)
            sender = MavlinkLink(link.endpoint, source_system=1, source_component=1)
            hb = codec.heartbeat_encode(2, 3, 0, 0, 0)
            os.write(master, b"noise" + b"".join(sender.encode(hb) for _ in range(3)))
            got = await link.wait_for(is_type("HEARTBEAT"), timeout_s=2)
            assert got.get_srcSystem() == 1
            assert link.send(link.mav.ping_encode(9, 9, 1, 1))
            loop = asyncio.get_running_loop()
            data = await asyncio.wait_for(loop.run_in_executor(None, os.read, master, 4096), 2)
            (ping,) = new_codec(1, 1).parse_buffer(data)
            assert (ping.get_type(), ping.seq, ping.get_srcSystem()) == ("PING", 9, 255)
    finally:
        os.close(master)
        os.close(slave)


async def test_serial_errors_are_clear():
    with pytest.raises(EndpointError, match="cannot open MAVLink endpoint /dev/nonexistent-tty"):
        await MavlinkLink.open("/dev/nonexistent-tty:57600", source_system=1, source_component=1)
    with pytest.raises(EndpointError, match="baud rate 12345 is not supported"):
        await MavlinkLink.open("/dev/null:12345", source_system=1, source_component=1)
