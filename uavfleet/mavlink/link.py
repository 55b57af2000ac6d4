"""The asyncio MAVLink link: pymavlink's dialect as a codec over our own non-blocking transports.

pymavlink's ``mavutil`` connections poll and block (``recv_match``); here the ``MAVLink`` dialect
object only encodes and decodes, and asyncio owns the sockets through one
:mod:`~uavfleet.mavlink.transport` per endpoint kind (UDP, serial, TCP), which only moves bytes.
Every decoded message goes through ONE dispatcher to the handlers registered with
:meth:`MavlinkLink.add_handler`; waits (:meth:`MavlinkLink.wait_for`) and streams
(:meth:`MavlinkLink.messages`, a :class:`~uavfleet.mavlink.stream.Stream`) are handlers too, each
bounded in time or size.

The codec (pymavlink's dialect, signing) lives in :mod:`uavfleet.mavlink.codec`; this module
re-exports the codec names callers import from here (``dialect``, ``Message``, ``new_codec``,
``setup_signing``...).
"""

from __future__ import annotations

import asyncio
import collections
import contextlib
import logging
import time
from collections.abc import Callable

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
from uavfleet.mavlink.stream import Stream
from uavfleet.mavlink.transport import UDP_RCVBUF_BYTES, Transport, transport_for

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

_V2_MAGIC = 0xFD
_V2_MIN_FRAME = 12  # header 10 + CRC 2, before the payload
_SIGNATURE_LEN = 13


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
        self.transport: Transport | None = None
        """The bytes' way in and out (None until opened)."""
        self._closed = False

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
        self.transport = transport_for(self.endpoint, self, self.counters)
        await self.transport.open()
        log.debug(
            "mavlink link open",
            extra={"event": {"endpoint": str(self.endpoint), "local": self.local_address}},
        )

    # ----------------------------------------------------------------------------- receiving
    def receive_datagram(self, data: bytes) -> None:
        """One datagram from the transport. Fast path: a datagram that is exactly one MAVLink 2
        frame (what autopilots send) goes straight to the decoder (CRC and signature checked
        there), skipping the byte-wise framing state machine; anything else takes the general
        path."""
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
        self.receive_bytes(data)
        reset_parser(self.mav)

    def receive_bytes(self, data: bytes) -> None:
        """Stream bytes from the transport, frames split anywhere."""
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

    def stream_ended(self) -> None:
        reset_parser(self.mav)  # a frame half read when the stream broke is void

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
        if self.transport is None:
            self.counters["no_peer"] += 1
            return False
        if not self.transport.send(data):
            return False
        self.counters["sent"] += 1
        return True

    # ----------------------------------------------------------------------------- state
    @property
    def local_address(self) -> tuple[str, int] | None:
        """The bound (host, port): read the port back after opening ``udpin:127.0.0.1:0``."""
        return None if self.transport is None else self.transport.local

    @property
    def peer_address(self) -> tuple[str, int] | None:
        """Where replies go: the udpout target, the last udpin sender, or the TCP peer."""
        return None if self.transport is None else self.transport.peer

    @property
    def closed(self) -> bool:
        return self._closed

    async def close(self) -> None:
        """Close the transport and stop the reader tasks; safe to call twice."""
        if self._closed:
            return
        self._closed = True
        if self.transport is not None:
            await self.transport.close()
        self._handlers.clear()

    async def __aenter__(self) -> MavlinkLink:
        return self

    async def __aexit__(self, *exc: object) -> None:
        await self.close()
