"""The mesh wire format: one versioned, bounds-checked binary envelope for every message.

Layout (little-endian; byte by byte in docs/zenoh.md)::

    magic  "UF"        2 bytes
    version            u8    (SCHEMA_VERSION)
    kind               u8    (Kind)
    flags              u8    (bit 0: a MAC tag ends the message)
    sender             u16   (vehicle id; SENDER_INFRA for daemons and tools)
    seq                u64   (per-sender sequence number, strictly increasing)
    mission_len        u8, then the mission name in ASCII
    body               kind-specific
    tag                16 bytes, HMAC-SHA256(key, everything before the tag)[:16], if flagged

Decoding never raises anything but :class:`DecodeError`, whose ``reason`` names the counter the
mesh increments (``version``, ``mission``, ``oversize``, ``truncated``, ``garbage``, ``auth``).
"""

from __future__ import annotations

import hashlib
import hmac
import json
import math
import re
import struct
from dataclasses import dataclass, field
from enum import IntEnum
from typing import Any

import numpy as np
import numpy.typing as npt

from uavfleet.core.errors import UavfleetError
from uavfleet.core.fusion import FusionMap, FusionMapError
from uavfleet.core.grid import Cell

SCHEMA_VERSION = 1
MAGIC = b"UF"
FLAG_MAC = 0x01
TAG_BYTES = 16
#: Sender id used by nodes that are not vehicles (daemons, `mesh status`).
SENDER_INFRA = 0xFFFF
#: Hard cap on one message, checked before anything else is parsed.
MAX_MESSAGE_BYTES = 1 << 20
MAX_DELTA_CELLS = 4096
MISSION_RE = re.compile(r"^[A-Za-z0-9_-]{1,32}$")
NO_CELL = 0xFFFF

_HEAD = struct.Struct("<2sBBBHQB")  # magic, version, kind, flags, sender, seq, mission_len
_STATE = struct.Struct("<HHHHBfB")  # row, col, target row, target col, alt layer, battery, phase
_DELTA_HEAD = struct.Struct("<HHBH")  # rows, cols, agents, n cells
_DELTA_CELL = np.dtype([("row", "<u2"), ("col", "<u2"), ("count", "<u2")])
_OBSTACLE_COUNT = struct.Struct("<H")
_OBSTACLE_CELL = np.dtype([("row", "<u2"), ("col", "<u2")])
_CLAIM = struct.Struct("<HHI")  # row, col (NO_CELL: release), priority
_COMMAND = struct.Struct("<BH")  # command, target vehicle (SENDER_INFRA: everyone)
_MAX_MODE = 32


class Kind(IntEnum):
    STATE = 1
    DELTA = 2
    SNAPSHOT = 3
    CLAIM = 4
    COMMAND = 5
    INFO = 6


class Command(IntEnum):
    RETURN = 1


class DecodeError(UavfleetError, ValueError):
    """A payload that is not a valid message for this mission; ``reason`` is a counter name."""

    def __init__(self, reason: str, detail: str) -> None:
        super().__init__(f"{reason}: {detail}")
        self.reason = reason


class MissionError(UavfleetError, ValueError):
    """A mission name that cannot be used in the key space."""


def check_mission(mission: str) -> str:
    if not MISSION_RE.match(mission):
        raise MissionError(
            f"mission name {mission!r} must be 1-32 characters of letters, digits, '_' or '-'"
        )
    return mission


@dataclass(frozen=True, slots=True)
class VehicleState:
    """What a vehicle tells the others about itself, about once a decision."""

    vehicle_id: int
    cell: Cell
    target: Cell | None = None
    alt_layer: int = 0
    mode: str = ""
    battery_pct: float | None = None
    phase: int = 0


@dataclass(frozen=True, slots=True)
class Delta:
    """Cells the sender newly visited, with its own visit counter for each (its row of visits),
    and obstacles it newly sensed (merged by OR into the map's obstacle layer).

    On the wire the obstacles follow the visited cells as ``u16 count`` and ``count`` (row, col)
    pairs; a delta without any ends after its cells, byte for byte as before they existed."""

    shape: tuple[int, int]
    num_agents: int
    cells: npt.NDArray[np.void]  # structured [("row","col","count")] uint16
    obstacles: npt.NDArray[np.void] = field(
        default_factory=lambda: np.zeros(0, dtype=_OBSTACLE_CELL)
    )  # structured [("row","col")] uint16


@dataclass(frozen=True, slots=True)
class Claim:
    """The sender claims ``cell`` (None: releases its claim); lower ``priority`` wins."""

    cell: Cell | None
    priority: int = 0


@dataclass(frozen=True, slots=True)
class CommandMsg:
    command: Command
    target: int = SENDER_INFRA


Body = VehicleState | Delta | FusionMap | Claim | CommandMsg | dict[str, Any]


@dataclass(frozen=True, slots=True)
class Message:
    kind: Kind
    sender: int
    seq: int
    mission: str
    body: Body


def _tag(key: bytes, data: bytes) -> bytes:
    return hmac.new(key, data, hashlib.sha256).digest()[:TAG_BYTES]


def delta_cells(cells: list[tuple[int, int, int]]) -> npt.NDArray[np.void]:
    """Build the structured array a :class:`Delta` carries from ``(row, col, count)`` triples."""
    return np.array(cells, dtype=_DELTA_CELL)


def obstacle_cells(cells: npt.ArrayLike) -> npt.NDArray[np.void]:
    """The structured array of a :class:`Delta`'s sensed obstacles from ``(row, col)`` pairs."""
    pairs = np.asarray(cells, dtype=np.int64).reshape(-1, 2)
    out = np.zeros(len(pairs), dtype=_OBSTACLE_CELL)
    out["row"], out["col"] = pairs[:, 0], pairs[:, 1]
    return out


# ---------------------------------------------------------------------------------- encoding


def _cell_or_none(cell: tuple[int, int] | None) -> tuple[int, int]:
    return (NO_CELL, NO_CELL) if cell is None else (int(cell[0]), int(cell[1]))


def _encode_body(body: Body) -> tuple[Kind, bytes]:
    if isinstance(body, VehicleState):
        # Cut long modes at 32 bytes without splitting a character.
        mode = body.mode.encode("utf-8")[:_MAX_MODE].decode("utf-8", "ignore").encode("utf-8")
        battery = math.nan if body.battery_pct is None else float(body.battery_pct)
        return Kind.STATE, _STATE.pack(
            int(body.cell[0]),
            int(body.cell[1]),
            *_cell_or_none(body.target),
            int(body.alt_layer),
            battery,
            int(body.phase),
        ) + bytes([len(mode)]) + mode
    if isinstance(body, Delta):
        cells = np.ascontiguousarray(body.cells, dtype=_DELTA_CELL)
        head = _DELTA_HEAD.pack(body.shape[0], body.shape[1], body.num_agents, len(cells))
        payload = head + cells.tobytes()
        if len(body.obstacles):
            found = np.ascontiguousarray(body.obstacles, dtype=_OBSTACLE_CELL)
            payload += _OBSTACLE_COUNT.pack(len(found)) + found.tobytes()
        return Kind.DELTA, payload
    if isinstance(body, FusionMap):
        return Kind.SNAPSHOT, body.encode()
    if isinstance(body, Claim):
        return Kind.CLAIM, _CLAIM.pack(*_cell_or_none(body.cell), int(body.priority))
    if isinstance(body, CommandMsg):
        return Kind.COMMAND, _COMMAND.pack(int(body.command), int(body.target))
    if isinstance(body, dict):
        return Kind.INFO, json.dumps(body, separators=(",", ":")).encode()
    raise TypeError(f"cannot encode a {type(body).__name__}")


def encode(mission: str, sender: int, seq: int, body: Body, key: bytes | None = None) -> bytes:
    """One message, signed when ``key`` is given."""
    kind, payload = _encode_body(body)
    name = mission.encode("ascii")
    head = _HEAD.pack(MAGIC, SCHEMA_VERSION, kind, FLAG_MAC if key else 0, sender, seq, len(name))
    data = head + name + payload
    return data + _tag(key, data) if key else data


# ---------------------------------------------------------------------------------- decoding


def _cell_from(row: int, col: int, what: str) -> Cell | None:
    if row == NO_CELL and col == NO_CELL:
        return None
    if row == NO_CELL or col == NO_CELL:
        raise DecodeError("garbage", f"{what} half empty")
    return Cell(row, col)


def _decode_state(sender: int, data: bytes) -> VehicleState:
    if len(data) < _STATE.size + 1:
        raise DecodeError("truncated", "state body")
    row, col, t_row, t_col, layer, battery, phase = _STATE.unpack_from(data)
    mode_len = data[_STATE.size]
    if len(data) != _STATE.size + 1 + mode_len or mode_len > _MAX_MODE:
        raise DecodeError("garbage", "state mode length")
    if not (math.isnan(battery) or -1.0 <= battery <= 101.0):
        raise DecodeError("garbage", f"battery {battery}")
    cell = _cell_from(row, col, "cell")
    if cell is None:
        raise DecodeError("garbage", "state without a cell")
    try:
        mode = data[_STATE.size + 1 :].decode("utf-8")
    except UnicodeDecodeError:
        raise DecodeError("garbage", "state mode is not UTF-8") from None
    return VehicleState(
        vehicle_id=sender,
        cell=cell,
        target=_cell_from(t_row, t_col, "target"),
        alt_layer=layer,
        mode=mode,
        battery_pct=None if math.isnan(battery) else float(battery),
        phase=phase,
    )


def _decode_delta(data: bytes) -> Delta:
    if len(data) < _DELTA_HEAD.size:
        raise DecodeError("truncated", "delta header")
    rows, cols, agents, n = _DELTA_HEAD.unpack_from(data)
    if rows == 0 or cols == 0 or agents == 0 or n > MAX_DELTA_CELLS:
        raise DecodeError("garbage", f"delta {rows}x{cols}x{agents} with {n} cells")
    end = _DELTA_HEAD.size + n * _DELTA_CELL.itemsize
    if len(data) < end:
        raise DecodeError("truncated", "delta cells")
    cells = np.frombuffer(data, dtype=_DELTA_CELL, count=n, offset=_DELTA_HEAD.size)
    if (cells["row"] >= rows).any() or (cells["col"] >= cols).any() or (cells["count"] == 0).any():
        raise DecodeError("garbage", "delta cell out of the grid or with a zero count")
    found = np.zeros(0, dtype=_OBSTACLE_CELL)
    if len(data) > end:  # the sensed obstacles
        if len(data) < end + _OBSTACLE_COUNT.size:
            raise DecodeError("truncated", "delta obstacle count")
        (k,) = _OBSTACLE_COUNT.unpack_from(data, end)
        want = end + _OBSTACLE_COUNT.size + k * _OBSTACLE_CELL.itemsize
        if k == 0 or k > MAX_DELTA_CELLS or len(data) != want:
            raise DecodeError(
                "truncated" if len(data) < want else "garbage", "delta obstacle cells"
            )
        found = np.frombuffer(data, dtype=_OBSTACLE_CELL, count=k, offset=end + 2)
        if (found["row"] >= rows).any() or (found["col"] >= cols).any():
            raise DecodeError("garbage", "delta obstacle out of the grid")
        found = found.copy()
    if n == 0 and len(found) == 0:
        raise DecodeError("garbage", "delta with neither cells nor obstacles")
    return Delta((rows, cols), agents, cells.copy(), found)


def _decode_body(kind: int, sender: int, data: bytes) -> Body:
    if kind == Kind.STATE:
        return _decode_state(sender, data)
    if kind == Kind.DELTA:
        return _decode_delta(data)
    if kind == Kind.SNAPSHOT:
        try:
            return FusionMap.decode(data, max_cells=MAX_MESSAGE_BYTES)
        except FusionMapError as exc:
            raise DecodeError("garbage", str(exc)) from None
    if kind == Kind.CLAIM:
        if len(data) != _CLAIM.size:
            raise DecodeError("truncated", "claim body")
        row, col, priority = _CLAIM.unpack(data)
        return Claim(_cell_from(row, col, "claim"), priority)
    if kind == Kind.COMMAND:
        if len(data) != _COMMAND.size:
            raise DecodeError("truncated", "command body")
        command, target = _COMMAND.unpack(data)
        if command not in Command._value2member_map_:
            raise DecodeError("garbage", f"unknown command {command}")
        return CommandMsg(Command(command), target)
    if kind == Kind.INFO:
        try:
            info = json.loads(data.decode("utf-8"))
        except (UnicodeDecodeError, ValueError):
            raise DecodeError("garbage", "info is not JSON") from None
        if not isinstance(info, dict):
            raise DecodeError("garbage", "info is not an object")
        return info
    raise DecodeError("garbage", f"unknown kind {kind}")


def decode(data: bytes, mission: str, key: bytes | None = None) -> Message:
    """Parse and check one message for ``mission``; raises only :class:`DecodeError`.

    With a ``key``, a message without a valid tag is rejected (``auth``). Without one, tags are
    not checked (there is nothing to check them with) and unsigned messages are accepted.
    """
    if len(data) > MAX_MESSAGE_BYTES:
        raise DecodeError("oversize", f"{len(data)} bytes")
    if len(data) < _HEAD.size:
        raise DecodeError("truncated", f"{len(data)} bytes")
    magic, version, kind, flags, sender, seq, mission_len = _HEAD.unpack_from(data)
    if magic != MAGIC:
        raise DecodeError("garbage", "bad magic")
    if version != SCHEMA_VERSION:
        raise DecodeError("version", f"schema version {version}, want {SCHEMA_VERSION}")
    if flags & ~FLAG_MAC:
        raise DecodeError("garbage", f"unknown flags {flags:#x}")
    end = len(data)
    if flags & FLAG_MAC:
        end -= TAG_BYTES
    start = _HEAD.size + mission_len
    if end < start:
        raise DecodeError("truncated", "mission name or tag")
    if data[_HEAD.size : start] != mission.encode("ascii"):
        raise DecodeError("mission", "message for another mission")
    if key is not None:
        if not flags & FLAG_MAC:
            raise DecodeError("auth", "unsigned message")
        if not hmac.compare_digest(data[end:], _tag(key, data[:end])):
            raise DecodeError("auth", "bad MAC")
    body = _decode_body(kind, sender, data[start:end])  # rejects unknown kinds first
    return Message(Kind(kind), sender, seq, mission, body)
