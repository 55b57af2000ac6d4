"""A serial device (a telemetry radio, a flight controller's UART) opened raw for the link."""

from __future__ import annotations

import os

from uavfleet.mavlink.endpoint import Endpoint
from uavfleet.mavlink.errors import EndpointError


def open_raw_serial(ep: Endpoint) -> int:
    """Open ``ep``'s device in raw mode with the POSIX termios module (no extra dependency),
    non-blocking, at its baud rate; returns the file descriptor for ``add_reader``."""
    try:
        import termios
        import tty
    except ImportError:  # pragma: no cover - Windows
        raise EndpointError(f"serial endpoint {ep}: serial ports need a POSIX system") from None
    speed = getattr(termios, f"B{ep.baud}", None)
    if speed is None:
        raise EndpointError(f"serial endpoint {ep}: baud rate {ep.baud} is not supported here")
    fd = os.open(ep.device, os.O_RDWR | os.O_NOCTTY | os.O_NONBLOCK)
    try:
        tty.setraw(fd)
        attrs = termios.tcgetattr(fd)
        attrs[2] = (attrs[2] | termios.CLOCAL | termios.CREAD) & ~getattr(termios, "CRTSCTS", 0)
        attrs[4] = attrs[5] = speed  # input and output speed
        termios.tcsetattr(fd, termios.TCSANOW, attrs)
    except (OSError, termios.error) as exc:
        os.close(fd)
        raise EndpointError(f"serial endpoint {ep}: cannot configure the port: {exc}") from exc
    return fd
