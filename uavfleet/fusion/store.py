"""The daemon's store file: one mission's fused map on disk, framed and checked.

The file is a frame around the map's own encoding (:meth:`FusionMap.encode`), so the map format
can grow without touching the frame (little-endian)::

    magic  "UFS"   3 bytes
    version        u8   (STORE_VERSION)
    check          u8   (0: sha256, 1: HMAC-SHA256 with the mission key)
    length         u32  payload bytes
    payload        the encoded fusion map
    tag            32 bytes over b"uavfleet-store", the mission name, the header and the payload

A daemon with a mission key writes and demands an HMAC; without one, a sha256. A flipped bit, a
cut-off file, a file of another mission or key, or an old unframed file is refused at load with
one message (``stored map PATH is unreadable (REASON); move it away to start afresh``), and the
daemon does not start, so the damaged file is neither published nor overwritten.
"""

from __future__ import annotations

import hashlib
import hmac
import struct
from pathlib import Path

from uavfleet.core.atomic import atomic_write_bytes
from uavfleet.core.errors import UavfleetError
from uavfleet.core.fusion import FusionMap

STORE_MAGIC = b"UFS"
STORE_VERSION = 1
CHECK_SHA256 = 0
CHECK_HMAC = 1
_HEAD = struct.Struct("<3sBBI")  # magic, version, check, payload length
_TAG_BYTES = 32
_DOMAIN = b"uavfleet-store"


class StoreError(UavfleetError):
    """The daemon's store directory or file cannot be used."""


def _tag(mission: str, key: bytes | None, framed: bytes) -> bytes:
    data = _DOMAIN + bytes([len(mission)]) + mission.encode("ascii") + framed
    if key is None:
        return hashlib.sha256(data).digest()
    return hmac.new(key, data, hashlib.sha256).digest()


def frame(payload: bytes, mission: str, key: bytes | None) -> bytes:
    """The store file's bytes for an encoded map."""
    check = CHECK_SHA256 if key is None else CHECK_HMAC
    framed = _HEAD.pack(STORE_MAGIC, STORE_VERSION, check, len(payload)) + payload
    return framed + _tag(mission, key, framed)


def unframe(data: bytes, mission: str, key: bytes | None) -> bytes:
    """The encoded map inside a store file; ValueError with the reason if it is not intact."""
    if len(data) < _HEAD.size:
        raise ValueError(f"truncated: {len(data)} bytes")
    magic, version, check, length = _HEAD.unpack_from(data)
    if magic != STORE_MAGIC:
        if data.startswith(b"UFM"):
            raise ValueError("an unframed map of an older uavfleet, with no checksum")
        raise ValueError("not a uavfleet store file")
    if version != STORE_VERSION:
        raise ValueError(f"store version {version}, this uavfleet reads {STORE_VERSION}")
    if len(data) != _HEAD.size + length + _TAG_BYTES:
        raise ValueError(f"truncated: {len(data)} bytes, the header says {length} + frame")
    if check not in (CHECK_SHA256, CHECK_HMAC):
        raise ValueError(f"unknown check type {check}")
    if check == CHECK_SHA256 and key is not None:
        raise ValueError("written without the mission key, so anyone could have written it")
    if check == CHECK_HMAC and key is None:
        raise ValueError("signed with a mission key: start the daemon with that key")
    framed, tag = data[:-_TAG_BYTES], data[-_TAG_BYTES:]
    if not hmac.compare_digest(tag, _tag(mission, key, framed)):
        what = "checksum" if key is None else "MAC"
        raise ValueError(f"{what} mismatch: damaged, or written for another mission or key")
    return framed[_HEAD.size :]


class MapStore:
    """One mission's fused map on disk, checked with the mission key when there is one."""

    def __init__(self, directory: str | Path, mission: str, key: bytes | None = None) -> None:
        self.directory = Path(directory)
        self.mission = mission
        self._key = key
        self.path = self.directory / f"{mission}.ufm"
        try:
            self.directory.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise StoreError(f"cannot create store directory {self.directory}: {exc}") from None

    def load(self) -> FusionMap | None:
        """The stored map, None if there is none; :class:`StoreError` if it is not intact."""
        if not self.path.exists():
            return None
        try:
            return FusionMap.decode(unframe(self.path.read_bytes(), self.mission, self._key))
        except (OSError, ValueError) as exc:  # FusionMapError is a ValueError
            reason = exc.strerror if isinstance(exc, OSError) and exc.strerror else exc
            raise StoreError(
                f"stored map {self.path} is unreadable ({reason}); move it away to start afresh"
            ) from None

    def save(self, fmap: FusionMap) -> None:
        """Write atomically (a crash leaves the old or the new file)."""
        atomic_write_bytes(self.path, frame(fmap.encode(), self.mission, self._key))


__all__ = ["MapStore", "StoreError", "frame", "unframe"]
