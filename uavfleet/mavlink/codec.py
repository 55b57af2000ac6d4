"""pymavlink's MAVLink 2 dialect as a codec: encoder/decoder objects, parser reset, signing.

This is where flight code imports pymavlink. It sets ``MAVLINK20=1`` (unless the environment
already says otherwise) first, because ``pymavlink.mavutil`` picks its dialect at import time and
would otherwise speak MAVLink 1 to anything else in this process that uses it; the link itself
always uses the MAVLink 2 ``ardupilotmega`` dialect directly.
"""

from __future__ import annotations

import os
import time
from typing import Any

os.environ.setdefault("MAVLINK20", "1")

from pymavlink.dialects.v20 import ardupilotmega as dialect

from uavfleet.mavlink.errors import MavlinkError

__all__ = [
    "Message",
    "dialect",
    "new_codec",
    "reset_parser",
    "setup_signing",
    "signing_key_from_text",
]

#: A decoded pymavlink message (untyped library: ``get_type()``, ``get_srcSystem()``, fields).
Message = Any
#: MAVLink 2 signing timestamps count 10 us units since 2015-01-01 00:00:00 UTC.
_SIGNING_EPOCH_S = 1_420_070_400


def new_codec(source_system: int, source_component: int) -> Any:
    """A fresh MAVLink 2 encoder/decoder (pymavlink ``MAVLink``) that never raises on bad input."""
    mav = dialect.MAVLink(None, srcSystem=source_system, srcComponent=source_component)
    mav.robust_parsing = True  # bad bytes become MAVLink_bad_data, never an exception
    return mav


def reset_parser(mav: Any) -> None:
    # A UDP datagram holds whole frames: drop a truncated tail so it cannot swallow the next one.
    mav.buf = bytearray()
    mav.buf_index = 0
    mav.expected_length = dialect.HEADER_LEN_V1 + 2


def setup_signing(mav: Any, key: bytes, link_id: int = 0, *, allow_unsigned: bool = False) -> None:
    """Turn on MAVLink 2 signing on a codec: sign outgoing frames, reject unsigned incoming ones
    (unless ``allow_unsigned``). ``key`` is the 32-byte shared secret."""
    if len(key) != 32:
        raise MavlinkError(f"a MAVLink signing key is 32 bytes, got {len(key)}")
    mav.signing.secret_key = bytes(key)
    mav.signing.link_id = link_id & 0xFF
    # Start at the current time so receivers accept the stream (they reject stale timestamps).
    mav.signing.timestamp = int((time.time() - _SIGNING_EPOCH_S) * 100_000)
    mav.signing.sign_outgoing = True
    mav.signing.allow_unsigned_callback = (lambda _mav, _msgid: True) if allow_unsigned else None


def signing_key_from_text(text: str) -> bytes:
    """A 32-byte key from 64 hex digits, or else SHA-256 of a passphrase (as MAVProxy's
    ``signing setup PASSPHRASE`` derives it)."""
    import hashlib

    stripped = text.strip()
    if len(stripped) == 64:
        try:
            return bytes.fromhex(stripped)
        except ValueError:
            pass
    if not stripped:
        raise MavlinkError("empty MAVLink signing key")
    return hashlib.sha256(stripped.encode()).digest()
