"""The asyncio MAVLink link: pymavlink's dialect as a codec over our own non-blocking transports.

pymavlink's ``mavutil`` connections poll and block (``recv_match``); here the ``MAVLink`` dialect
object only encodes and decodes, and asyncio owns the sockets: a non-blocking UDP socket watched
with ``loop.add_reader`` (each wake-up drains up to ``_UDP_DRAIN`` datagrams, which doubles the
telemetry rate over a ``DatagramProtocol``'s one datagram per loop iteration), asyncio streams
for TCP, and a raw-mode serial device (termios) watched the same way. Every decoded message goes
through ONE dispatcher to the handlers registered with :meth:`MavlinkLink.add_handler`; waits
(:meth:`MavlinkLink.wait_for`) and streams (:meth:`MavlinkLink.messages`, a
:class:`~uavfleet.mavlink.stream.Stream`) are handlers too, each bounded in time or size.

The codec (pymavlink's dialect, signing) lives in :mod:`uavfleet.mavlink.codec`, the raw serial
setup in :mod:`uavfleet.mavlink.serial_port`; this module re-exports the codec names callers
import from here (``dialect``, ``Message``, ``new_codec``, ``setup_signing``...).
"""

from __future__ import annotations

import asyncio
import collections
import contextlib
import logging
import os
import socket
import time
from collections.abc import Callable
from typing import Any

from uavfleet.mavlink.codec import (
    Message,
    dialect,
    new_codec,
    reset_parser,
    setup_signing,
    signing_key_from_text,
)
from uavfleet.mavlink.endpoint import Endpoint
from uavfleet.mavlink.errors import ConnectionTimeout, EndpointError, MavlinkError
from uavfleet.mavlink.serial_port import open_raw_serial
from uavfleet.mavlink.stream import Stream

__all__ = [
    "UDP_RCVBUF_BYTES",
    "MavlinkLink",
    "Message",
    "dialect",
    "new_codec",
    "setup_signing",
    "signing_key_from_text",
]

log = logging.getLogger(__name__)

Handler = Callable[[Message], None]
Predicate = Callable[[Message], bool]

#: Bursts of telemetry overflow the default socket buffer (about 200 KiB); ask for more.
UDP_RCVBUF_BYTES = 4 * 1024 * 1024
_TCP_READ_BYTES = 65536
_UDP_DRAIN = 256
_SERIAL_DRAIN = 64
_UDP_MAX_DATAGRAM = 65535
_V2_MAGIC = 0xFD
_V2_MIN_FRAME = 12  # header 10 + CRC 2, before the payload
_SIGNATURE_LEN = 13
_TCP_RECONNECT_S = 0.5


class MavlinkLink:
    """One MAVLink 2 connection with explicit source ids. Create with :meth:`open`."""

    def __init__(
        self,
        endpoint: Endpoint,
        *,
        source_system: int,
        source_component: int,
        signing_key: bytes | None = None,
        signing_link_id: int = 0,
    ) -> None:
        if not 1 <= source_system <= 255 or not 0 <= source_component <= 255:
            raise MavlinkError(
                f"source ids out of range: system {source_system} (1..255), "
                f"component {source_component} (0..255)"
            )
        self.endpoint = endpoint
        self.source_system = source_system
        self.source_component = source_component
        self.mav = new_codec(source_system, source_component)
        if signing_key is not None:
            setup_signing(self.mav, signing_key, signing_link_id)
        self.counters: collections.Counter[str] = collections.Counter()
        self.last_receive_s = 0.0
        self._handlers: list[Handler] = []
        self._udp: socket.socket | None = None
        self._serial_fd: int | None = None
        self._peer: tuple[str, int] | None = None
        self._writer: asyncio.StreamWriter | None = None
        self._server: asyncio.Server | None = None
        self._tasks: set[asyncio.Task[None]] = set()
        self._closed = False
        self._local: tuple[str, int] | None = None

    # ----------------------------------------------------------------------------- opening
    @classmethod
    async def open(
        cls,
        endpoint: Endpoint | str,
        *,
        source_system: int,
        source_component: int,
        signing_key: bytes | None = None,
        signing_link_id: int = 0,
    ) -> MavlinkLink:
        """Open a link. ``signing_key`` (32 bytes) signs all output and drops unsigned input."""
        ep = Endpoint.parse(endpoint) if isinstance(endpoint, str) else endpoint
        link = cls(
            ep,
            source_system=source_system,
            source_component=source_component,
            signing_key=signing_key,
            signing_link_id=signing_link_id,
        )
        try:
            await link._open_transport()
        except OSError as exc:
            await link.close()
            raise EndpointError(f"cannot open MAVLink endpoint {ep}: {exc}") from exc
        except BaseException:
            await link.close()
            raise
        return link

    async def _open_transport(self) -> None:
        loop = asyncio.get_running_loop()
        ep = self.endpoint
        if ep.kind == "serial":
            self._open_serial()
            return
        if ep.kind in ("udpin", "udpout"):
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
            self._udp = sock
            self._local = sock.getsockname()[:2]
            loop.add_reader(sock.fileno(), self._on_udp_readable)
            if ep.kind == "udpout":
                self._peer = (ep.host, ep.port)
        elif ep.kind == "tcp":
            async with asyncio.timeout(5.0):
                reader, writer = await asyncio.open_connection(ep.host, ep.port)
            self._attach_stream(reader, writer)
        else:  # tcpin
            self._server = await asyncio.start_server(self._on_client, ep.host, ep.port)
            self._local = self._server.sockets[0].getsockname()[:2]
        log.debug("mavlink link open", extra={"event": {"endpoint": str(ep), "local": self._local}})

    def _open_serial(self) -> None:
        self._serial_fd = open_raw_serial(self.endpoint)
        self._peer = (self.endpoint.device, self.endpoint.baud)
        asyncio.get_running_loop().add_reader(self._serial_fd, self._on_serial_readable)

    def _on_serial_readable(self) -> None:
        fd = self._serial_fd
        if fd is None:
            return
        for _ in range(_SERIAL_DRAIN):
            try:
                data = os.read(fd, _TCP_READ_BYTES)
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
            self._feed(data)

    def _attach_stream(self, reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
        self._writer = writer
        self._local = writer.get_extra_info("sockname")[:2]
        self._peer = writer.get_extra_info("peername")[:2]
        self._spawn(self._read_stream(reader, writer))

    def _spawn(self, coro: Any) -> None:
        task = asyncio.get_running_loop().create_task(coro)
        self._tasks.add(task)
        task.add_done_callback(self._tasks.discard)

    async def _on_client(self, reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
        if self._closed or self._writer is not None:
            # tcpin serves one client at a time, as pymavlink's does.
            writer.close()
            self.counters["tcp_rejected"] += 1
            return
        self._attach_stream(reader, writer)

    async def _read_stream(
        self, reader: asyncio.StreamReader, writer: asyncio.StreamWriter
    ) -> None:
        try:
            while True:
                data = await reader.read(_TCP_READ_BYTES)
                if not data:
                    break
                self._feed(data)
        except (ConnectionError, OSError) as exc:
            log.debug("tcp read error on %s: %s", self.endpoint, exc)
        finally:
            if self._writer is writer:
                self._writer = None
            writer.close()
            reset_parser(self.mav)
        if not self._closed and self.endpoint.kind == "tcp":
            self._spawn(self._reconnect())

    async def _reconnect(self) -> None:
        ep = self.endpoint
        while not self._closed:
            await asyncio.sleep(_TCP_RECONNECT_S)
            try:
                async with asyncio.timeout(5.0):
                    reader, writer = await asyncio.open_connection(ep.host, ep.port)
            except (OSError, TimeoutError):
                continue
            self.counters["tcp_reconnects"] += 1
            self._attach_stream(reader, writer)
            return

    # ----------------------------------------------------------------------------- receiving
    def _on_udp_readable(self) -> None:
        sock = self._udp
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
            self._on_datagram(data, addr)

    def _on_datagram(self, data: bytes, addr: tuple[str, int]) -> None:
        if self.endpoint.kind == "udpin":
            self._peer = addr[:2]  # answer whoever spoke last, like pymavlink's udpin
        # Fast path: a datagram that is exactly one MAVLink 2 frame (what autopilots send) goes
        # straight to the decoder (CRC and signature checked there), skipping the byte-wise
        # framing state machine; anything else takes the general path.
        n = len(data)
        if n >= _V2_MIN_FRAME and data[0] == _V2_MAGIC and not data[2] & ~1:
            expected = data[1] + _V2_MIN_FRAME + (_SIGNATURE_LEN if data[2] & 1 else 0)
            if n == expected:
                self.counters["bytes_in"] += n
                try:
                    msg = self.mav.decode(bytearray(data))
                except Exception:
                    self.counters["bad"] += 1
                    return
                self._deliver(msg)
                return
        self._feed(data)
        reset_parser(self.mav)

    def _feed(self, data: bytes) -> None:
        self.counters["bytes_in"] += len(data)
        try:
            msgs = self.mav.parse_buffer(data)
        except Exception as exc:  # robust parsing should catch all; never let bytes kill the link
            self.counters["bad"] += 1
            log.debug("mavlink parse error on %s: %s", self.endpoint, exc)
            reset_parser(self.mav)
            return
        if not msgs:
            return
        for msg in msgs:
            self._deliver(msg)

    def _deliver(self, msg: Message) -> None:
        kind = msg.get_type()
        if kind == "BAD_DATA" or kind.startswith("UNKNOWN_"):
            # Unknown ids are not even CRC-checked by pymavlink: treat them as noise.
            self.counters["bad"] += 1
            return
        self._dispatch(msg)

    def _dispatch(self, msg: Message) -> None:
        self.counters["received"] += 1
        self.last_receive_s = time.monotonic()
        for handler in tuple(self._handlers):
            try:
                handler(msg)
            except Exception:
                self.counters["handler_errors"] += 1
                log.exception("mavlink handler failed on %s", msg.get_type())

    def add_handler(self, handler: Handler) -> Callable[[], None]:
        """Call ``handler(msg)`` for every decoded message, in the event loop; returns a remover.

        Handlers must not block; an exception is logged and counted, the link goes on."""
        self._handlers.append(handler)

        def remove() -> None:
            with contextlib.suppress(ValueError):
                self._handlers.remove(handler)

        return remove

    async def wait_for(self, predicate: Predicate, *, timeout_s: float) -> Message:
        """The next message for which ``predicate`` is true; :class:`ConnectionTimeout` after
        ``timeout_s`` seconds."""
        future: asyncio.Future[Message] = asyncio.get_running_loop().create_future()

        def check(msg: Message) -> None:
            if not future.done() and predicate(msg):
                future.set_result(msg)

        remove = self.add_handler(check)
        try:
            async with asyncio.timeout(timeout_s):
                return await future
        except TimeoutError:
            raise ConnectionTimeout(
                f"no matching MAVLink message on {self.endpoint} within {timeout_s:g} s"
            ) from None
        finally:
            remove()

    def messages(
        self, predicate: Predicate | None = None, *, maxsize: int = 256
    ) -> Stream[Message]:
        """An async iterator over incoming messages (optionally filtered), newest kept when full;
        ``close()`` it (or leave its ``async with``) to detach it."""
        remove: list[Callable[[], None]] = []
        stream: Stream[Message] = Stream(maxsize, on_close=lambda: remove[0]())

        def on_message(msg: Message) -> None:
            if predicate is None or predicate(msg):
                stream.push(msg)

        remove.append(self.add_handler(on_message))
        return stream

    # ----------------------------------------------------------------------------- sending
    def send(self, msg: Message) -> bool:
        """Encode (and sign, if signing is on) and send one message; False if there is nobody to
        send to yet (udpin before the first peer, tcp while disconnected) or the link is closed."""
        if self._closed:
            return False
        return self.send_bytes(self.encode(msg))

    def encode(self, msg: Message) -> bytes:
        """Frame one message with this link's ids, next sequence number and signature."""
        data: bytes = msg.pack(self.mav)
        # pymavlink's pack() leaves the sequence number alone (its mavfile.send bumps it).
        self.mav.seq = (self.mav.seq + 1) % 256
        return data

    def send_bytes(self, data: bytes) -> bool:
        """Send already-encoded bytes (a forwarded frame, a benchmark burst)."""
        if self._closed:
            return False
        if self._udp is not None:
            if self._peer is None:
                self.counters["no_peer"] += 1
                return False
            try:
                self._udp.sendto(data, self._peer)
            except (BlockingIOError, InterruptedError):
                self.counters["send_dropped"] += 1  # socket buffer full: UDP may drop, so do we
                return False
            except OSError as exc:
                self.counters["socket_errors"] += 1
                log.debug("udp send error on %s: %s", self.endpoint, exc)
                return False
        elif self._serial_fd is not None:
            try:
                written = os.write(self._serial_fd, data)
            except (BlockingIOError, InterruptedError):
                self.counters["send_dropped"] += 1  # radio buffer full: drop, MAVLink resyncs
                return False
            except OSError as exc:
                self.counters["socket_errors"] += 1
                log.debug("serial write error on %s: %s", self.endpoint, exc)
                return False
            if written < len(data):
                self.counters["send_partial"] += 1
        elif self._writer is not None and not self._writer.is_closing():
            self._writer.write(data)
        else:
            self.counters["no_peer"] += 1
            return False
        self.counters["sent"] += 1
        return True

    # ----------------------------------------------------------------------------- state
    @property
    def local_address(self) -> tuple[str, int] | None:
        """The bound (host, port): read the port back after opening ``udpin:127.0.0.1:0``."""
        return self._local

    @property
    def peer_address(self) -> tuple[str, int] | None:
        """Where replies go: the udpout target, the last udpin sender, or the TCP peer."""
        return self._peer

    @property
    def closed(self) -> bool:
        return self._closed

    async def close(self) -> None:
        """Close the transport and stop the reader tasks; safe to call twice."""
        if self._closed:
            return
        self._closed = True
        if self._udp is not None:
            with contextlib.suppress(Exception):
                asyncio.get_running_loop().remove_reader(self._udp.fileno())
            self._udp.close()
        if self._serial_fd is not None:
            with contextlib.suppress(Exception):
                asyncio.get_running_loop().remove_reader(self._serial_fd)
            os.close(self._serial_fd)
            self._serial_fd = None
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
        self._handlers.clear()

    async def __aenter__(self) -> MavlinkLink:
        return self

    async def __aexit__(self, *exc: object) -> None:
        await self.close()
