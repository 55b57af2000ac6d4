"""Connection strings as pymavlink users write them, parsed into one type.

``udpin:HOST:PORT`` and ``udp:HOST:PORT`` listen (and answer the last peer heard),
``udpout:HOST:PORT`` sends to an address, ``tcp:HOST:PORT`` connects, ``tcpin:HOST:PORT`` listens
and accepts one client. A serial device is ``/dev/ttyUSB0:57600`` (or ``serial:/dev/ttyUSB0:57600``,
``COM3:57600``; opened with POSIX termios, so not on Windows).
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Literal

from uavfleet.mavlink.errors import EndpointError

EndpointKind = Literal["udpin", "udpout", "tcp", "tcpin", "serial"]

_NETWORK_KINDS: dict[str, EndpointKind] = {
    "udp": "udpin",
    "udpin": "udpin",
    "udpout": "udpout",
    "tcp": "tcp",
    "tcpin": "tcpin",
}
_DEFAULT_BAUD = 57600
_COM_PORT = re.compile(r"^COM\d+$", re.IGNORECASE)
_EXAMPLES = "udpin:127.0.0.1:14550, udpout:127.0.0.1:14550, tcp:127.0.0.1:5760, /dev/ttyUSB0:57600"


@dataclass(frozen=True, slots=True)
class Endpoint:
    """One MAVLink connection end: ``host``/``port`` (network) or ``device``/``baud`` (serial)."""

    kind: EndpointKind
    host: str = ""
    port: int = 0
    device: str = ""
    baud: int = 0

    @property
    def listens(self) -> bool:
        """True for the kinds that wait to be contacted (udpin, tcpin)."""
        return self.kind in ("udpin", "tcpin")

    @classmethod
    def parse(cls, text: str) -> Endpoint:
        """Parse a pymavlink-style connection string; :class:`EndpointError` names any problem."""
        raw = text.strip()
        if not raw:
            raise EndpointError(f"empty MAVLink endpoint; expected one of {_EXAMPLES}")
        prefix, sep, rest = raw.partition(":")
        lowered = prefix.lower()
        if sep and lowered in _NETWORK_KINDS:
            return cls._parse_network(raw, _NETWORK_KINDS[lowered], rest)
        if lowered == "serial" and sep:
            return cls._parse_serial(raw, rest)
        if raw.startswith("/") or _COM_PORT.match(prefix):
            return cls._parse_serial(raw, raw)
        raise EndpointError(
            f"cannot parse MAVLink endpoint {text!r}: unknown kind {prefix!r} "
            f"(use udpin, udp, udpout, tcp, tcpin or a serial device); examples: {_EXAMPLES}"
        )

    @classmethod
    def _parse_network(cls, raw: str, kind: EndpointKind, rest: str) -> Endpoint:
        host, sep, port_text = rest.rpartition(":")
        if not sep:
            typed = raw.partition(":")[0]  # 'udp', not the 'udpin' it stands for
            raise EndpointError(f"MAVLink endpoint {raw!r} needs HOST:PORT after '{typed}:'")
        host = host.strip("[]")
        if not host:
            if kind in ("udpout", "tcp"):
                raise EndpointError(f"MAVLink endpoint {raw!r}: {kind} needs a host to send to")
            host = "0.0.0.0"
        try:
            port = int(port_text)
        except ValueError:
            raise EndpointError(
                f"MAVLink endpoint {raw!r}: port {port_text!r} is not a number"
            ) from None
        # Port 0 lets a listener take any free port (tests read it back); a sender needs a real one.
        low = 0 if kind in ("udpin", "tcpin") else 1
        if not low <= port <= 65535:
            raise EndpointError(f"MAVLink endpoint {raw!r}: port {port} is outside {low}..65535")
        return cls(kind=kind, host=host, port=port)

    @classmethod
    def _parse_serial(cls, raw: str, rest: str) -> Endpoint:
        device, sep, baud_text = rest.rpartition(":")
        if not sep or not device:
            device, baud_text = rest, ""
        if not device:
            raise EndpointError(f"MAVLink endpoint {raw!r}: no serial device given")
        baud = _DEFAULT_BAUD
        if baud_text:
            try:
                baud = int(baud_text)
            except ValueError:
                raise EndpointError(
                    f"MAVLink endpoint {raw!r}: baud rate {baud_text!r} is not a number"
                ) from None
            if baud <= 0:
                raise EndpointError(f"MAVLink endpoint {raw!r}: baud rate must be positive")
        return cls(kind="serial", device=device, baud=baud)

    def with_port(self, port: int) -> Endpoint:
        """The same endpoint on another port (``--count`` runs vehicles on consecutive ports)."""
        if self.kind == "serial":
            raise EndpointError(f"{self}: a serial endpoint has no port")
        return Endpoint(kind=self.kind, host=self.host, port=port)

    def __str__(self) -> str:
        if self.kind == "serial":
            return f"{self.device}:{self.baud}"
        return f"{self.kind}:{self.host}:{self.port}"
