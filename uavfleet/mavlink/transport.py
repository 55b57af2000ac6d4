"""The byte transports under a :class:`~uavfleet.mavlink.link.MavlinkLink`: UDP, serial, TCP.

Each one only moves bytes. It hands what it reads to its :class:`Receiver` (the link, which
frames, checks and dispatches) and sends what it is given, counting its own drops and errors in
the link's counters. asyncio owns every descriptor: a non-blocking UDP socket or raw-mode serial
device watched with ``loop.add_reader`` (each wake-up drains a bounded number of reads, so one
busy link cannot starve the loop; for UDP that doubles the telemetry rate over a
``DatagramProtocol``'s one datagram per loop iteration), asyncio streams for TCP.
"""

from __future__ import annotations

import asyncio
import collections
import contextlib
import logging
import os
import socket
from collections.abc import Coroutine
from typing import Any, Protocol

from uavfleet.mavlink.endpoint import Endpoint
from uavfleet.mavlink.serial_port import open_raw_serial

log = logging.getLogger(__name__)

#: Bursts of telemetry overflow the default socket buffer (about 200 KiB); ask for more.
UDP_RCVBUF_BYTES = 4 * 1024 * 1024
_READ_BYTES = 65536
_UDP_DRAIN = 256
_SERIAL_DRAIN = 64
_UDP_MAX_DATAGRAM = 65535
_TCP_RECONNECT_S = 0.5
_TCP_CONNECT_S = 5.0

Address = tuple[str, int]


class Receiver(Protocol):
    """Where a transport's bytes go (the link)."""

    def receive_datagram(self, data: bytes) -> None:
        """One UDP datagram (often exactly one frame)."""

    def receive_bytes(self, data: bytes) -> None:
        """A piece of a byte stream (serial, TCP), frames split anywhere."""

    def stream_ended(self) -> None:
        """The stream broke: a frame half read is void."""


class Transport:
    """One open endpoint. ``local``: the bound address; ``peer``: where sends go (None: nobody
    to send to yet)."""

    def __init__(self, endpoint: Endpoint, receiver: Receiver, counters: collections.Counter[str]):
        self.endpoint = endpoint
        self.receiver = receiver
        self.counters = counters
        self.local: Address | None = None
        self.peer: Address | None = None
        self.closed = False

    async def open(self) -> None:
        raise NotImplementedError

    def send(self, data: bytes) -> bool:
        """Send already-framed bytes; False (counted) when they could not go."""
        raise NotImplementedError

    async def close(self) -> None:
        self.closed = True


def transport_for(
    endpoint: Endpoint, receiver: Receiver, counters: collections.Counter[str]
) -> Transport:
    """The transport an endpoint's kind calls for (not opened yet)."""
    if endpoint.kind == "serial":
        return SerialTransport(endpoint, receiver, counters)
    if endpoint.kind in ("udpin", "udpout"):
        return UdpTransport(endpoint, receiver, counters)
    return TcpTransport(endpoint, receiver, counters)


class UdpTransport(Transport):
    """``udpin`` binds and answers whoever spoke last; ``udpout`` sends to a fixed peer."""

    sock: socket.socket | None = None

    async def open(self) -> None:
        ep = self.endpoint
        sock = socket.socket(
            socket.AF_INET6 if ":" in ep.host else socket.AF_INET, socket.SOCK_DGRAM
        )
        try:
            sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, UDP_RCVBUF_BYTES)
            sock.setblocking(False)
            if ep.kind == "udpin":
                sock.bind((ep.host, ep.port))
            else:
                sock.connect((ep.host, ep.port))
        except OSError:
            sock.close()
            raise
        self.sock = sock
        self.local = sock.getsockname()[:2]
        asyncio.get_running_loop().add_reader(sock.fileno(), self._on_readable)
        if ep.kind == "udpout":
            self.peer = (ep.host, ep.port)

    def _on_readable(self) -> None:
        sock = self.sock
        if sock is None:
            return
        for _ in range(_UDP_DRAIN):  # bounded, so one busy link cannot starve the loop
            try:
                data, addr = sock.recvfrom(_UDP_MAX_DATAGRAM)
            except (BlockingIOError, InterruptedError):
                return
            except OSError as exc:
                # ICMP port-unreachable on a udpout link whose peer is not up yet: not fatal.
                self.counters["socket_errors"] += 1
                log.debug("udp error on %s: %s", self.endpoint, exc)
                return
            if self.endpoint.kind == "udpin":
                self.peer = addr[:2]  # answer whoever spoke last, like pymavlink's udpin
            self.receiver.receive_datagram(data)

    def send(self, data: bytes) -> bool:
        if self.sock is None or self.peer is None:
            self.counters["no_peer"] += 1
            return False
        try:
            self.sock.sendto(data, self.peer)
        except (BlockingIOError, InterruptedError):
            self.counters["send_dropped"] += 1  # socket buffer full: UDP may drop, so do we
            return False
        except OSError as exc:
            self.counters["socket_errors"] += 1
            log.debug("udp send error on %s: %s", self.endpoint, exc)
            return False
        return True

    async def close(self) -> None:
        await super().close()
        if self.sock is not None:
            with contextlib.suppress(Exception):
                asyncio.get_running_loop().remove_reader(self.sock.fileno())
            self.sock.close()


class SerialTransport(Transport):
    """A telemetry radio or USB autopilot: a raw-mode serial device (``peer`` is device, baud)."""

    fd: int | None = None

    async def open(self) -> None:
        self.fd = open_raw_serial(self.endpoint)
        self.peer = (self.endpoint.device, self.endpoint.baud)
        asyncio.get_running_loop().add_reader(self.fd, self._on_readable)

    def _on_readable(self) -> None:
        fd = self.fd
        if fd is None:
            return
        for _ in range(_SERIAL_DRAIN):
            try:
                data = os.read(fd, _READ_BYTES)
            except (BlockingIOError, InterruptedError):
                return
            except OSError as exc:
                # The device went away (USB unplugged, pty closed): stop watching, keep the link
                # object usable so the owner sees silence and decides (link_age_s grows).
                self.counters["socket_errors"] += 1
                log.warning("serial read error on %s: %s", self.endpoint, exc)
                asyncio.get_running_loop().remove_reader(fd)
                return
            if not data:
                return
            self.receiver.receive_bytes(data)

    def send(self, data: bytes) -> bool:
        if self.fd is None:
            self.counters["no_peer"] += 1
            return False
        try:
            written = os.write(self.fd, data)
        except (BlockingIOError, InterruptedError):
            self.counters["send_dropped"] += 1  # radio buffer full: drop, MAVLink resyncs
            return False
        except OSError as exc:
            self.counters["socket_errors"] += 1
            log.debug("serial write error on %s: %s", self.endpoint, exc)
            return False
        if written < len(data):
            self.counters["send_partial"] += 1
        return True

    async def close(self) -> None:
        await super().close()
        if self.fd is not None:
            with contextlib.suppress(Exception):
                asyncio.get_running_loop().remove_reader(self.fd)
            os.close(self.fd)
            self.fd = None


class TcpTransport(Transport):
    """``tcp`` connects (and reconnects after a drop); ``tcpin`` listens and serves one client
    at a time, as pymavlink's does."""

    def __init__(self, endpoint: Endpoint, receiver: Receiver, counters: collections.Counter[str]):
        super().__init__(endpoint, receiver, counters)
        self._writer: asyncio.StreamWriter | None = None
        self._server: asyncio.Server | None = None
        self._tasks: set[asyncio.Task[None]] = set()

    async def open(self) -> None:
        ep = self.endpoint
        if ep.kind == "tcp":
            async with asyncio.timeout(_TCP_CONNECT_S):
                reader, writer = await asyncio.open_connection(ep.host, ep.port)
            self._attach(reader, writer)
        else:  # tcpin
            self._server = await asyncio.start_server(self._on_client, ep.host, ep.port)
            self.local = self._server.sockets[0].getsockname()[:2]

    def _attach(self, reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
        self._writer = writer
        self.local = writer.get_extra_info("sockname")[:2]
        self.peer = writer.get_extra_info("peername")[:2]
        self._spawn(self._read(reader, writer))

    def _spawn(self, coro: Coroutine[Any, Any, None]) -> None:
        task = asyncio.get_running_loop().create_task(coro)
        self._tasks.add(task)
        task.add_done_callback(self._tasks.discard)

    async def _on_client(self, reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
        if self.closed or self._writer is not None:
            writer.close()  # one client at a time
            self.counters["tcp_rejected"] += 1
            return
        self._attach(reader, writer)

    async def _read(self, reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
        try:
            while True:
                data = await reader.read(_READ_BYTES)
                if not data:
                    break
                self.receiver.receive_bytes(data)
        except (ConnectionError, OSError) as exc:
            log.debug("tcp read error on %s: %s", self.endpoint, exc)
        finally:
            if self._writer is writer:
                self._writer = None
            writer.close()
            self.receiver.stream_ended()
        if not self.closed and self.endpoint.kind == "tcp":
            self._spawn(self._reconnect())

    async def _reconnect(self) -> None:
        ep = self.endpoint
        while not self.closed:
            await asyncio.sleep(_TCP_RECONNECT_S)
            try:
                async with asyncio.timeout(_TCP_CONNECT_S):
                    reader, writer = await asyncio.open_connection(ep.host, ep.port)
            except (OSError, TimeoutError):
                continue
            self.counters["tcp_reconnects"] += 1
            self._attach(reader, writer)
            return

    def send(self, data: bytes) -> bool:
        if self._writer is None or self._writer.is_closing():
            self.counters["no_peer"] += 1
            return False
        self._writer.write(data)
        return True

    async def close(self) -> None:
        await super().close()
        if self._writer is not None:
            self._writer.close()
        if self._server is not None:
            self._server.close()
        for task in list(self._tasks):
            task.cancel()
        for task in list(self._tasks):
            with contextlib.suppress(asyncio.CancelledError, Exception):
                await task
        if self._server is not None:
            with contextlib.suppress(Exception):
                await self._server.wait_closed()
